//! The warm-start state file: the gyro bias a converged filter learnt, its σ, when it was
//! written and the installation it was learnt with, so a restarted daemon need not learn the
//! bias again. Pure: text in and out, every clock reading passed in; the daemon's
//! `state_file` module does the reading, the atomic writing and the logging.
//!
//! A file is used only when it parses, has this `VERSION`, is not older than the configured
//! maximum age nor from the future, and describes the same installation (`Installation`);
//! otherwise the start is cold, for a typed `ColdReason`. A used bias has its σ grown by the
//! random walk over the time since it was written, plus a turn-on repeatability.
//!
//! The time since it was written comes from the monotonic clock when the file was written in
//! this boot (its boot id and boot time), whatever the wall clock did meanwhile. Across a
//! reboot it comes from the wall clock, unless the file says its clock was not synchronised
//! when it was written, or it was and the clock is not now: then the date says nothing, and the
//! file is taken as if as old as the policy allows (its σ grown accordingly) for the
//! estimator's probation to judge by its content.

use serde::{Deserialize, Serialize};

use crate::estimator::config::{AngleUnit, GyroOutput};
use crate::estimator::{BiasBelief, EstimatorConfig};
use crate::protocol::kvh::ImuFormat;

/// The state file format's version; a file of another version gives a cold start.
pub const VERSION: i64 = 1;

/// A file written up to this far in the future (wall clock) is still accepted, s: a
/// synchronised clock slewed or stepped back a little must not throw a good bias away; more
/// than this is a clock that was wrong at the write or is now.
pub const FUTURE_TOLERANCE_S: f64 = 60.0;
/// The longest boot id a file may hold (the kernel's is a 36-character UUID).
const MAX_BOOT_ID_LEN: usize = 64;

/// What the host's clocks say at a write or a load: read by the daemon, passed in here.
#[derive(Clone, Debug, PartialEq)]
pub struct HostClock {
    /// Wall-clock time, s since 1970.
    pub unix_s: f64,
    /// Whether the kernel holds the wall clock synchronised (NTP, chrony, gpsd); None when
    /// it cannot tell.
    pub synced: Option<bool>,
    /// This boot's id and the time since it (counting suspend), s, when known.
    pub boot: Option<(String, f64)>,
}

impl HostClock {
    /// A wall-clock reading alone (no sync state, no boot clock).
    pub fn wall(unix_s: f64) -> Self {
        Self {
            unix_s,
            synced: None,
            boot: None,
        }
    }
}

/// Which clock a loaded file's age came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgeSource {
    /// The monotonic boot clock: written in this boot.
    Boot,
    /// The wall clock.
    WallClock,
    /// Neither can be trusted: the age is taken as the policy's maximum.
    Unknown,
}

impl AgeSource {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Boot => "boot",
            Self::WallClock => "wall_clock",
            Self::Unknown => "unknown",
        }
    }
}

/// Floats of the installation that differ by less than this are the same value (a file
/// written and read back is exact; this only absorbs hand-edited last digits).
const SAME_FLOAT: f64 = 1e-9;

/// What would make a learnt bias wrong for this daemon. The serial port path is left out on
/// purpose: device names change between boots (udev, USB enumeration) while the unit stays
/// the same. Swapping the IMU for another unit of the same model is not visible here; the
/// estimator's χ² check of the first innovations is what catches a bias that no longer fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Installation {
    /// The vehicle id: a state directory copied from another boat is not this boat's.
    pub vehicle: String,
    pub imu_format: ImuFormat,
    pub imu_rate_hz: f64,
    pub gyro_output: GyroOutput,
    pub gyro_unit: AngleUnit,
    /// The bias is learnt in body axes: a different mounting rotates it.
    pub mount_rpy_deg: [f64; 3],
    pub lever_arm_m: [f64; 3],
    /// The Earth rate removed depends on it; a bias learnt without removal holds the Earth
    /// rate. Absent: no Earth-rate removal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latitude_deg: Option<f64>,
}

impl Installation {
    /// The installation a daemon with these settings runs.
    pub fn of(vehicle: &str, imu_format: ImuFormat, est: &EstimatorConfig) -> Self {
        Self {
            vehicle: vehicle.to_string(),
            imu_format,
            imu_rate_hz: est.imu_rate_hz,
            gyro_output: est.gyro_output,
            gyro_unit: est.gyro_unit,
            mount_rpy_deg: est.mount_rpy_deg,
            lever_arm_m: est.lever_arm_m,
            latitude_deg: est.latitude_deg,
        }
    }

