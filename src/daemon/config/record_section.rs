//! `[record]`: the raw recording's root, its segment and total sizes and its MCAP, with their
//! checks.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::Refusal;

/// `[record]`: raw recording of both ports (for replay of a sea trial).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordSection {
    /// Recording root (None: no recording). `run --record DIR` sets it.
    pub dir: Option<PathBuf>,
    /// A segment is closed at this size, MiB.
    pub segment_mib: u64,
    /// The oldest segments are removed beyond this total, MiB.
    pub max_mib: u64,
    /// Each segment also holds `run.mcap`: the published estimates, the filter's counters and
    /// the raw samples, for Foxglove (`attituded::export`). It is complete when the segment
    /// closes; the raw capture beside it is the crash-safe record. Off by default: it takes
    /// about four times the raw capture's bytes out of the same `max_mib`.
    pub mcap: bool,
}

impl Default for RecordSection {
    fn default() -> Self {
        Self {
            dir: None,
            segment_mib: 64,
            max_mib: 2048,
            mcap: false,
        }
    }
}

/// The largest `segment_mib` and `max_mib` accepted (1 TiB).
pub const RECORD_MAX_MIB: u64 = 1_048_576;

impl RecordSection {
    /// `segment_mib` in bytes (saturating: never wraps).
    pub fn segment_bytes(&self) -> u64 {
        self.segment_mib.saturating_mul(1 << 20)
    }

    /// `max_mib` in bytes (saturating: never wraps).
    pub fn max_bytes(&self) -> u64 {
        self.max_mib.saturating_mul(1 << 20)
    }
}

impl RecordSection {
    /// A non-empty root; sizes of 1-`RECORD_MAX_MIB` MiB, the total at least a segment.
    pub(super) fn check(&self) -> Result<(), Refusal> {
        let bad = |key: &str, reason: String| (key.to_string(), reason);
        let r = self;
        if r.dir.as_ref().is_some_and(|d| d.as_os_str().is_empty()) {
            return Err(bad("record.dir", "must not be empty".into()));
        }
        for (k, v) in [
            ("record.segment_mib", r.segment_mib),
            ("record.max_mib", r.max_mib),
        ] {
            if !(1..=RECORD_MAX_MIB).contains(&v) {
                return Err(bad(k, format!("{v} MiB: must be 1-{RECORD_MAX_MIB}")));
            }
        }
        if r.max_mib < r.segment_mib {
            return Err(bad(
                "record.max_mib",
                format!(
                    "{} MiB: must be >= segment_mib ({})",
                    r.max_mib, r.segment_mib
                ),
            ));
        }
        Ok(())
    }
}
