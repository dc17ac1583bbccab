//! Recording of every chunk the filter thread takes, in its order and with its arrival time,
//! as capture segments (`crate::capture` layout) under one directory, so a sea trial can be
//! replayed offline or through ptys exactly as it ran. Size-bounded: a segment is closed at
//! `segment_bytes`, and the oldest segments are removed beyond `max_bytes`. Crash-safe by the
//! capture layout: a segment cut by power loss reads back up to the cut. Each segment carries
//! the settings the daemon ran with (`estimator.toml`), so the replay computes the same thing.

use std::path::{Path, PathBuf};

use crate::capture::{CaptureError, CaptureWriter, ESTIMATOR_FILE, segments};
use crate::sim::Port;

/// Segments are flushed to disk at least this often (s of host time).
const FLUSH_EVERY_S: f64 = 1.0;

pub struct Recorder {
    root: PathBuf,
    settings_toml: String,
    segment_bytes: u64,
    max_bytes: u64,
    writer: Option<CaptureWriter>,
    written: u64,
    segment_index: u64,
    last_flush_s: f64,
}

impl Recorder {
    /// Starts recording under `root` (created). `settings_toml` goes into each segment.
    pub fn create(
        root: &Path,
        settings_toml: String,
        segment_bytes: u64,
        max_bytes: u64,
    ) -> Result<Self, CaptureError> {
        std::fs::create_dir_all(root).map_err(|source| CaptureError::Io {
            path: root.to_path_buf(),
            source,
        })?;
        let mut r = Self {
            root: root.to_path_buf(),
            settings_toml,
            segment_bytes: segment_bytes.max(4096),
            max_bytes: max_bytes.max(segment_bytes),
            writer: None,
            written: 0,
            segment_index: 0,
            last_flush_s: 0.0,
        };
        r.open_segment()?;
        Ok(r)
    }

    fn open_segment(&mut self) -> Result<(), CaptureError> {
        let stamp = chrono_like_stamp();
        let dir = self.root.join(format!("{stamp}-{:04}", self.segment_index));
        self.segment_index += 1;
        let w = CaptureWriter::create(&dir, false)?;
        w.side_file(ESTIMATOR_FILE, &self.settings_toml)?;
        tracing::info!("recording to {}", dir.display());
        self.writer = Some(w);
        self.written = 0;
        self.prune()
    }

    /// Removes the oldest segments while the recording exceeds `max_bytes`.
    fn prune(&self) -> Result<(), CaptureError> {
        let mut segs = segments(&self.root)?;
        let size = |p: &Path| -> u64 {
            std::fs::read_dir(p)
                .map(|d| {
                    d.filter_map(|e| e.ok()?.metadata().ok())
                        .map(|m| m.len())
                        .sum()
                })
                .unwrap_or(0)
        };
        let mut total: u64 = segs.iter().map(|p| size(p)).sum();
        while total > self.max_bytes && segs.len() > 1 {
            let oldest = segs.remove(0);
            total = total.saturating_sub(size(&oldest));
            tracing::info!(
                "recording: removing {} (over {} bytes)",
                oldest.display(),
                self.max_bytes
            );
            std::fs::remove_dir_all(&oldest).map_err(|source| CaptureError::Io {
                path: oldest.clone(),
                source,
            })?;
        }
        Ok(())
    }

    /// Appends one chunk; rotates when the segment is full.
    pub fn chunk(&mut self, mono_s: f64, port: Port, bytes: &[u8]) -> Result<(), CaptureError> {
        if self.written >= self.segment_bytes {
            if let Some(mut w) = self.writer.take() {
                w.flush()?;
            }
            self.open_segment()?;
        }
        if let Some(w) = self.writer.as_mut() {
            w.chunk(mono_s, port, bytes)?;
            self.written += bytes.len() as u64;
            if mono_s - self.last_flush_s >= FLUSH_EVERY_S {
                self.last_flush_s = mono_s;
                w.flush()?;
            }
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), CaptureError> {
        match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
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
        )
        .unwrap();
        for k in 0..600 {
            r.chunk(k as f64 * 0.001, Port::Imu, &[0u8; 36]).unwrap();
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
    fn stamp_is_a_plausible_utc_time() {
        let s = chrono_like_stamp();
        assert_eq!(s.len(), 16, "{s}");
        assert!(s.starts_with("20") && s.ends_with('Z'), "{s}");
    }
}