    /// The first key on which `self` (the file's) and `now` differ, with both values.
    pub fn first_difference(&self, now: &Self) -> Option<(&'static str, String, String)> {
        let same = |a: f64, b: f64| (a - b).abs() <= SAME_FLOAT * a.abs().max(b.abs()).max(1.0);
        let same3 = |a: &[f64; 3], b: &[f64; 3]| a.iter().zip(b).all(|(x, y)| same(*x, *y));
        let show = |v: &dyn std::fmt::Debug| format!("{v:?}");
        if self.vehicle != now.vehicle {
            return Some(("vehicle", show(&self.vehicle), show(&now.vehicle)));
        }
        if self.imu_format != now.imu_format {
            return Some(("imu_format", show(&self.imu_format), show(&now.imu_format)));
        }
        if !same(self.imu_rate_hz, now.imu_rate_hz) {
            return Some((
                "imu_rate_hz",
                show(&self.imu_rate_hz),
                show(&now.imu_rate_hz),
            ));
        }
        if self.gyro_output != now.gyro_output {
            return Some((
                "gyro_output",
                show(&self.gyro_output),
                show(&now.gyro_output),
            ));
        }
        if self.gyro_unit != now.gyro_unit {
            return Some(("gyro_unit", show(&self.gyro_unit), show(&now.gyro_unit)));
        }
        if !same3(&self.mount_rpy_deg, &now.mount_rpy_deg) {
            return Some((
                "mount_rpy_deg",
                show(&self.mount_rpy_deg),
                show(&now.mount_rpy_deg),
            ));
        }
        if !same3(&self.lever_arm_m, &now.lever_arm_m) {
            return Some((
                "lever_arm_m",
                show(&self.lever_arm_m),
                show(&now.lever_arm_m),
            ));
        }
        let lat_same = match (self.latitude_deg, now.latitude_deg) {
            (None, None) => true,
            (Some(a), Some(b)) => same(a, b),
            _ => false,
        };
        if !lat_same {
            return Some((
                "latitude_deg",
                show(&self.latitude_deg),
                show(&now.latitude_deg),
            ));
        }
        None
    }
}

/// The file's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateFile {
    pub version: i64,
    /// The program that wrote it (for a reader; not checked).
    #[serde(default)]
    pub written_by: String,
    /// Host wall-clock time of the write, s since 1970 (the age is counted from it).
    pub written_unix_s: f64,
    /// The writer's IMU time and uptime at the write, s (for a reader; not checked).
    pub imu_time_s: f64,
    pub uptime_s: f64,
    /// Whether the host's wall clock was synchronised at the write (absent: not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_synced: Option<bool>,
    /// The boot the file was written in and the time since it then, s: within that boot
    /// the age is counted on this monotonic clock. Absent from older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boot_id: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boot_time_s: Option<f64>,
    /// Gyro bias, body axes, deg/s, and its σ.
    pub bias_dps: [f64; 3],
    pub std_dps: [f64; 3],
    /// The compass deviation curve and lag learnt with it (docs/model.md §14), when the
    /// learner had one; it seeds the next start's learner. Absent from older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deviation: Option<crate::estimator::deviation::DeviationCurve>,
    /// The accelerometer bias learnt with it (the navigator's, once the data taught it);
    /// it starts the next navigator's. Absent from older files and the report filter's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel: Option<crate::estimator::bias_memory::AccelBelief>,
    pub installation: Installation,
}

/// Why a state file's text is not a state file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateFileError {
    #[error("not a state file: {0}")]
    Syntax(String),
    #[error("version {found}, this program reads version {VERSION}")]
    Version { found: i64 },
    #[error("unusable bias: {0}")]
    Unusable(String),
    #[error("cannot encode: {0}")]
    Encode(String),
}

/// The comment at the top of a written file.
const HEADER: &str = "# attituded warm-start state: the gyro bias learnt by a converged filter.\n\
# Written by the daemon (atomically); delete it to force a cold start.\n";

impl StateFile {
    /// A record of `belief` written now, by the wall clock alone.
    pub fn new(
        belief: BiasBelief,
        installation: Installation,
        written_unix_s: f64,
        imu_time_s: f64,
        uptime_s: f64,
    ) -> Self {
        Self::at(
            belief,
            installation,
            &HostClock::wall(written_unix_s),
            imu_time_s,
            uptime_s,
        )
    }

