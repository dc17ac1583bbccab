//! The on-disk capture of a trial: each port's raw bytes, when each chunk arrived, and (for a
//! simulation) the truth. The simulator writes it, the offline replay and the pty replay read
//! it, and the daemon's recorder writes the same layout.
//!
//! A capture is a directory:
//!
//! | file | content |
//! |---|---|
//! | `imu.bin` | the IMU port's bytes, exactly as received |
//! | `compass.nmea` | the compass port's bytes, exactly as received |
//! | `timeline.csv` | `t_s,port,len`: a chunk of `len` bytes arrived on `port` at `t_s` |
//! | `truth.csv` | simulations only: true attitude, rates and biases in IMU time |
//! | `estimator.toml` | simulations only: the `[estimator]` settings that match the sim |
//!
//! Rows are appended byte stream first, timeline row second, so a capture cut short (power
//! loss) reads back up to the cut: a timeline row whose bytes are missing ends the capture.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::sim::{Port, SimEvent, TruthRow};

pub const IMU_FILE: &str = "imu.bin";
pub const COMPASS_FILE: &str = "compass.nmea";
pub const TIMELINE_FILE: &str = "timeline.csv";
pub const TRUTH_FILE: &str = "truth.csv";
pub const ESTIMATOR_FILE: &str = "estimator.toml";
const TIMELINE_HEADER: &str = "t_s,port,len";
const TRUTH_HEADER: &str =
    "t_s,roll_deg,pitch_deg,yaw_deg,p_dps,q_dps,r_dps,bias_r_dps,bias_p_dps,bias_y_dps";

/// Errors reading or writing a capture; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CaptureError + '_ {
    move |source| CaptureError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One timeline row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimelineRow {
    pub t_s: f64,
    pub port: Port,
    pub len: u32,
}

/// A capture read into memory.
#[derive(Clone, Debug, Default)]
pub struct Capture {
    pub imu: Vec<u8>,
    pub compass: Vec<u8>,
    pub timeline: Vec<TimelineRow>,
    pub truth: Vec<TruthRow>,
    /// The matching `[estimator]` TOML, when the capture has one.
    pub estimator_toml: Option<String>,
    /// True when the timeline promised more bytes than the files hold (a cut capture).
    pub truncated: bool,
}

/// The segment directories under a recording root (each a capture), oldest first.
pub fn segments(root: &Path) -> Result<Vec<PathBuf>, CaptureError> {
    let rd = fs::read_dir(root).map_err(io_err(root))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(TIMELINE_FILE).exists())
        .collect();
    v.sort();
    Ok(v)
}

impl Capture {
    /// Reads a capture directory, or a recording root of segments (concatenated in order).
    pub fn load(dir: &Path) -> Result<Self, CaptureError> {
        if dir.join(TIMELINE_FILE).exists() {
            return Self::load_one(dir);
        }
        let segs = match segments(dir) {
            Ok(s) if !s.is_empty() => s,
            // Neither a capture nor a recording: report the capture file that is missing.
            _ => return Self::load_one(dir),
        };
        let mut all = Self::default();
        for seg in segs {
            let c = Self::load_one(&seg)?;
            all.imu.extend_from_slice(&c.imu);
            all.compass.extend_from_slice(&c.compass);
            all.timeline.extend_from_slice(&c.timeline);
            all.truth.extend_from_slice(&c.truth);
            all.estimator_toml = all.estimator_toml.or(c.estimator_toml);
            all.truncated |= c.truncated;
        }
        Ok(all)
    }

