//! Recording of every chunk the filter thread takes, in its order and with its arrival time,
//! as capture segments (`crate::stream::capture` layout) under one directory, so a sea trial can be
//! replayed offline or through ptys exactly as it ran. Size-bounded: a segment is closed at
//! `segment_bytes`, and the oldest segments are removed beyond `max_bytes`. Crash-safe by the
//! capture layout: a segment cut by power loss reads back up to the cut. Each segment carries
//! the settings the daemon ran with (`estimator.toml`), so the replay computes the same thing.
//!
//! A start never writes into an existing segment: it opens one numbered past the highest
//! already in the directory. A write error (a full disk, say) does not end the recording:
//! the chunks are counted as lost, and a new segment is tried every `RETRY_S` of host time
//! until one can be written (`Resume`, pure, decides when and counts what was lost).
//!
//! With `[record] mcap`, each segment also holds `run.mcap` (`MCAP_FILE`): the messages the
//! daemon published (attitude, biases, motion, the filter's counters) at their host UTC, and
//! the raw samples decoded from the same chunks (`crate::export`). It is finished when the
//! segment closes (rotation, shutdown); a crash leaves it without its index, and
//! `attituded export SEGMENT --mcap FILE` makes it again from the raw capture. An MCAP write
//! error ends that segment's MCAP and is counted; the raw capture goes on.

use std::path::{Path, PathBuf};

use crate::stream::Port;
use crate::stream::capture::{CaptureError, CaptureWriter, ESTIMATOR_FILE, segments};

use crate::contract::Message;
use crate::contract::messages::RecordStatus;
use crate::export::McapLog;
use crate::settings::ReplaySettings;

/// The MCAP file of a segment.
pub const MCAP_FILE: &str = "run.mcap";

/// Raw IMU frames kept on a recording's `/raw/imu`: one in this many (100 Hz of a 1 kHz unit).
const MCAP_RAW_IMU_EVERY: u64 = 10;

/// Bytes an MCAP message costs besides its payload (record header and message index).
const MCAP_OVERHEAD: u64 = 40;

type SegmentMcap = McapLog<std::io::BufWriter<std::fs::File>>;

/// Segments are flushed to disk at least this often (s of host time).
const FLUSH_EVERY_S: f64 = 1.0;

/// After a write error, a new segment is tried this often (s of host time).
pub const RETRY_S: f64 = 2.0;

/// The smallest segment (bytes).
const MIN_SEGMENT_BYTES: u64 = 4096;

/// What to do with the next chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attempt {
    /// Recording: write it.
    Write,
    /// Failing, and a retry is due: open a new segment, then write it.
    Reopen,
    /// Failing, retry not yet due: the chunk is lost.
    Skip,
}

/// The write-error state machine: when to retry, and what the errors cost. No I/O; the
/// caller gives the host time of each chunk.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Resume {
    /// Host time of the next retry while failing (None: recording).
    retry_at: Option<f64>,
    /// Failed writes, retries included.
    pub write_errors: u64,
    /// Stretches of failure (each from the first error to the next good write).
    pub episodes: u64,
    /// Chunks not recorded (or not known to have reached the disk).
    pub chunks_lost: u64,
    /// Chunks lost in the current episode.
    episode_lost: u64,
}

impl Resume {
    /// True while not failing.
    pub fn recording(&self) -> bool {
        self.retry_at.is_none()
    }

    /// Decides for the chunk arriving at `now`; a skipped chunk is counted as lost.
    pub fn before_chunk(&mut self, now: f64) -> Attempt {
        match self.retry_at {
            None => Attempt::Write,
            Some(at) if now >= at => Attempt::Reopen,
            Some(_) => {
                self.lose(1);
                Attempt::Skip
            }
        }
    }

    /// A write failed at `now`, losing `lost` chunks. True when this starts an episode (the
    /// one time it is worth a log line).
    pub fn on_error(&mut self, now: f64, lost: u64) -> bool {
        self.write_errors += 1;
        self.lose(lost);
        let first = self.retry_at.is_none();
        if first {
            self.episodes += 1;
        }
        self.retry_at = Some(now + RETRY_S);
        first
    }

    /// A write succeeded. Some(chunks lost in it) when this ends an episode.
    pub fn on_success(&mut self) -> Option<u64> {
        self.retry_at.take()?;
        Some(std::mem::take(&mut self.episode_lost))
    }

    fn lose(&mut self, n: u64) {
        self.chunks_lost = self.chunks_lost.saturating_add(n);
        self.episode_lost = self.episode_lost.saturating_add(n);
    }
}