    /// A record of `belief` written at `clock`.
    pub fn at(
        belief: BiasBelief,
        installation: Installation,
        clock: &HostClock,
        imu_time_s: f64,
        uptime_s: f64,
    ) -> Self {
        Self {
            version: VERSION,
            written_by: format!("attituded {}", env!("CARGO_PKG_VERSION")),
            written_unix_s: clock.unix_s,
            imu_time_s,
            uptime_s,
            clock_synced: clock.synced,
            boot_id: clock.boot.as_ref().map(|(id, _)| id.clone()),
            boot_time_s: clock.boot.as_ref().map(|(_, t)| *t),
            bias_dps: belief.bias_dps,
            std_dps: belief.std_dps,
            deviation: None,
            accel: None,
            installation,
        }
    }

    pub fn belief(&self) -> BiasBelief {
        BiasBelief {
            bias_dps: self.bias_dps,
            std_dps: self.std_dps,
        }
    }

    /// The file's text (TOML with a comment header).
    pub fn to_text(&self) -> Result<String, StateFileError> {
        if !self.belief().is_usable() || !self.written_unix_s.is_finite() {
            return Err(StateFileError::Unusable(format!(
                "bias {:?}, σ {:?}, written {}",
                self.bias_dps, self.std_dps, self.written_unix_s
            )));
        }
        let body = toml::to_string(self).map_err(|e| StateFileError::Encode(e.to_string()))?;
        Ok(format!("{HEADER}{body}"))
    }

    /// Parses a file's text: the version first (a newer format is reported as such, not as
    /// a syntax error), then every field; the bias must be finite and every σ > 0.
    pub fn parse(text: &str) -> Result<Self, StateFileError> {
        let syntax = |e: &dyn std::fmt::Display| {
            StateFileError::Syntax(e.to_string().trim().replace('\n', " "))
        };
        let table: toml::Table = text.parse().map_err(|e| syntax(&e))?;
        let version = match table.get("version") {
            Some(toml::Value::Integer(v)) => *v,
            Some(other) => return Err(syntax(&format!("version = {other}: not an integer"))),
            None => return Err(syntax(&"no `version` key")),
        };
        if version != VERSION {
            return Err(StateFileError::Version { found: version });
        }
        let file: StateFile = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| syntax(&e))?;
        if !file.belief().is_usable() {
            return Err(StateFileError::Unusable(format!(
                "bias {:?}, σ {:?} (must be finite, σ > 0)",
                file.bias_dps, file.std_dps
            )));
        }
        if !file.written_unix_s.is_finite() {
            return Err(StateFileError::Unusable(format!(
                "written_unix_s = {}",
                file.written_unix_s
            )));
        }
        if file
            .boot_id
            .as_ref()
            .is_some_and(|id| id.len() > MAX_BOOT_ID_LEN)
            || file
                .boot_time_s
                .is_some_and(|t| !(t.is_finite() && t >= 0.0))
            || file.boot_id.is_some() != file.boot_time_s.is_some()
        {
            return Err(StateFileError::Unusable(format!(
                "boot_id {:?} with boot_time_s {:?} (both or neither; at most {MAX_BOOT_ID_LEN} characters, a time ≥ 0)",
                file.boot_id.as_deref().map(crate::validate::abridged),
                file.boot_time_s
            )));
        }
        Ok(file)
    }
}

/// How a state file is judged and aged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadPolicy {
    /// Older than this (wall clock), the file is stale, s.
    pub max_age_s: f64,
    /// The bias random walk, deg/s/√s (the estimator's `noise.gyro_bias_rw_dps_rt_s`).
    pub rw_dps_rt_s: f64,
    /// σ added root-sum-square for the gyro's turn-on bias repeatability, deg/s.
    pub turn_on_repeatability_dps: f64,
}

