//! The on-disk capture of a trial: each stream's raw bytes, when each chunk arrived, and (for
//! a simulation) the truth. The simulator writes it, the offline replay and the pty replay read
//! it, and the daemon's recorder writes the same layout.
//!
//! A capture is a directory, with one byte file per stream (`StreamSpec::capture_file`):
//!
//! | file | content |
//! |---|---|
//! | `imu.bin` | the IMU port's bytes, exactly as received |
//! | `compass.nmea` | the compass port's bytes, exactly as received |
//! | `timeline.csv` | `t_s,port,len`: a chunk of `len` bytes arrived on stream `port` at `t_s` |
//! | `truth.csv` | simulations only: true attitude, rates, biases and heave (m, positive up) in IMU time |
//! | `estimator.toml` | simulations only: the `[estimator]` settings that match the sim |
//!
//! Rows are appended byte stream first, timeline row second, so a capture cut short (power
//! loss, a full disk) reads back up to the cut. The cut is found by byte count: a timeline
//! row whose bytes are missing, a last row without its newline, or bytes no row describes.
//! A recording root holds several captures (segments); each is read by its own timeline.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{PerPort, Port, SimEvent, TruthRow};

#[cfg(test)]
const IMU_FILE: &str = Port::Imu.spec().capture_file;
#[cfg(test)]
const COMPASS_FILE: &str = Port::Compass.spec().capture_file;
pub const TIMELINE_FILE: &str = "timeline.csv";
pub const TRUTH_FILE: &str = "truth.csv";
pub const ESTIMATOR_FILE: &str = "estimator.toml";
const TIMELINE_HEADER: &str = "t_s,port,len";
const TRUTH_HEADER: &str = "t_s,roll_deg,pitch_deg,yaw_deg,p_dps,q_dps,r_dps,bias_r_dps,bias_p_dps,bias_y_dps,heave_m,heave_velocity_mps";

/// Errors reading or writing a capture; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The reason is in the message and not a `source()` too, so that a printer of the
    /// whole chain (`{:#}`) says it once.
    #[error("{path}: {reason}")]
    Io {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error("{dir}: not a capture (no {TIMELINE_FILE}) nor a recording (no segment with one)")]
    NotACapture { dir: PathBuf },
    #[error("{path}:{line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CaptureError + '_ {
    move |reason| CaptureError::Io {
        path: path.to_path_buf(),
        reason,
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
    /// Each stream's bytes, exactly as received.
    pub bytes: PerPort<Vec<u8>>,
    pub timeline: Vec<TimelineRow>,
    pub truth: Vec<TruthRow>,
    /// The matching `[estimator]` TOML, when the capture has one.
    pub estimator_toml: Option<String>,
    /// True when the capture (or one of its segments) was cut: see `cuts`.
    pub truncated: bool,
    /// Where and why each cut segment ends, in segment order.
    pub cuts: Vec<Cut>,
}

/// A segment that ends short of what was written: the rows before the cut are kept.
#[derive(Clone, Debug, PartialEq)]
pub struct Cut {
    /// The segment (capture directory).
    pub segment: PathBuf,
    /// Timeline rows kept from this segment.
    pub rows: usize,
    /// Time of the last row kept (None: none kept).
    pub last_t_s: Option<f64>,
    /// What was found at the cut.
    pub reason: String,
}