pub struct Recorder {
    root: PathBuf,
    settings_toml: String,
    segment_bytes: u64,
    max_bytes: u64,
    writer: Option<CaptureWriter>,
    /// Bytes in the open segment.
    written: u64,
    /// The index of the next segment.
    segment_index: u64,
    last_flush_s: f64,
    /// Chunks handed to the writer since its last good flush (lost if the next flush fails).
    unflushed: u64,
    /// Segments opened and chunk bytes recorded by this run.
    segments_opened: u64,
    bytes: u64,
    resume: Resume,
    /// `[record] mcap`: the settings the raw samples are decoded with.
    mcap_settings: Option<ReplaySettings>,
    /// The open segment's MCAP (None: off, or ended by an error).
    mcap: Option<SegmentMcap>,
    /// Payload bytes in the open segment's MCAP when last counted into `written`.
    mcap_counted: u64,
    mcap_errors: u64,
}

impl Recorder {
    /// Starts recording under `root` (created). `settings_toml` goes into each segment, and
    /// with `mcap` settings each segment has its MCAP file too. Only a root that cannot be
    /// created or listed is an error; a first segment that cannot be written is retried like
    /// any write error.
    pub fn create(
        root: &Path,
        settings_toml: String,
        segment_bytes: u64,
        max_bytes: u64,
        mcap: Option<ReplaySettings>,
    ) -> Result<Self, CaptureError> {
        std::fs::create_dir_all(root).map_err(|reason| CaptureError::Io {
            path: root.to_path_buf(),
            reason,
        })?;
        let segment_bytes = segment_bytes.max(MIN_SEGMENT_BYTES);
        let mut r = Self {
            root: root.to_path_buf(),
            settings_toml,
            segment_bytes,
            max_bytes: max_bytes.max(segment_bytes),
            writer: None,
            written: 0,
            segment_index: next_index(&segments(root)?),
            last_flush_s: 0.0,
            unflushed: 0,
            segments_opened: 0,
            bytes: 0,
            resume: Resume::default(),
            mcap_settings: mcap,
            mcap: None,
            mcap_counted: 0,
            mcap_errors: 0,
        };
        if let Err(e) = r.open_segment() {
            r.failed(0.0, 0, &e);
        }
        Ok(r)
    }

    fn open_segment(&mut self) -> Result<(), CaptureError> {
        let stamp = chrono_like_stamp();
        let dir = self.root.join(format!("{stamp}-{:04}", self.segment_index));
        self.segment_index = self.segment_index.saturating_add(1);
        let opened = CaptureWriter::create_new(&dir).and_then(|w| {
            w.side_file(ESTIMATOR_FILE, &self.settings_toml)?;
            Ok(w)
        });
        let w = match opened {
            Ok(w) => w,
            Err(e) => {
                // Best effort: no empty segment left behind by a retry on a full disk.
                let _ = std::fs::remove_dir_all(&dir);
                return Err(e);
            }
        };
        tracing::info!("recording to {}", dir.display());
        self.writer = Some(w);
        self.written = 0;
        self.unflushed = 0;
        self.segments_opened += 1;
        self.open_mcap(&dir);
        self.prune()
    }

    /// The new segment's MCAP file, when asked for.
    fn open_mcap(&mut self, dir: &Path) {
        self.close_mcap();
        let Some(settings) = &self.mcap_settings else {
            return;
        };
        let path = dir.join(MCAP_FILE);
        let opened = std::fs::File::create_new(&path)
            .map_err(|e| e.to_string())
            .and_then(|f| {
                McapLog::new(std::io::BufWriter::new(f), settings, MCAP_RAW_IMU_EVERY)
                    .map_err(|e| e.to_string())
            });
        match opened {
            Ok(log) => self.mcap = Some(log),
            Err(e) => self.mcap_failed(&format!("{}: {e}", path.display())),
        }
    }

    /// Finishes the open MCAP file (its summary and footer).
    fn close_mcap(&mut self) {
        self.mcap_counted = 0;
        if let Some(log) = self.mcap.take() {
            if let Err(e) = log.finish() {
                self.mcap_failed(&e.to_string());
            }
        }
    }

    fn mcap_failed(&mut self, e: &str) {
        self.mcap = None;
        self.mcap_errors += 1;
        tracing::error!(
            "recording: {MCAP_FILE}: {e}; this segment goes on without it (`attituded export` \
             makes it from the segment)"
        );
    }