/// Why a start was cold (the filter began from zero bias with the prior σ).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ColdReason {
    /// No state directory is configured: nothing is loaded or written.
    #[error("no state directory configured")]
    NoStateDir,
    /// No file yet (the first start, or one deleted by hand): the normal cold start.
    #[error("no state file")]
    NoFile,
    #[error("cannot read: {0}")]
    Unreadable(String),
    #[error("{0}")]
    Corrupt(StateFileError),
    #[error("stale: written {age_h:.1} h ago (state.max_age_h = {max_age_h})")]
    Stale { age_h: f64, max_age_h: f64 },
    #[error("written {ahead_s:.0} s in the future (is the clock right?)")]
    FromFuture { ahead_s: f64 },
    #[error("different installation: {key} was {file}, is {now}")]
    Installation {
        key: &'static str,
        file: String,
        now: String,
    },
    /// The estimator's first innovations contradicted the file's bias.
    #[error("the data rejected the file's bias (χ²)")]
    Rejected,
}

impl ColdReason {
    /// A short code for the status message.
    pub fn code(&self) -> &'static str {
        match self {
            Self::NoStateDir => "no_state_dir",
            Self::NoFile => "no_file",
            Self::Unreadable(_) => "unreadable",
            Self::Corrupt(StateFileError::Version { .. }) => "version",
            Self::Corrupt(_) => "corrupt",
            Self::Stale { .. } => "stale",
            Self::FromFuture { .. } => "future",
            Self::Installation { .. } => "installation",
            Self::Rejected => "rejected",
        }
    }

    /// True when a file existed but was not used: counted in status and logged as a warning.
    /// A missing file or directory is the ordinary first start.
    pub fn counts(&self) -> bool {
        !matches!(self, Self::NoStateDir | Self::NoFile)
    }
}

/// A state file accepted for a warm start.
#[derive(Clone, Debug, PartialEq)]
pub struct Accepted {
    pub file: StateFile,
    /// Age of the file at the start, s (0 for a file slightly from the future; the policy's
    /// maximum when no clock can tell).
    pub age_s: f64,
    /// The clock the age came from.
    pub age_from: AgeSource,
    /// The file's belief aged to now: what the filter starts from.
    pub belief: BiasBelief,
}

/// The file's age at `clock`, and which clock said it.
fn age_of(file: &StateFile, clock: &HostClock, policy: &LoadPolicy) -> (f64, AgeSource) {
    if let (Some(id), Some(then), Some((now_id, now_t))) =
        (&file.boot_id, file.boot_time_s, &clock.boot)
    {
        if id == now_id && *now_t >= then {
            return (now_t - then, AgeSource::Boot);
        }
    }
    let undated = file.clock_synced == Some(false)
        || (file.clock_synced == Some(true) && clock.synced == Some(false));
    if undated {
        (policy.max_age_s, AgeSource::Unknown)
    } else {
        (clock.unix_s - file.written_unix_s, AgeSource::WallClock)
    }
}

/// Judges a parsed file at `clock` for installation `now`.
pub fn accept(
    file: StateFile,
    now: &Installation,
    clock: &HostClock,
    policy: &LoadPolicy,
) -> Result<Accepted, ColdReason> {
    let (age_s, age_from) = age_of(&file, clock, policy);
    if age_s < -FUTURE_TOLERANCE_S {
        return Err(ColdReason::FromFuture { ahead_s: -age_s });
    }
    if age_s > policy.max_age_s {
        return Err(ColdReason::Stale {
            age_h: age_s / 3600.0,
            max_age_h: policy.max_age_s / 3600.0,
        });
    }
    if let Some((key, was, is)) = file.installation.first_difference(now) {
        return Err(ColdReason::Installation {
            key,
            file: was,
            now: is,
        });
    }
    let age_s = age_s.max(0.0);
    let belief = file
        .belief()
        .aged(age_s, policy.rw_dps_rt_s, policy.turn_on_repeatability_dps);
    Ok(Accepted {
        file,
        age_s,
        age_from,
        belief,
    })
}

/// Parses and judges a file's text.
pub fn load(
    text: &str,
    now: &Installation,
    clock: &HostClock,
    policy: &LoadPolicy,
) -> Result<Accepted, ColdReason> {
    let file = StateFile::parse(text).map_err(ColdReason::Corrupt)?;
    accept(file, now, clock, policy)
}

/// When the filter thread hands a belief to the writer: at the first converged frame, then
/// every `interval_s` of IMU time while converged; at shutdown only if the filter converged
/// at some point (a belief that never converged would overwrite a better file with a worse
/// one on a brief run).
#[derive(Clone, Copy, Debug)]
pub struct WriteSchedule {
    interval_s: f64,
    next_s: f64,
    ever_converged: bool,
}

