//! Estimator settings: how to read the IMU's numbers, where it sits, and the filter's noise
//! and status policy. Part of the daemon's TOML (`[estimator]`) and of the replay.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::filter::NoiseParams;

/// What the gyro fields hold (the unit's own configuration, docs/wire-formats.md §1.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GyroOutput {
    /// Angular rate.
    #[default]
    Rate,
    /// Angle increment per sample.
    DeltaAngle,
}

/// Angle unit of the gyro fields.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleUnit {
    #[default]
    Rad,
    Deg,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Nominal IMU output rate, Hz (docs/wire-formats.md §1.1; default 1000, docs/interface.md §6.3).
    pub imu_rate_hz: f64,
    pub gyro_output: GyroOutput,
    pub gyro_unit: AngleUnit,
    /// IMU mounting (roll, pitch, yaw) relative to the body, deg: body = R · imu.
    pub mount_rpy_deg: [f64; 3],
    /// Latitude, deg north; with it the Earth rate is removed from the gyro (docs/model.md §5).
    pub latitude_deg: Option<f64>,
    /// Local gravity, m/s².
    pub gravity_mps2: f64,
    /// IMU position from the roll/pitch centre, body axes, m (zero: no lever-arm term).
    pub lever_arm_m: [f64; 3],
    /// GNSS antenna position from the roll/pitch centre, body axes, m (None: not known; the
    /// navigator learns it, starting from the roll centre).
    pub gnss_antenna_m: Option<[f64; 3]>,
    /// Speed through the water, m/s, for the turn's centripetal term (None: not subtracted).
    pub speed_mps: Option<f64>,
    /// Age of a compass heading when its line arrives, s (docs/model.md §4.4).
    pub compass_latency_s: f64,
    /// Start-up tilt averaging window, about one wave period, s.
    pub init_window_s: f64,
    /// Status `converged` once every bias σ is at most this, deg/s.
    pub converged_bias_std_dps: f64,
    /// And only while the published roll and pitch σ are at most this, deg (beyond it the
    /// status is `degraded`).
    pub converged_tilt_std_deg: f64,
    /// And the yaw σ at most this, deg.
    pub converged_yaw_std_deg: f64,
    /// Status `degraded` when no compass heading was applied for this long (IMU time), s.
    pub compass_timeout_s: f64,
    /// Status `degraded` when accelerometer updates were rejected for this long, s.
    pub accel_timeout_s: f64,
    /// Re-initialise when |pitch| exceeds this, deg (Euler singularity guard).
    pub max_pitch_deg: f64,
    /// σ added (root-sum-square) to a bias carried across a re-initialisation, deg/s: what
    /// the event that lost the attitude may have done to the bias estimate too.
    pub reinit_bias_allowance_dps: f64,
    /// Range and step limits of the IMU's samples (`[estimator.plausibility]`).
    pub plausibility: super::plausibility::PlausibilityConfig,
    pub noise: NoiseParams,
    /// Learn the compass's deviation curve and lag in flight (`[estimator.deviation]`,
    /// docs/model.md §14), and correct the compass by what is learnt.
    pub learn_deviation: bool,
    pub deviation: super::deviation::DeviationConfig,
    /// A deviation curve to start from (a configured one; a warm-start file's replaces it).
    pub deviation_seed: Option<super::deviation::DeviationCurve>,
    /// Heave and the sea's periods (`[estimator.heave]`, docs/model.md §15).
    pub heave: super::heave::HeaveConfig,
    /// The filter behind the estimate: `report` (the source report's EKF, the default) or
    /// `ins` (the error-state inertial navigator, docs/model.md §16).
    pub filter: super::ins_config::FilterKind,
    /// The navigator's settings (`[estimator.ins]`).
    pub ins: super::ins_config::InsConfig,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            imu_rate_hz: 1000.0,
            gyro_output: GyroOutput::Rate,
            gyro_unit: AngleUnit::Rad,
            mount_rpy_deg: [0.0; 3],
            latitude_deg: None,
            gravity_mps2: 9.80665,
            lever_arm_m: [0.0; 3],
            gnss_antenna_m: None,
            speed_mps: None,
            compass_latency_s: 0.05,
            init_window_s: 2.0,
            converged_bias_std_dps: 0.02,
            converged_tilt_std_deg: 1.0,
            converged_yaw_std_deg: 5.0,
            compass_timeout_s: 5.0,
            accel_timeout_s: 5.0,
            max_pitch_deg: 80.0,
            reinit_bias_allowance_dps: 0.01,
            plausibility: super::plausibility::PlausibilityConfig::default(),
            noise: NoiseParams::default(),
            learn_deviation: true,
            deviation: super::deviation::DeviationConfig::default(),
            deviation_seed: None,
            heave: super::heave::HeaveConfig::default(),
            filter: super::ins_config::FilterKind::Ins,
            ins: super::ins_config::InsConfig::default(),
        }
    }
}