    /// Applies an MCAP write's result, and counts what the file grew by into the segment.
    fn mcap_wrote(&mut self, r: Result<(), crate::export::ExportError>) {
        match r {
            Ok(()) => {
                if let Some(log) = &self.mcap {
                    let w = log.written();
                    let size = w.payload_bytes + w.total() * MCAP_OVERHEAD;
                    self.written = self
                        .written
                        .saturating_add(size.saturating_sub(self.mcap_counted));
                    self.mcap_counted = size;
                }
            }
            Err(e) => self.mcap_failed(&e.to_string()),
        }
    }

    /// Whether `messages` has a file to write them to.
    pub fn takes_messages(&self) -> bool {
        self.mcap.is_some()
    }

    /// Messages the daemon published, into the open segment's MCAP (with `[record] mcap`).
    pub fn messages(&mut self, msgs: &[Message]) {
        let Some(log) = self.mcap.as_mut() else {
            return;
        };
        let r = msgs.iter().try_for_each(|m| log.message(m));
        self.mcap_wrote(r);
    }

    /// Removes the oldest segments while the recording exceeds `max_bytes` (never the open one).
    fn prune(&self) -> Result<(), CaptureError> {
        let open = self.writer.as_ref().map(|w| w.dir().to_path_buf());
        let mut segs: Vec<PathBuf> = segments(&self.root)?
            .into_iter()
            .filter(|p| Some(p) != open.as_ref())
            .collect();
        let size = |p: &Path| -> u64 {
            std::fs::read_dir(p)
                .map(|d| {
                    d.filter_map(|e| e.ok()?.metadata().ok())
                        .map(|m| m.len())
                        .fold(0u64, u64::saturating_add)
                })
                .unwrap_or(0)
        };
        let mut total = segs
            .iter()
            .map(|p| size(p))
            .fold(self.written, u64::saturating_add);
        while total > self.max_bytes && !segs.is_empty() {
            let oldest = segs.remove(0);
            total = total.saturating_sub(size(&oldest));
            tracing::info!(
                "recording: removing {} (over {} bytes)",
                oldest.display(),
                self.max_bytes
            );
            std::fs::remove_dir_all(&oldest).map_err(|reason| CaptureError::Io {
                path: oldest.clone(),
                reason,
            })?;
        }
        Ok(())
    }

    /// Appends one chunk that arrived at host time `mono_s` (host UTC `utc_s`); rotates when
    /// the segment is full. A write error is handled here (counted, logged once, retried),
    /// never returned.
    pub fn chunk(&mut self, mono_s: f64, utc_s: f64, port: Port, bytes: &[u8]) {
        match self.resume.before_chunk(mono_s) {
            Attempt::Skip => return,
            Attempt::Reopen => {
                // The failed segment stays as it is, cut where the error left it.
                self.writer = None;
                self.close_mcap();
            }
            Attempt::Write => {}
        }
        match self.write(mono_s, port, bytes) {
            Ok(()) => {
                if let Some(log) = self.mcap.as_mut() {
                    let r = log.chunk(utc_s, mono_s, port, bytes);
                    self.mcap_wrote(r);
                }
                if let Some(lost) = self.resume.on_success() {
                    tracing::warn!(
                        "recording resumed: {lost} chunks lost since the write error ({} in all)",
                        self.resume.chunks_lost
                    );
                }
            }
            Err(e) => {
                // This chunk and those not yet flushed are not known to be on disk.
                let lost = self.unflushed.saturating_add(1);
                self.writer = None;
                self.close_mcap();
                self.unflushed = 0;
                self.failed(mono_s, lost, &e);
            }
        }
    }

    fn failed(&mut self, now: f64, lost: u64, e: &CaptureError) {
        if self.resume.on_error(now, lost) {
            tracing::error!(
                "recording: {e}; counting the chunks lost and trying a new segment every {RETRY_S} s"
            );
        } else {
            tracing::debug!("recording: retry failed: {e}");
        }
    }

    fn write(&mut self, mono_s: f64, port: Port, bytes: &[u8]) -> Result<(), CaptureError> {
        if self.writer.is_none() || self.written >= self.segment_bytes {
            if let Some(mut w) = self.writer.take() {
                self.close_mcap();
                w.flush()?;
                self.unflushed = 0;
            }
            self.open_segment()?;
        }
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        w.chunk(mono_s, port, bytes)?;
        self.unflushed += 1;
        let n = bytes.len() as u64;
        self.written = self.written.saturating_add(n);
        self.bytes = self.bytes.saturating_add(n);
        if mono_s - self.last_flush_s >= FLUSH_EVERY_S {
            self.last_flush_s = mono_s;
            w.flush()?;
            self.unflushed = 0;
        }
        Ok(())
    }

    /// At shutdown: the open segment's MCAP finished, the raw capture flushed.
    pub fn close(&mut self) -> Result<(), CaptureError> {
        self.close_mcap();
        self.flush()
    }