    /// Reads one capture directory.
    fn load_one(dir: &Path) -> Result<Self, CaptureError> {
        let read = |name: &str| {
            let p = dir.join(name);
            fs::read(&p).map_err(io_err(&p))
        };
        let imu = read(IMU_FILE)?;
        let compass = read(COMPASS_FILE)?;
        let timeline_path = dir.join(TIMELINE_FILE);
        let text = fs::read_to_string(&timeline_path).map_err(io_err(&timeline_path))?;
        let (timeline, truncated) =
            parse_timeline(&text, imu.len(), compass.len()).map_err(|(line, reason)| {
                CaptureError::Parse {
                    path: timeline_path.clone(),
                    line,
                    reason,
                }
            })?;
        let truth_path = dir.join(TRUTH_FILE);
        let truth = match fs::read_to_string(&truth_path) {
            Ok(text) => parse_truth(&text).map_err(|(line, reason)| CaptureError::Parse {
                path: truth_path.clone(),
                line,
                reason,
            })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(io_err(&truth_path)(e)),
        };
        let est_path = dir.join(ESTIMATOR_FILE);
        let estimator_toml = match fs::read_to_string(&est_path) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(io_err(&est_path)(e)),
        };
        Ok(Self {
            imu,
            compass,
            timeline,
            truth,
            estimator_toml,
            truncated,
        })
    }

    /// A capture built in memory from simulator events (tests and benchmarks).
    pub fn from_events(events: impl IntoIterator<Item = SimEvent>) -> Self {
        let mut c = Self::default();
        for ev in events {
            match ev {
                SimEvent::Chunk(ch) => {
                    match ch.port {
                        Port::Imu => c.imu.extend_from_slice(&ch.bytes),
                        Port::Compass => c.compass.extend_from_slice(&ch.bytes),
                    }
                    c.timeline.push(TimelineRow {
                        t_s: ch.t_s,
                        port: ch.port,
                        len: ch.bytes.len() as u32,
                    });
                }
                SimEvent::Truth(t) => c.truth.push(t),
            }
        }
        c
    }

    /// The chunks in arrival order, with their bytes.
    pub fn chunks(&self) -> impl Iterator<Item = (TimelineRow, &[u8])> + '_ {
        let (mut imu_at, mut compass_at) = (0usize, 0usize);
        self.timeline.iter().map(move |row| {
            let (buf, at) = match row.port {
                Port::Imu => (&self.imu, &mut imu_at),
                Port::Compass => (&self.compass, &mut compass_at),
            };
            let start = *at;
            *at += row.len as usize;
            (*row, &buf[start..*at])
        })
    }
}

/// Parses `timeline.csv`; stops (truncated = true) at the first row whose bytes are missing
/// or at a cut last line. Returns (line number, reason) on a malformed row.
fn parse_timeline(
    text: &str,
    imu_len: usize,
    compass_len: usize,
) -> Result<(Vec<TimelineRow>, bool), (usize, String)> {
    let mut rows = Vec::new();
    let (mut imu, mut compass) = (0usize, 0usize);
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let n = i + 1;
        if i == 0 {
            if line.trim() != TIMELINE_HEADER {
                return Err((n, format!("expected header {TIMELINE_HEADER:?}")));
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let last = i + 1 == lines.len();
        let mut f = line.split(',');
        let parsed = (|| {
            let t_s: f64 = f.next()?.parse().ok()?;
            let port = match f.next()? {
                "imu" => Port::Imu,
                "compass" => Port::Compass,
                _ => return None,
            };
            let len: u32 = f.next()?.parse().ok()?;
            (f.next().is_none() && t_s.is_finite()).then_some(TimelineRow { t_s, port, len })
        })();
        let Some(row) = parsed else {
            if last && !complete {
                return Ok((rows, true));
            }
            return Err((n, format!("bad row {line:?}: want t_s,imu|compass,len")));
        };
        let (used, have) = match row.port {
            Port::Imu => (&mut imu, imu_len),
            Port::Compass => (&mut compass, compass_len),
        };
        if *used + row.len as usize > have {
            return Ok((rows, true));
        }
        *used += row.len as usize;
        rows.push(row);
    }
    Ok((rows, false))
}

fn parse_truth(text: &str) -> Result<Vec<TruthRow>, (usize, String)> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 || line.is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| (i + 1, format!("bad number: {e}")))?;
        if v.len() != 10 {
            return Err((i + 1, format!("{} fields, want 10", v.len())));
        }
        rows.push(TruthRow {
            t_s: v[0],
            roll_deg: v[1],
            pitch_deg: v[2],
            yaw_deg: v[3],
            rate_dps: [v[4], v[5], v[6]],
            bias_dps: [v[7], v[8], v[9]],
        });
    }
    Ok(rows)
}

/// Appends to a capture directory.
pub struct CaptureWriter {
    dir: PathBuf,
    imu: BufWriter<File>,
    compass: BufWriter<File>,
    timeline: BufWriter<File>,
    truth: Option<BufWriter<File>>,
}