/// Why an estimator configuration cannot be used: the key and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: {rule}")]
pub struct ConfigError {
    pub key: String,
    pub value: String,
    pub rule: &'static str,
}

impl EstimatorConfig {
    /// Checks every value; the error names the key (dotted, as in the TOML).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, value: f64, rule| ConfigError {
            key: key.to_string(),
            value: value.to_string(),
            rule,
        };
        let positive = [
            ("imu_rate_hz", self.imu_rate_hz),
            ("gravity_mps2", self.gravity_mps2),
            ("init_window_s", self.init_window_s),
            ("converged_bias_std_dps", self.converged_bias_std_dps),
            ("compass_timeout_s", self.compass_timeout_s),
            ("accel_timeout_s", self.accel_timeout_s),
            ("reinit_bias_allowance_dps", self.reinit_bias_allowance_dps),
        ];
        if let Some((k, v)) = crate::validate::first_not_positive(&positive) {
            return Err(bad(k, v, "must be finite and > 0"));
        }
        // Upper (and some lower) bounds: sane physical ranges that keep a slip of the
        // exponent out of the filter (an IMU rate of 1e-300 Hz, a lever arm of a kilometre).
        let ranged = [
            (
                "imu_rate_hz",
                self.imu_rate_hz,
                1.0,
                10_000.0,
                "must be in [1, 10000] Hz",
            ),
            (
                "gravity_mps2",
                self.gravity_mps2,
                9.7,
                9.9,
                "must be in [9.7, 9.9] m/s²",
            ),
            (
                "init_window_s",
                self.init_window_s,
                0.01,
                600.0,
                "must be in [0.01, 600] s",
            ),
            (
                "converged_bias_std_dps",
                self.converged_bias_std_dps,
                0.0,
                10.0,
                "must be in (0, 10] deg/s",
            ),
            (
                "converged_tilt_std_deg",
                self.converged_tilt_std_deg,
                0.01,
                10.0,
                "must be in [0.01, 10] deg",
            ),
            (
                "converged_yaw_std_deg",
                self.converged_yaw_std_deg,
                0.01,
                30.0,
                "must be in [0.01, 30] deg",
            ),
            (
                "compass_timeout_s",
                self.compass_timeout_s,
                0.0,
                3600.0,
                "must be in (0, 3600] s",
            ),
            (
                "accel_timeout_s",
                self.accel_timeout_s,
                0.0,
                3600.0,
                "must be in (0, 3600] s",
            ),
            (
                "reinit_bias_allowance_dps",
                self.reinit_bias_allowance_dps,
                0.0,
                10.0,
                "must be in (0, 10] deg/s",
            ),
        ];
        if let Some(&(k, v, _, _, rule)) = ranged.iter().find(|r| !(r.2 <= r.1 && r.1 <= r.3)) {
            return Err(bad(k, v, rule));
        }
        if !(self.compass_latency_s.is_finite() && (0.0..=2.0).contains(&self.compass_latency_s)) {
            return Err(bad(
                "compass_latency_s",
                self.compass_latency_s,
                "must be in [0, 2] s",
            ));
        }
        if !(self.max_pitch_deg.is_finite()
            && self.max_pitch_deg > 10.0
            && self.max_pitch_deg < 89.0)
        {
            return Err(bad(
                "max_pitch_deg",
                self.max_pitch_deg,
                "must be in (10, 89) deg",
            ));
        }
        if let Some(lat) = self.latitude_deg {
            if !(lat.is_finite() && (-90.0..=90.0).contains(&lat)) {
                return Err(bad("latitude_deg", lat, "must be in [-90, 90]"));
            }
        }
        if let Some(v) = self.speed_mps {
            if !(v.is_finite() && (0.0..=30.0).contains(&v)) {
                return Err(bad("speed_mps", v, "must be in [0, 30] m/s"));
            }
        }
        for (i, v) in self
            .mount_rpy_deg
            .iter()
            .chain(&self.lever_arm_m)
            .chain(self.gnss_antenna_m.iter().flatten())
            .enumerate()
        {
            let (key, max, rule) = match i {
                0..3 => ("mount_rpy_deg", 360.0, "must be in [-360, 360] deg"),
                3..6 => ("lever_arm_m", 50.0, "must be in [-50, 50] m"),
                _ => ("gnss_antenna_m", 50.0, "must be in [-50, 50] m"),
            };
            if !(v.is_finite() && v.abs() <= max) {
                return Err(bad(key, *v, rule));
            }
        }
        let p = &self.plausibility;
        let limits = [
            ("plausibility.gyro_range_dps", p.gyro_range_dps),
            ("plausibility.accel_range_g", p.accel_range_g),
            ("plausibility.step_floor_dps", p.step_floor_dps),
            (
                "plausibility.max_angular_accel_dps2",
                p.max_angular_accel_dps2,
            ),
            ("plausibility.step_accept_after_s", p.step_accept_after_s),
            ("plausibility.gnss_max_speed_mps", p.gnss_max_speed_mps),
            ("plausibility.gnss_max_accel_mps2", p.gnss_max_accel_mps2),
        ];
        if let Some((k, v)) = crate::validate::first_not_positive(&limits) {
            return Err(bad(k, v, "must be finite and > 0"));
        }
        // Upper bounds: a limit of 1e300 is no limit at all.
        let upper = [
            (limits[0], 10_000.0, "must be in (0, 10000] deg/s"),
            (limits[1], 100.0, "must be in (0, 100] g"),
            (limits[2], 1000.0, "must be in (0, 1000] deg/s"),
            (limits[3], 1e6, "must be in (0, 1e6] deg/s²"),
            (limits[4], 10.0, "must be in (0, 10] s"),
            (limits[5], 100.0, "must be in (0, 100] m/s"),
            (limits[6], 50.0, "must be in (0, 50] m/s²"),
        ];
        if let Some(&((k, v), _, rule)) = upper.iter().find(|((_, v), max, _)| v > max) {
            return Err(bad(k, v, rule));
        }
        if let Some(seed) = &self.deviation_seed {
            seed.check().map_err(|e| ConfigError {
                key: format!("deviation_seed.{}", e.key),
                value: e.value,
                rule: e.rule,
            })?;
            // A configured lag σ of 0 would fix the lag for good; the navigator's lag is a
            // state, whose variance must be positive.
            if seed.std.lag_s <= 0.0 {
                return Err(bad(
                    "deviation_seed.std.lag_s",
                    seed.std.lag_s,
                    "must be in (0, 1] s",
                ));
            }
        }
        self.deviation.validate().map_err(|e| ConfigError {
            key: format!("deviation.{}", e.key),
            value: e.value,
            rule: e.rule,
        })?;
        self.ins.validate().map_err(|e| ConfigError {
            key: format!("ins.{}", e.key),
            value: e.value.to_string(),
            rule: e.rule,
        })?;
        self.heave.validate().map_err(|e| ConfigError {
            key: format!("heave.{}", e.key),
            value: e.value,
            rule: e.rule,
        })?;
        self.noise.validate().map_err(|e| ConfigError {
            key: format!("noise.{}", e.name),
            value: e.value.to_string(),
            rule: e.rule,
        })
    }

    /// The largest published roll, pitch and yaw σ under which the status may be
    /// `converged`, deg.
    pub fn converged_std_limits_deg(&self) -> [f64; 3] {
        [
            self.converged_tilt_std_deg,
            self.converged_tilt_std_deg,
            self.converged_yaw_std_deg,
        ]
    }

    /// body = mount · imu.
    pub fn mount(&self) -> Matrix3<f64> {
        let m = self.mount_rpy_deg.map(f64::to_radians);
        Rotation3::from_euler_angles(m[0], m[1], m[2]).into_inner()
    }

    pub fn lever_arm(&self) -> Vector3<f64> {
        Vector3::from(self.lever_arm_m)
    }

    /// Multiplier from a gyro field to rad/s.
    pub fn gyro_scale(&self) -> f64 {
        let unit = match self.gyro_unit {
            AngleUnit::Rad => 1.0,
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
        };
        match self.gyro_output {
            GyroOutput::Rate => unit,
            GyroOutput::DeltaAngle => unit * self.imu_rate_hz,
        }
    }
}