    pub fn flush(&mut self) -> Result<(), CaptureError> {
        match self.writer.as_mut() {
            Some(w) => {
                w.flush()?;
                self.unflushed = 0;
                Ok(())
            }
            None => Ok(()),
        }
    }

    /// The `record` part of the daemon's status.
    pub fn status(&self) -> RecordStatus {
        RecordStatus {
            dir: Some(self.root.display().to_string()),
            segments: self.segments_opened,
            bytes: self.bytes,
            write_errors: self.resume.write_errors,
            episodes: self.resume.episodes,
            chunks_lost: self.resume.chunks_lost,
            recording: self.writer.is_some() && self.resume.recording(),
            mcap: self.mcap.is_some(),
            mcap_errors: self.mcap_errors,
        }
    }
}

/// One past the highest `-NNNN` index among the segments (0 for none).
fn next_index(segs: &[PathBuf]) -> u64 {
    segs.iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            name.rsplit_once('-')?.1.parse::<u64>().ok()
        })
        .max()
        .map_or(0, |i| i.saturating_add(1))
}

/// UTC time as YYYYmmddTHHMMSSZ (no date crate needed).
fn chrono_like_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotates_and_prunes_oldest_segments() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Recorder::create(
            dir.path(),
            "imu_format = \"a\"\n".into(),
            4096,
            3 * 4096 + 2000,
            None,
        )
        .unwrap();
        for k in 0..600 {
            r.chunk(k as f64 * 0.001, 0.0, Port::Imu, &[0u8; 36]);
        }
        r.flush().unwrap();
        let segs = segments(dir.path()).unwrap();
        assert!(segs.len() >= 2 && segs.len() <= 4, "{segs:?}");
        for s in &segs {
            assert!(s.join(ESTIMATOR_FILE).exists());
        }
        // The first segments were pruned: the oldest remaining is not index 0000.
        assert!(!segs[0].to_string_lossy().ends_with("-0000"), "{segs:?}");
    }

    #[test]
    fn each_segment_has_a_finished_mcap_of_its_own_samples_and_messages() {
        let dir = tempfile::tempdir().unwrap();
        let settings = ReplaySettings::default();
        let mut r =
            Recorder::create(dir.path(), String::new(), 8192, 1 << 30, Some(settings)).unwrap();
        let line = b"$HCHDT,123.4,T*2D\r\n";
        let n = 400;
        for k in 0..n {
            let t = k as f64 * 0.1;
            r.chunk(t, 1.8e9 + t, Port::Compass, line);
            r.messages(&[Message::GyroBias(crate::contract::messages::GyroBiasMsg {
                imu_time_s: t,
                time_unix_s: 1.8e9 + t,
                bias_dps: [0.1, 0.2, 0.3],
                std_dps: [0.01; 3],
                converged: false,
                zid: None,
            })]);
        }
        assert!(r.status().mcap);
        r.close().unwrap();
        let segs = segments(dir.path()).unwrap();
        // The MCAP's bytes count toward the segment size: 400 lines of 19 bytes alone would
        // fit one segment.
        assert!(segs.len() >= 3, "{segs:?}");
        let (mut headings, mut biases) = (0, 0);
        for s in &segs {
            let bytes = std::fs::read(s.join(MCAP_FILE)).unwrap();
            let summary = mcap::Summary::read(&bytes).unwrap();
            assert!(summary.is_some(), "{}: not finished", s.display());
            for m in mcap::MessageStream::new(&bytes).unwrap() {
                let m = m.unwrap();
                match m.channel.topic.as_str() {
                    "/raw/compass" => headings += 1,
                    "/gyro_bias" => biases += 1,
                    t => panic!("{t}"),
                }
                assert!(m.log_time >= 1_800_000_000_000_000_000);
            }
        }
        assert_eq!((headings, biases), (n, n));
        assert_eq!(r.status().mcap_errors, 0);
    }

    #[test]
    fn a_restart_into_the_same_root_opens_a_new_segment() {
        let dir = tempfile::tempdir().unwrap();
        let run = |t0: f64, fill: u8| {
            let mut r =
                Recorder::create(dir.path(), String::new(), 1 << 20, 1 << 30, None).unwrap();
            for k in 0..10 {
                r.chunk(t0 + k as f64 * 0.001, 0.0, Port::Imu, &[fill; 36]);
            }
            r.flush().unwrap();
        };
        // Two runs within the same second: the stamp is the same.
        run(0.0, 1);
        run(0.0, 2);
        let segs = segments(dir.path()).unwrap();
        assert_eq!(segs.len(), 2, "{segs:?}");
        assert!(segs[1].to_string_lossy().ends_with("-0001"), "{segs:?}");
        let c = crate::stream::capture::Capture::load(dir.path()).unwrap();
        assert!(!c.truncated, "{:?}", c.cuts);
        let fills: Vec<u8> = c.chunks().map(|(_, b)| b[0]).collect();
        assert_eq!(fills, [[1u8; 10], [2u8; 10]].concat());
    }

    #[test]
    fn resume_retries_at_a_bounded_interval_and_counts_what_was_lost() {
        let mut r = Resume::default();
        assert_eq!(r.before_chunk(0.0), Attempt::Write);
        assert_eq!(r.on_success(), None);
        // The first error starts an episode (logged); it lost that chunk and 4 unflushed.
        assert!(r.on_error(10.0, 5));
        assert!(!r.recording());
        assert_eq!((r.write_errors, r.episodes, r.chunks_lost), (1, 1, 5));
        // Until the retry is due, chunks are skipped and counted.
        assert_eq!(r.before_chunk(10.5), Attempt::Skip);
        assert_eq!(r.before_chunk(10.0 + RETRY_S - 0.001), Attempt::Skip);
        assert_eq!(r.chunks_lost, 7);
        // A failed retry is counted, not logged again, and pushes the next retry back.
        assert_eq!(r.before_chunk(10.0 + RETRY_S), Attempt::Reopen);
        assert!(!r.on_error(10.0 + RETRY_S, 1));
        assert_eq!((r.write_errors, r.episodes, r.chunks_lost), (2, 1, 8));
        assert_eq!(r.before_chunk(10.0 + 1.5 * RETRY_S), Attempt::Skip);
        // Space is back: the retry works and ends the episode with its count.
        assert_eq!(r.before_chunk(10.0 + 2.0 * RETRY_S), Attempt::Reopen);
        assert_eq!(r.on_success(), Some(9));
        assert!(r.recording());
        assert_eq!(r.before_chunk(20.0), Attempt::Write);
        // A second episode is counted apart; the totals carry on.
        assert!(r.on_error(30.0, 1));
        assert_eq!((r.write_errors, r.episodes, r.chunks_lost), (3, 2, 10));
        assert_eq!(r.before_chunk(30.0 + RETRY_S), Attempt::Reopen);
        assert_eq!(r.on_success(), Some(1));
    }

    #[test]
    fn a_write_error_is_survived_and_counted() {
        // A rotation that cannot create its segment (the root replaced by a file), then the
        // root restored: the recording resumes in a new segment.
        let base = tempfile::tempdir().unwrap();
        let root = base.path().join("rec");
        let mut r = Recorder::create(&root, String::new(), 4096, 1 << 30, None).unwrap();
        let mut t = 0.0;
        let mut feed = |r: &mut Recorder, n: usize, fill: u8| {
            for _ in 0..n {
                r.chunk(t, 0.0, Port::Imu, &[fill; 36]);
                t += 0.001;
            }
        };
        feed(&mut r, 100, 1);
        let moved = base.path().join("moved");
        std::fs::rename(&root, &moved).unwrap();
        std::fs::write(&root, "not a directory").unwrap();
        // 100 + 14 chunks pass 4096 bytes: the 115th has to open a segment and cannot.
        feed(&mut r, 100, 1);
        let st = r.status();
        assert_eq!((st.write_errors, st.episodes), (1, 1), "{st:?}");
        assert!(!st.recording);
        assert!(st.chunks_lost >= 86, "{st:?}");
        std::fs::remove_file(&root).unwrap();
        std::fs::rename(&moved, &root).unwrap();
        // Retry due RETRY_S after the error: chunks until then are lost, later ones recorded.
        feed(&mut r, 3000, 2);
        r.flush().unwrap();
        let st = r.status();
        assert!(st.recording, "{st:?}");
        assert_eq!(st.episodes, 1);
        assert_eq!(st.write_errors, 1, "{st:?}");
        let c = crate::stream::capture::Capture::load(&root).unwrap();
        assert!(!c.truncated, "{:?}", c.cuts);
        let recorded = c.timeline.len() as u64;
        assert_eq!(recorded + st.chunks_lost, 3200, "{st:?}");
        assert!(c.chunks().any(|(_, b)| b[0] == 2));
    }

    #[test]
    fn stamp_is_a_plausible_utc_time() {
        let s = chrono_like_stamp();
        assert_eq!(s.len(), 16, "{s}");
        assert!(s.starts_with("20") && s.ends_with('Z'), "{s}");
    }
}