impl WriteSchedule {
    pub fn new(interval_s: f64) -> Self {
        Self {
            interval_s,
            next_s: f64::NEG_INFINITY,
            ever_converged: false,
        }
    }

    /// Whether to write at IMU time `t_s` with the filter `converged` or not.
    pub fn due(&mut self, t_s: f64, converged: bool) -> bool {
        if !converged {
            return false;
        }
        self.ever_converged = true;
        // IMU time restarts at 0 only with a new process; a step back still writes.
        if t_s >= self.next_s || t_s + self.interval_s < self.next_s {
            self.next_s = t_s + self.interval_s;
            return true;
        }
        false
    }

    /// Whether the final write at shutdown is wanted.
    pub fn write_at_shutdown(&self) -> bool {
        self.ever_converged
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn installation() -> Installation {
        let est = EstimatorConfig {
            latitude_deg: Some(34.7),
            lever_arm_m: [0.4, 0.0, -0.3],
            ..EstimatorConfig::default()
        };
        Installation::of("umv1", ImuFormat::A, &est)
    }

    fn file(written: f64) -> StateFile {
        StateFile::new(
            BiasBelief {
                bias_dps: [0.5, -0.7, 0.9],
                std_dps: [0.004, 0.005, 0.012],
            },
            installation(),
            written,
            123.0,
            130.0,
        )
    }

    fn policy() -> LoadPolicy {
        LoadPolicy {
            max_age_s: 72.0 * 3600.0,
            rw_dps_rt_s: 4e-4,
            turn_on_repeatability_dps: 0.003,
        }
    }

    const NOW: f64 = 1_700_000_000.0;

    #[test]
    fn written_file_reads_back_and_is_aged() {
        let text = file(NOW - 100.0).to_text().unwrap();
        assert!(text.starts_with("# attituded"), "{text}");
        assert!(text.contains("[installation]"), "{text}");
        let a = load(&text, &installation(), &HostClock::wall(NOW), &policy()).unwrap();
        assert_eq!(a.file, file(NOW - 100.0));
        assert_eq!(a.age_s, 100.0);
        assert_eq!(a.belief.bias_dps, [0.5, -0.7, 0.9]);
        // 0.004² + (4e-4)²·100 + 0.003² = 1.6e-5 + 1.6e-5 + 9e-6 = 4.1e-5
        assert!((a.belief.std_dps[0] - 4.1e-5f64.sqrt()).abs() < 1e-12);
        // A file a little from the future is aged by zero, never shrunk.
        let b = load(
            &text,
            &installation(),
            &HostClock::wall(NOW - 130.0),
            &policy(),
        )
        .unwrap();
        assert_eq!(b.age_s, 0.0);
        assert!((b.belief.std_dps[0] - 2.5e-5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_learnt_deviation_curve_reads_back_and_older_files_have_none() {
        use crate::estimator::deviation::{DeviationCurve, DeviationStd};
        let plain = file(NOW).to_text().unwrap();
        assert!(!plain.contains("deviation"), "{plain}");
        assert_eq!(
            load(&plain, &installation(), &HostClock::wall(NOW), &policy())
                .unwrap()
                .file
                .deviation,
            None
        );
        let curve = DeviationCurve {
            a_deg: None,
            b_deg: 0.8,
            c_deg: -0.9,
            lag_s: 0.45,
            std: DeviationStd {
                a_deg: None,
                b_deg: 0.04,
                c_deg: 0.03,
                lag_s: 0.003,
            },
        };
        let mut f = file(NOW);
        f.deviation = Some(curve);
        let text = f.to_text().unwrap();
        let a = load(&text, &installation(), &HostClock::wall(NOW), &policy()).unwrap();
        assert_eq!(a.file.deviation, Some(curve), "{text}");
    }

    #[test]
    fn a_learnt_accelerometer_bias_reads_back_and_older_files_have_none() {
        use crate::estimator::bias_memory::AccelBelief;
        let plain = file(NOW).to_text().unwrap();
        assert!(!plain.contains("accel"), "{plain}");
        let older = load(&plain, &installation(), &HostClock::wall(NOW), &policy()).unwrap();
        assert_eq!(older.file.accel, None);
        let accel = AccelBelief {
            bias_mps2: [0.059, -0.039, 0.029],
            std_mps2: [5e-4, 5e-4, 3e-4],
        };
        let mut f = file(NOW);
        f.accel = Some(accel);
        let text = f.to_text().unwrap();
        assert!(text.contains("[accel]"), "{text}");
        let a = load(&text, &installation(), &HostClock::wall(NOW), &policy()).unwrap();
        assert_eq!(a.file.accel, Some(accel), "{text}");
        // A field the table does not know is refused like any other.
        let bad = text.replace("std_mps2", "sigma_mps2");
        assert!(
            load(&bad, &installation(), &HostClock::wall(NOW), &policy()).is_err(),
            "{bad}"
        );
    }

    #[test]
    fn garbage_and_damaged_files_are_corrupt() {
        let good = file(NOW).to_text().unwrap();
        let cases = [
            "\u{0}\u{1}garbage\u{ff}".to_string(),
            String::new(),
            good.replace("version = 1", "version = \"1\""),
            good.replace("bias_dps", "bais_dps"),
            good[..good.len() / 2].to_string(),
            good.replace("[installation]", "[installation]\nserial = \"x\""),
        ];
        for text in cases {
            let err = load(&text, &installation(), &HostClock::wall(NOW), &policy()).unwrap_err();
            assert_eq!(err.code(), "corrupt", "{text:?}: {err}");
            assert!(err.counts());
        }
        let nan = good.replace("0.005", "nan");
        let err = load(&nan, &installation(), &HostClock::wall(NOW), &policy()).unwrap_err();
        assert!(
            matches!(err, ColdReason::Corrupt(StateFileError::Unusable(_))),
            "{err}"
        );
        let zero = good.replace("0.012", "0.0");
        assert!(load(&zero, &installation(), &HostClock::wall(NOW), &policy()).is_err());
    }

    #[test]
    fn another_version_is_reported_as_such() {
        let text = file(NOW)
            .to_text()
            .unwrap()
            .replace("version = 1", "version = 2");
        let err = load(&text, &installation(), &HostClock::wall(NOW), &policy()).unwrap_err();
        assert_eq!(
            err,
            ColdReason::Corrupt(StateFileError::Version { found: 2 })
        );
        assert_eq!(err.code(), "version");
        assert!(err.to_string().contains("version 2"), "{err}");
    }

    #[test]
    fn stale_and_future_files_are_cold() {
        let p = policy();
        let old = file(NOW - p.max_age_s - 1.0).to_text().unwrap();
        let err = load(&old, &installation(), &HostClock::wall(NOW), &p).unwrap_err();
        assert!(matches!(err, ColdReason::Stale { .. }), "{err}");
        assert!(err.to_string().contains("72.0 h ago"), "{err}");
        let just = file(NOW - p.max_age_s + 1.0).to_text().unwrap();
        assert!(load(&just, &installation(), &HostClock::wall(NOW), &p).is_ok());
        let future = file(NOW + FUTURE_TOLERANCE_S + 1.0).to_text().unwrap();
        let err = load(&future, &installation(), &HostClock::wall(NOW), &p).unwrap_err();
        assert_eq!(err.code(), "future", "{err}");
    }

    /// A file written under a wrong clock (+1 h, a clock set by hand: not synchronised) is
    /// taken by its content, as old as the policy allows, instead of a cold start from the
    /// future; within one boot the monotonic clock gives the age whatever the wall clock
    /// did; a synchronised file 4 min ahead of a synchronised clock is from the future.
    #[test]
    fn the_age_comes_from_the_boot_clock_or_is_unknown_when_the_date_cannot_be_trusted() {
        let p = policy();
        let at = |unix_s: f64, synced: Option<bool>, boot: Option<(&str, f64)>| HostClock {
            unix_s,
            synced,
            boot: boot.map(|(id, t)| (id.to_string(), t)),
        };
        let plain = file(0.0);
        let written = |clock: &HostClock| {
            StateFile::at(plain.belief(), installation(), clock, 123.0, 130.0)
                .to_text()
                .unwrap()
        };
        let load_at = |text: &str, clock: &HostClock| load(text, &installation(), clock, &p);
        let wrong_clock = written(&at(NOW + 3600.0, Some(false), Some(("boot-a", 500.0))));
        // The next boot, with the clock right.
        let a = load_at(&wrong_clock, &at(NOW, Some(true), Some(("boot-b", 30.0)))).unwrap();
        assert_eq!((a.age_from, a.age_s), (AgeSource::Unknown, p.max_age_s));
        let aged = plain
            .belief()
            .aged(p.max_age_s, p.rw_dps_rt_s, p.turn_on_repeatability_dps);
        assert_eq!(a.belief, aged);
        // The same boot, the clock set right meanwhile: 60 s on the boot clock.
        let a = load_at(&wrong_clock, &at(NOW, Some(true), Some(("boot-a", 560.0)))).unwrap();
        assert_eq!((a.age_from, a.age_s), (AgeSource::Boot, 60.0));
        // Synchronised then and now, 4 min apart the wrong way: from the future.
        let ahead = written(&at(NOW + 240.0, Some(true), Some(("boot-a", 500.0))));
        let err = load_at(&ahead, &at(NOW, Some(true), Some(("boot-b", 30.0)))).unwrap_err();
        assert_eq!(err.code(), "future", "{err}");
        // Synchronised then, not now (a reboot before NTP or GNSS set the clock): undated.
        let a = load_at(&ahead, &at(NOW, Some(false), Some(("boot-b", 30.0)))).unwrap();
        assert_eq!(a.age_from, AgeSource::Unknown);
        // A file that says nothing of its clock is judged by the wall clock, as before.
        let older = file(NOW - 100.0).to_text().unwrap();
        assert!(
            !older.contains("boot_id") && !older.contains("clock_synced"),
            "{older}"
        );
        let a = load_at(&older, &at(NOW, Some(false), None)).unwrap();
        assert_eq!((a.age_from, a.age_s), (AgeSource::WallClock, 100.0));
        // A boot id without its time, or an endless one, is not a state file.
        let torn = wrong_clock.replace("boot_time_s = 500.0\n", "");
        assert!(load_at(&torn, &HostClock::wall(NOW)).is_err());
        let long = wrong_clock.replace("boot-a", &"b".repeat(65));
        let err = load_at(&long, &HostClock::wall(NOW)).unwrap_err();
        assert_eq!(err.code(), "corrupt", "{err}");
    }

    #[test]
    fn each_installation_key_is_compared() {
        let now = installation();
        type Change = (&'static str, fn(&mut Installation));
        let changes: [Change; 8] = [
            ("vehicle", |i| i.vehicle = "umv2".into()),
            ("imu_format", |i| i.imu_format = ImuFormat::C),
            ("imu_rate_hz", |i| i.imu_rate_hz = 500.0),
            ("gyro_output", |i| i.gyro_output = GyroOutput::DeltaAngle),
            ("gyro_unit", |i| i.gyro_unit = AngleUnit::Deg),
            ("mount_rpy_deg", |i| i.mount_rpy_deg[2] = 90.0),
            ("lever_arm_m", |i| i.lever_arm_m[0] = 0.5),
            ("latitude_deg", |i| i.latitude_deg = None),
        ];
        for (key, change) in changes {
            let mut f = file(NOW);
            change(&mut f.installation);
            let text = f.to_text().unwrap();
            let err = load(&text, &now, &HostClock::wall(NOW), &policy()).unwrap_err();
            match &err {
                ColdReason::Installation { key: k, .. } => assert_eq!(*k, key, "{err}"),
                other => panic!("{key}: {other}"),
            }
            assert_eq!(err.code(), "installation");
        }
        // The last digits of a hand-edited float do not count.
        let mut f = file(NOW);
        f.installation.lever_arm_m[0] = 0.4 + 1e-12;
        assert!(f.installation.first_difference(&now).is_none());
    }

    #[test]
    fn unusable_beliefs_are_not_written() {
        let mut f = file(NOW);
        f.std_dps[1] = 0.0;
        assert!(matches!(f.to_text(), Err(StateFileError::Unusable(_))));
    }

    #[test]
    fn schedule_writes_while_converged_and_at_shutdown_only_after_convergence() {
        let mut s = WriteSchedule::new(10.0);
        assert!(!s.due(0.0, false));
        assert!(!s.write_at_shutdown());
        let due: Vec<u32> = (0..400)
            .filter(|k| s.due(*k as f64 * 0.1, *k >= 50 && *k < 300))
            .collect();
        // Converged from 5 s to 30 s: writes at 5, 15 and 25 s.
        assert_eq!(due, vec![50, 150, 250]);
        assert!(s.write_at_shutdown());
    }

    #[test]
    fn missing_file_is_not_counted() {
        assert!(!ColdReason::NoFile.counts());
        assert!(!ColdReason::NoStateDir.counts());
        assert!(ColdReason::Rejected.counts());
    }
}