impl CaptureWriter {
    /// Creates the directory (and parents) and empty files; `with_truth` adds `truth.csv`.
    pub fn create(dir: &Path, with_truth: bool) -> Result<Self, CaptureError> {
        fs::create_dir_all(dir).map_err(io_err(dir))?;
        let open = |name: &str| {
            let p = dir.join(name);
            File::create(&p).map(BufWriter::new).map_err(io_err(&p))
        };
        let mut timeline = open(TIMELINE_FILE)?;
        writeln!(timeline, "{TIMELINE_HEADER}").map_err(io_err(dir))?;
        let truth = if with_truth {
            let mut t = open(TRUTH_FILE)?;
            writeln!(t, "{TRUTH_HEADER}").map_err(io_err(dir))?;
            Some(t)
        } else {
            None
        };
        Ok(Self {
            imu: open(IMU_FILE)?,
            compass: open(COMPASS_FILE)?,
            timeline,
            truth,
            dir: dir.to_path_buf(),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends one chunk: bytes first, then its timeline row.
    pub fn chunk(&mut self, t_s: f64, port: Port, bytes: &[u8]) -> Result<(), CaptureError> {
        let (w, name) = match port {
            Port::Imu => (&mut self.imu, IMU_FILE),
            Port::Compass => (&mut self.compass, COMPASS_FILE),
        };
        w.write_all(bytes).map_err(io_err(&self.dir.join(name)))?;
        writeln!(self.timeline, "{t_s:.9},{},{}", port.as_str(), bytes.len())
            .map_err(io_err(&self.dir.join(TIMELINE_FILE)))
    }

    pub fn truth(&mut self, r: &TruthRow) -> Result<(), CaptureError> {
        let Some(w) = self.truth.as_mut() else {
            return Ok(());
        };
        writeln!(
            w,
            "{:.4},{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{},{},{}",
            r.t_s,
            r.roll_deg,
            r.pitch_deg,
            r.yaw_deg,
            r.rate_dps[0],
            r.rate_dps[1],
            r.rate_dps[2],
            r.bias_dps[0],
            r.bias_dps[1],
            r.bias_dps[2]
        )
        .map_err(io_err(&self.dir.join(TRUTH_FILE)))
    }

    /// Writes a side file (such as `estimator.toml`).
    pub fn side_file(&self, name: &str, text: &str) -> Result<(), CaptureError> {
        let p = self.dir.join(name);
        fs::write(&p, text).map_err(io_err(&p))
    }

    /// Flushes the streams in crash-safe order (bytes before timeline).
    pub fn flush(&mut self) -> Result<(), CaptureError> {
        let dir = self.dir.clone();
        self.imu.flush().map_err(io_err(&dir.join(IMU_FILE)))?;
        self.compass
            .flush()
            .map_err(io_err(&dir.join(COMPASS_FILE)))?;
        if let Some(t) = self.truth.as_mut() {
            t.flush().map_err(io_err(&dir.join(TRUTH_FILE)))?;
        }
        self.timeline
            .flush()
            .map_err(io_err(&dir.join(TIMELINE_FILE)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_read_round_trip_and_cut_capture() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = CaptureWriter::create(dir.path(), false).unwrap();
        w.chunk(0.001, Port::Imu, &[1, 2, 3]).unwrap();
        w.chunk(0.002, Port::Compass, b"$HC\r\n").unwrap();
        w.chunk(0.003, Port::Imu, &[4, 5]).unwrap();
        w.flush().unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(!c.truncated);
        let chunks: Vec<_> = c.chunks().map(|(r, b)| (r.port, b.to_vec())).collect();
        assert_eq!(
            chunks,
            vec![
                (Port::Imu, vec![1, 2, 3]),
                (Port::Compass, b"$HC\r\n".to_vec()),
                (Port::Imu, vec![4, 5])
            ]
        );
        // Power loss: the last IMU bytes never reached the disk, and the timeline line is cut.
        fs::write(dir.path().join(IMU_FILE), [1, 2, 3, 4]).unwrap();
        let mut t = fs::read_to_string(dir.path().join(TIMELINE_FILE)).unwrap();
        t.push_str("0.00");
        fs::write(dir.path().join(TIMELINE_FILE), t).unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(c.truncated);
        assert_eq!(c.timeline.len(), 2);
    }

    #[test]
    fn malformed_timeline_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(IMU_FILE), []).unwrap();
        fs::write(dir.path().join(COMPASS_FILE), []).unwrap();
        fs::write(dir.path().join(TIMELINE_FILE), "t_s,port,len\n0.1,gps,3\n").unwrap();
        let err = Capture::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("timeline.csv:2"), "{err}");
        assert!(err.contains("gps"), "{err}");
    }
}

#[cfg(test)]
mod segment_tests {
    use super::*;

    #[test]
    fn a_recording_root_concatenates_its_segments_in_order() {
        let root = tempfile::tempdir().unwrap();
        for (i, (t, bytes)) in [(0.1, vec![1u8, 2]), (0.2, vec![3u8, 4, 5])]
            .iter()
            .enumerate()
        {
            let mut w =
                CaptureWriter::create(&root.path().join(format!("seg-{i:04}")), false).unwrap();
            w.chunk(*t, Port::Imu, bytes).unwrap();
            w.flush().unwrap();
        }
        let c = Capture::load(root.path()).unwrap();
        assert_eq!(c.imu, vec![1, 2, 3, 4, 5]);
        let lens: Vec<_> = c.chunks().map(|(r, b)| (r.t_s, b.len())).collect();
        assert_eq!(lens, vec![(0.1, 2), (0.2, 3)]);
    }
}
