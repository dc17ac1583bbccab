//! `[state]`: the warm-start state file's directory, its write interval, the age past which it
//! is not used and the repeatability added to a loaded bias, with their checks.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::Refusal;

/// `[state]`: the warm-start state file (the learnt gyro bias kept across restarts).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateSection {
    /// State directory. None: `$STATE_DIRECTORY` when systemd set it (`StateDirectory=`),
    /// else no state is kept. `run --state-dir DIR` overrides both.
    pub dir: Option<PathBuf>,
    /// While converged, the bias is written every this many seconds of IMU time, s.
    pub write_interval_s: f64,
    /// A file older than this (wall clock) gives a cold start, h.
    pub max_age_h: f64,
    /// σ added root-sum-square to a loaded bias for the gyro's turn-on bias repeatability,
    /// deg/s (a FOG: a few thousandths; a MEMS gyro: 0.05 or more).
    pub turn_on_repeatability_dps: f64,
}

impl Default for StateSection {
    fn default() -> Self {
        Self {
            dir: None,
            write_interval_s: 10.0,
            max_age_h: 72.0,
            turn_on_repeatability_dps: 0.005,
        }
    }
}

impl StateSection {
    /// The state directory in use: the configured one (file or flag), else systemd's
    /// `$STATE_DIRECTORY` (its first entry: systemd separates several with ':'), else none.
    pub fn resolve_dir(&self, state_directory_env: Option<&std::ffi::OsStr>) -> Option<PathBuf> {
        if let Some(d) = &self.dir {
            return Some(d.clone());
        }
        let env = state_directory_env?.to_str()?;
        env.split(':').find(|d| !d.is_empty()).map(PathBuf::from)
    }
}

impl StateSection {
    /// A non-empty directory, an interval of 1-3600 s, an age in (0, 8760] h, a repeatability in [0, 10] deg/s.
    pub(super) fn check(&self) -> Result<(), Refusal> {
        let bad = |key: &str, reason: String| (key.to_string(), reason);
        let st = self;
        if st.dir.as_ref().is_some_and(|d| d.as_os_str().is_empty()) {
            return Err(bad("state.dir", "must not be empty".into()));
        }
        let wi = st.write_interval_s;
        if !(wi.is_finite() && (1.0..=3600.0).contains(&wi)) {
            return Err(bad(
                "state.write_interval_s",
                format!("{wi}: must be in [1, 3600] s"),
            ));
        }
        if !(st.max_age_h.is_finite() && st.max_age_h > 0.0 && st.max_age_h <= 8760.0) {
            return Err(bad(
                "state.max_age_h",
                format!("{}: must be in (0, 8760] h", st.max_age_h),
            ));
        }
        let rep = st.turn_on_repeatability_dps;
        if !(rep.is_finite() && (0.0..=10.0).contains(&rep)) {
            return Err(bad(
                "state.turn_on_repeatability_dps",
                format!("{rep}: must be in [0, 10] deg/s"),
            ));
        }
        Ok(())
    }
}