impl std::fmt::Display for Cut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} cut: {}; ", self.segment.display(), self.reason)?;
        match self.last_t_s {
            Some(t) => write!(f, "{} rows kept, up to t = {t:.3} s", self.rows),
            None => write!(f, "no rows kept"),
        }
    }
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
    /// Reads a capture directory, or a recording root of segments joined in order, each by its
    /// own timeline: a segment contributes exactly the bytes its rows describe.
    pub fn load(dir: &Path) -> Result<Self, CaptureError> {
        if dir.join(TIMELINE_FILE).exists() {
            return Self::load_one(dir);
        }
        // A directory that cannot be listed (missing, not a directory) is named itself.
        let segs = segments(dir)?;
        if segs.is_empty() {
            return Err(CaptureError::NotACapture {
                dir: dir.to_path_buf(),
            });
        }
        let mut all = Self::default();
        for seg in segs {
            let c = Self::load_one(&seg)?;
            for (port, bytes) in c.bytes.iter() {
                all.bytes[port].extend_from_slice(bytes);
            }
            all.timeline.extend_from_slice(&c.timeline);
            all.truth.extend_from_slice(&c.truth);
            all.estimator_toml = all.estimator_toml.or(c.estimator_toml);
            all.truncated |= c.truncated;
            all.cuts.extend(c.cuts);
        }
        Ok(all)
    }

    /// Reads one capture directory.
    fn load_one(dir: &Path) -> Result<Self, CaptureError> {
        // A stream file missing from a directory that has a timeline is a stream the
        // capture never had (one recorded before the stream existed): no bytes. Without a
        // timeline the missing file is the error.
        let has_timeline = dir.join(TIMELINE_FILE).exists();
        let read = |name: &str| {
            let p = dir.join(name);
            match fs::read(&p) {
                Err(e) if e.kind() == std::io::ErrorKind::NotFound && has_timeline => {
                    Ok(Vec::new())
                }
                r => r.map_err(io_err(&p)),
            }
        };
        let mut bytes = PerPort::try_from_fn(|port| read(port.spec().capture_file))?;
        let timeline_path = dir.join(TIMELINE_FILE);
        let text = fs::read_to_string(&timeline_path).map_err(io_err(&timeline_path))?;
        let have = bytes.map(|_, b: &Vec<u8>| b.len());
        let tl = parse_timeline(&text, &have).map_err(|(line, reason)| CaptureError::Parse {
            path: timeline_path.clone(),
            line,
            reason,
        })?;
        // Only the bytes the rows describe: a segment's leftovers never shift the next one.
        for (port, b) in bytes.iter_mut() {
            b.truncate(tl.used[port]);
        }
        let truncated = tl.cut.is_some();
        let cuts: Vec<Cut> = tl
            .cut
            .map(|reason| Cut {
                segment: dir.to_path_buf(),
                rows: tl.rows.len(),
                last_t_s: tl.rows.last().map(|r| r.t_s),
                reason,
            })
            .into_iter()
            .collect();
        let timeline = tl.rows;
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
            bytes,
            timeline,
            truth,
            estimator_toml,
            truncated,
            cuts,
        })
    }

    /// A capture built in memory from simulator events (tests and benchmarks).
    pub fn from_events(events: impl IntoIterator<Item = SimEvent>) -> Self {
        let mut c = Self::default();
        for ev in events {
            match ev {
                SimEvent::Chunk(ch) => {
                    c.bytes[ch.port].extend_from_slice(&ch.bytes);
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
        let mut at = PerPort::<usize>::default();
        self.timeline.iter().map(move |row| {
            let start = at[row.port];
            at[row.port] += row.len as usize;
            (*row, &self.bytes[row.port][start..at[row.port]])
        })
    }
}

/// `timeline.csv` read against the byte files it describes.
#[derive(Debug, Default, PartialEq)]
struct Timeline {
    rows: Vec<TimelineRow>,
    /// Bytes of each stream's file the rows describe.
    used: PerPort<usize>,
    /// Why the timeline stops short, when it does.
    cut: Option<String>,
}

/// Parses `timeline.csv`. It stops at a cut: a last line without its newline (a row cut
/// mid-write, even one that parses), a row whose bytes are missing, or bytes left in a file
/// that no row describes. `have` is the length of each stream's file. Returns (line number,
/// reason) on a malformed row.
fn parse_timeline(text: &str, have: &PerPort<usize>) -> Result<Timeline, (usize, String)> {
    let mut tl = Timeline::default();
    let complete = text.is_empty() || text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let n = i + 1;
        let last = i + 1 == lines.len();
        if last && !complete {
            tl.cut = Some(format!("timeline line {n} cut mid-write ({line:?})"));
            return Ok(tl);
        }
        if i == 0 {
            if line.trim() != TIMELINE_HEADER {
                return Err((n, format!("expected header {TIMELINE_HEADER:?}")));
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let mut f = line.split(',');
        let parsed = (|| {
            let t_s: f64 = f.next()?.parse().ok()?;
            let port = Port::from_name(f.next()?)?;
            let len: u32 = f.next()?.parse().ok()?;
            (f.next().is_none() && t_s.is_finite()).then_some(TimelineRow { t_s, port, len })
        })();
        let Some(row) = parsed else {
            return Err((
                n,
                format!("bad row {line:?}: want t_s,{},len", port_names()),
            ));
        };
        let (used, have, name) = (
            &mut tl.used[row.port],
            have[row.port],
            row.port.spec().capture_file,
        );
        let end = used.saturating_add(row.len as usize);
        if end > have {
            tl.cut = Some(format!(
                "timeline line {n} wants {} bytes of {name}, {} present",
                row.len,
                have - *used
            ));
            return Ok(tl);
        }
        *used = end;
        tl.rows.push(row);
    }
    for port in Port::ALL {
        let (name, used, have) = (port.spec().capture_file, tl.used[port], have[port]);
        if have > used {
            tl.cut = Some(format!(
                "{} bytes of {name} have no timeline row",
                have - used
            ));
            break;
        }
    }
    Ok(tl)
}

/// The stream names a timeline row may carry: `imu|compass`.
fn port_names() -> String {
    Port::ALL.map(Port::as_str).join("|")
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
        // 10 fields before heave was recorded, 12 since.
        if v.len() != 10 && v.len() != 12 {
            return Err((i + 1, format!("{} fields, want 12 (or 10)", v.len())));
        }
        rows.push(TruthRow {
            t_s: v[0],
            roll_deg: v[1],
            pitch_deg: v[2],
            yaw_deg: v[3],
            rate_dps: [v[4], v[5], v[6]],
            bias_dps: [v[7], v[8], v[9]],
            heave_m: v.get(10).copied().unwrap_or(f64::NAN),
            heave_velocity_mps: v.get(11).copied().unwrap_or(f64::NAN),
        });
    }
    Ok(rows)
}

/// Appends to a capture directory.
pub struct CaptureWriter {
    dir: PathBuf,
    /// One byte file per stream.
    streams: PerPort<BufWriter<File>>,
    timeline: BufWriter<File>,
    truth: Option<BufWriter<File>>,
}

impl CaptureWriter {
    /// Creates the directory (and parents) and empty files; `with_truth` adds `truth.csv`.
    pub fn create(dir: &Path, with_truth: bool) -> Result<Self, CaptureError> {
        fs::create_dir_all(dir).map_err(io_err(dir))?;
        Self::create_files(dir, with_truth, false)
    }

    /// Creates a new directory (its parent must exist; an existing directory is an error, so
    /// nothing already recorded is ever appended to or overwritten) and its files.
    pub fn create_new(dir: &Path) -> Result<Self, CaptureError> {
        fs::create_dir(dir).map_err(io_err(dir))?;
        Self::create_files(dir, false, true)
    }

    fn create_files(dir: &Path, with_truth: bool, new: bool) -> Result<Self, CaptureError> {
        let open = |name: &str| {
            let p = dir.join(name);
            File::options()
                .write(true)
                .create(true)
                .truncate(true)
                .create_new(new)
                .open(&p)
                .map(BufWriter::new)
                .map_err(io_err(&p))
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
        let streams = PerPort::try_from_fn(|p| open(p.spec().capture_file))?;
        Ok(Self {
            streams,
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
        let (w, name) = (&mut self.streams[port], port.spec().capture_file);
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
            "{:.4},{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{},{},{},{:.5},{:.5}",
            r.t_s,
            r.roll_deg,
            r.pitch_deg,
            r.yaw_deg,
            r.rate_dps[0],
            r.rate_dps[1],
            r.rate_dps[2],
            r.bias_dps[0],
            r.bias_dps[1],
            r.bias_dps[2],
            r.heave_m,
            r.heave_velocity_mps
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
        for (port, w) in self.streams.iter_mut() {
            w.flush()
                .map_err(io_err(&dir.join(port.spec().capture_file)))?;
        }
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
    fn a_stream_file_missing_beside_a_timeline_is_a_stream_without_bytes() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(IMU_FILE), [1, 2, 3]).unwrap();
        fs::write(dir.path().join(TIMELINE_FILE), "t_s,port,len\n0.1,imu,3\n").unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(!c.truncated, "{:?}", c.cuts);
        assert!(c.bytes[Port::Compass].is_empty());
        assert_eq!(c.bytes[Port::Imu], vec![1, 2, 3]);
        // A row for the missing stream is a cut, not an error.
        fs::write(
            dir.path().join(TIMELINE_FILE),
            "t_s,port,len\n0.1,imu,3\n0.2,compass,5\n",
        )
        .unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(c.truncated && c.timeline.len() == 1, "{:?}", c.cuts);
        // No timeline (and no segments): not a capture, said of the directory.
        fs::remove_file(dir.path().join(TIMELINE_FILE)).unwrap();
        fs::remove_file(dir.path().join(IMU_FILE)).unwrap();
        let err = Capture::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("not a capture"), "{err}");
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
        assert_eq!(c.bytes[Port::Imu], vec![1, 2, 3, 4, 5]);
        let lens: Vec<_> = c.chunks().map(|(r, b)| (r.t_s, b.len())).collect();
        assert_eq!(lens, vec![(0.1, 2), (0.2, 3)]);
    }
}

#[cfg(test)]
mod cut_tests {
    use super::*;

    /// One segment: `rows` chunks of `len` IMU bytes each, flushed.
    fn segment(dir: &Path, t0: f64, rows: usize, len: usize, fill: u8) {
        let mut w = CaptureWriter::create(dir, false).unwrap();
        for k in 0..rows {
            w.chunk(t0 + k as f64 * 0.001, Port::Imu, &vec![fill; len])
                .unwrap();
        }
        w.flush().unwrap();
    }

    #[test]
    fn a_torn_last_row_whose_count_fits_still_marks_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        segment(dir.path(), 60.0, 2, 36, 1);
        // A third chunk's 36 bytes reached the disk, its row only as far as "…,imu,3".
        let mut imu = fs::read(dir.path().join(IMU_FILE)).unwrap();
        imu.extend_from_slice(&[1u8; 36]);
        fs::write(dir.path().join(IMU_FILE), imu).unwrap();
        let mut t = fs::read_to_string(dir.path().join(TIMELINE_FILE)).unwrap();
        t.push_str("60.761285805,imu,3");
        fs::write(dir.path().join(TIMELINE_FILE), t).unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(c.truncated);
        assert_eq!(c.timeline.len(), 2);
        assert_eq!(c.cuts.len(), 1, "{:?}", c.cuts);
        assert_eq!(c.cuts[0].rows, 2);
        assert!(c.cuts[0].reason.contains("cut mid-write"), "{:?}", c.cuts);
    }

    #[test]
    fn bytes_without_a_row_mark_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        segment(dir.path(), 0.0, 3, 36, 1);
        let mut imu = fs::read(dir.path().join(IMU_FILE)).unwrap();
        imu.extend_from_slice(&[9u8; 20]);
        fs::write(dir.path().join(IMU_FILE), imu).unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(c.truncated);
        assert!(c.cuts[0].reason.contains("20 bytes"), "{:?}", c.cuts);
        assert_eq!(c.timeline.len(), 3);
    }

    #[test]
    fn a_cut_header_is_an_empty_cut_capture() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(IMU_FILE), []).unwrap();
        fs::write(dir.path().join(COMPASS_FILE), []).unwrap();
        fs::write(dir.path().join(TIMELINE_FILE), "t_s,po").unwrap();
        let c = Capture::load(dir.path()).unwrap();
        assert!(c.truncated && c.timeline.is_empty());
    }

    #[test]
    fn segments_join_by_their_own_timelines() {
        // Segment 1 was killed with 29,736 bytes on disk that no timeline row describes; the
        // bytes of segment 2 must still go with segment 2's rows.
        let root = tempfile::tempdir().unwrap();
        let (a, b) = (root.path().join("a-0000"), root.path().join("b-0001"));
        segment(&a, 0.0, 10, 36, 1);
        let mut imu = fs::read(a.join(IMU_FILE)).unwrap();
        imu.extend_from_slice(&[7u8; 29_736]);
        fs::write(a.join(IMU_FILE), imu).unwrap();
        segment(&b, 100.0, 5, 36, 2);
        let c = Capture::load(root.path()).unwrap();
        assert!(c.truncated);
        assert_eq!(c.cuts.len(), 1);
        assert!(c.cuts[0].segment.ends_with("a-0000"), "{:?}", c.cuts);
        let said = c.cuts[0].to_string();
        assert!(
            said.contains("a-0000 cut: 29736 bytes of imu.bin have no timeline row; 10 rows kept"),
            "{said}"
        );
        let chunks: Vec<_> = c.chunks().map(|(r, b)| (r.t_s, b.to_vec())).collect();
        assert_eq!(chunks.len(), 15);
        for (t, bytes) in &chunks {
            let want = if *t < 100.0 { 1 } else { 2 };
            assert_eq!(bytes, &vec![want; 36], "chunk at {t}");
        }
    }
}
