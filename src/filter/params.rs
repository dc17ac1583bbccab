//! Noise parameters of the filter in physical units, and their conversion to the filter's
//! internal (SI, radian) spectral densities and variances.
//!
//! Defaults suit a navigation-grade fibre-optic gyro (KVH 1750 class: angle random walk
//! ≈ 0.012 deg/√h, in-run bias stability ≈ 0.05 deg/h) on a small boat in a short sea.
//!
//! The accelerometer and compass σ are *effective* values: the filter treats each sample's
//! error as white, but on a boat it is dominated by wave-correlated motion (heave, orbital
//! acceleration) and heading-dependent compass deviation, correlated over hundreds of IMU
//! samples. A per-sample σ of the sensor's own noise (a few mg) would make the filter claim
//! a precision it does not have; the defaults were chosen on the simulator
//! (docs/accuracy.md §1-§2) so that the errors stay inside the filter's own 3σ while the estimates keep
//! their accuracy. The bias random walk is likewise a small allowance for in-run drift.

use serde::{Deserialize, Serialize};

/// Noise parameters, each in the unit its name gives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseParams {
    /// Gyro angle random walk, deg/√h (white rate noise).
    pub gyro_arw_deg_rt_h: f64,
    /// Gyro bias random walk, deg/s per √s. Zero models the source report's constant FOG bias;
    /// MEMS gyros (the report's future work, docs/source-report.md §3.8) need 1e-4 or more.
    pub gyro_bias_rw_dps_rt_s: f64,
    /// Effective accelerometer σ per sample, m/s², until the estimator has learnt it from the
    /// innovations (see `estimator::accel_noise`).
    pub accel_noise_std_mps2: f64,
    /// The most effective accelerometer σ the estimator may learn, m/s² (a long swell).
    pub accel_noise_max_mps2: f64,
    /// The least effective accelerometer σ the estimator may learn, m/s² (set it equal to
    /// `accel_noise_std_mps2` for a fixed noise).
    pub accel_noise_floor_mps2: f64,
    /// Extra accelerometer σ per m/s² of | |a| − g | (heave and other unmodelled motion).
    pub accel_dynamic_gain: f64,
    /// Extra accelerometer σ, m/s² per rad/s of body rate (unmodelled rotation effects).
    pub accel_rate_gain_mps2_per_rps: f64,
    /// Compass heading noise, deg.
    pub compass_noise_std_deg: f64,
    /// χ² gate for the 3-axis accelerometer innovation (3 degrees of freedom).
    pub accel_gate_chi2: f64,
    /// χ² gate for the compass innovation (1 degree of freedom).
    pub compass_gate_chi2: f64,
    /// Initial σ of roll and pitch after start-up, deg.
    pub init_tilt_std_deg: f64,
    /// Initial σ of yaw after start-up, deg.
    pub init_yaw_std_deg: f64,
    /// Prior σ of each gyro bias, deg/s (the source report's gyro: |bias| < 1 deg/s, docs/source-report.md).
    pub init_bias_std_dps: f64,
    /// The bias σ never falls below this, deg/s: the model error the filter does not carry
    /// (wave-correlated accelerometer error, in-run bias instability). Also what stops a
    /// covariance from collapsing over hours.
    pub bias_std_floor_dps: f64,
    /// The attitude σ never falls below this, deg.
    pub attitude_std_floor_deg: f64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self {
            gyro_arw_deg_rt_h: 0.05,
            gyro_bias_rw_dps_rt_s: 3e-5,
            accel_noise_std_mps2: 10.0,
            accel_noise_floor_mps2: 3.0,
            accel_noise_max_mps2: 30.0,
            accel_dynamic_gain: 2.0,
            accel_rate_gain_mps2_per_rps: 1.0,
            compass_noise_std_deg: 3.0,
            // χ²(3) 99.9 % quantile and χ²(1) 99.9 % quantile.
            accel_gate_chi2: 16.27,
            compass_gate_chi2: 10.83,
            init_tilt_std_deg: 5.0,
            init_yaw_std_deg: 3.0,
            init_bias_std_dps: 1.0,
            bias_std_floor_dps: 2e-4,
            attitude_std_floor_deg: 0.005,
        }
    }
}

/// Why a set of noise parameters cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("noise parameter {name} = {value}: must be {rule}")]
pub struct NoiseParamError {
    pub name: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

impl NoiseParams {
    /// Checks every parameter is finite and in range; names the first one that is not.
    pub fn validate(&self) -> Result<(), NoiseParamError> {
        let positive = [
            ("gyro_arw_deg_rt_h", self.gyro_arw_deg_rt_h),
            ("accel_noise_std_mps2", self.accel_noise_std_mps2),
            ("accel_noise_floor_mps2", self.accel_noise_floor_mps2),
            ("accel_noise_max_mps2", self.accel_noise_max_mps2),
            ("compass_noise_std_deg", self.compass_noise_std_deg),
            ("accel_gate_chi2", self.accel_gate_chi2),
            ("compass_gate_chi2", self.compass_gate_chi2),
            ("init_tilt_std_deg", self.init_tilt_std_deg),
            ("init_yaw_std_deg", self.init_yaw_std_deg),
            ("init_bias_std_dps", self.init_bias_std_dps),
            ("bias_std_floor_dps", self.bias_std_floor_dps),
            ("attitude_std_floor_deg", self.attitude_std_floor_deg),
        ];
        if let Some((name, value)) = crate::validate::first_not_positive(&positive) {
            return Err(NoiseParamError {
                name,
                value,
                rule: "finite and > 0",
            });
        }
        // Upper bounds: generous physical limits, far beyond any sensor this filter is for,
        // that keep a typing slip (an exponent too many) out of the filter.
        let bounded = [
            (
                "gyro_arw_deg_rt_h",
                self.gyro_arw_deg_rt_h,
                100.0,
                "at most 100",
            ),
            (
                "accel_noise_std_mps2",
                self.accel_noise_std_mps2,
                100.0,
                "at most 100",
            ),
            (
                "accel_noise_floor_mps2",
                self.accel_noise_floor_mps2,
                100.0,
                "at most 100",
            ),
            (
                "accel_noise_max_mps2",
                self.accel_noise_max_mps2,
                100.0,
                "at most 100",
            ),
            (
                "compass_noise_std_deg",
                self.compass_noise_std_deg,
                180.0,
                "in (0, 180]",
            ),
            (
                "accel_gate_chi2",
                self.accel_gate_chi2,
                1000.0,
                "at most 1000",
            ),
            (
                "compass_gate_chi2",
                self.compass_gate_chi2,
                1000.0,
                "at most 1000",
            ),
            (
                "init_tilt_std_deg",
                self.init_tilt_std_deg,
                90.0,
                "in (0, 90]",
            ),
            (
                "init_yaw_std_deg",
                self.init_yaw_std_deg,
                180.0,
                "in (0, 180]",
            ),
            (
                "init_bias_std_dps",
                self.init_bias_std_dps,
                10.0,
                "at most 10",
            ),
            (
                "bias_std_floor_dps",
                self.bias_std_floor_dps,
                1.0,
                "at most 1",
            ),
            (
                "attitude_std_floor_deg",
                self.attitude_std_floor_deg,
                10.0,
                "at most 10",
            ),
            (
                "gyro_bias_rw_dps_rt_s",
                self.gyro_bias_rw_dps_rt_s,
                1.0,
                "at most 1",
            ),
            (
                "accel_dynamic_gain",
                self.accel_dynamic_gain,
                100.0,
                "at most 100",
            ),
            (
                "accel_rate_gain_mps2_per_rps",
                self.accel_rate_gain_mps2_per_rps,
                100.0,
                "at most 100",
            ),
        ];
        if let Some(&(name, value, _, rule)) = bounded.iter().find(|b| b.1.is_nan() || b.1 > b.2) {
            return Err(NoiseParamError { name, value, rule });
        }
        if self.accel_noise_floor_mps2 > self.accel_noise_std_mps2 {
            return Err(NoiseParamError {
                name: "accel_noise_floor_mps2",
                value: self.accel_noise_floor_mps2,
                rule: "at most accel_noise_std_mps2",
            });
        }
        if self.accel_noise_max_mps2 < self.accel_noise_std_mps2 {
            return Err(NoiseParamError {
                name: "accel_noise_max_mps2",
                value: self.accel_noise_max_mps2,
                rule: "at least accel_noise_std_mps2",
            });
        }
        let non_negative = [
            ("gyro_bias_rw_dps_rt_s", self.gyro_bias_rw_dps_rt_s),
            ("accel_dynamic_gain", self.accel_dynamic_gain),
            (
                "accel_rate_gain_mps2_per_rps",
                self.accel_rate_gain_mps2_per_rps,
            ),
        ];
        if let Some((name, value)) = crate::validate::first_negative(&non_negative) {
            return Err(NoiseParamError {
                name,
                value,
                rule: "finite and >= 0",
            });
        }
        Ok(())
    }

    /// Gyro white-noise spectral density, (rad/s)²/Hz = rad²/s.
    pub fn gyro_psd(&self) -> f64 {
        (self.gyro_arw_deg_rt_h.to_radians() / 60.0).powi(2)
    }

    /// Bias random-walk spectral density, (rad/s)²/s.
    pub fn bias_psd(&self) -> f64 {
        self.gyro_bias_rw_dps_rt_s.to_radians().powi(2)
    }

    /// Accelerometer variance for one sample, m²/s⁴, grown by the unmodelled motion:
    /// `dyn_mps2` = | |a| − g |, `rate_rps` = |ω|.
    #[inline]
    pub fn accel_variance(&self, dyn_mps2: f64, rate_rps: f64) -> f64 {
        self.accel_variance_from(self.accel_noise_std_mps2.powi(2), dyn_mps2, rate_rps)
    }

    /// `accel_variance` on a base variance other than `accel_noise_std_mps2`² (a learnt one).
    #[inline]
    pub fn accel_variance_from(&self, base_var: f64, dyn_mps2: f64, rate_rps: f64) -> f64 {
        let d = self.accel_dynamic_gain * dyn_mps2;
        let r = self.accel_rate_gain_mps2_per_rps * rate_rps;
        base_var + d * d + r * r
    }

    /// Compass variance, rad².
    pub fn compass_variance(&self) -> f64 {
        self.compass_noise_std_deg.to_radians().powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        assert_eq!(NoiseParams::default().validate(), Ok(()));
    }

    #[test]
    fn validation_names_the_bad_parameter() {
        type Spoil = fn(&mut NoiseParams);
        let table: [(Spoil, &str); 4] = [
            (|p| p.gyro_arw_deg_rt_h = 0.0, "gyro_arw_deg_rt_h"),
            (
                |p| p.compass_noise_std_deg = f64::NAN,
                "compass_noise_std_deg",
            ),
            (|p| p.gyro_bias_rw_dps_rt_s = -1.0, "gyro_bias_rw_dps_rt_s"),
            (|p| p.accel_gate_chi2 = f64::INFINITY, "accel_gate_chi2"),
        ];
        for (spoil, name) in table {
            let mut p = NoiseParams::default();
            spoil(&mut p);
            let err = p.validate().unwrap_err();
            assert_eq!(err.name, name);
            assert!(err.to_string().contains(name));
        }
    }

    #[test]
    fn arw_converts_to_psd() {
        let p = NoiseParams {
            gyro_arw_deg_rt_h: 60.0,
            ..NoiseParams::default()
        };
        // 60 deg/√h = 1 deg/√s → (π/180)² rad²/s.
        assert!((p.gyro_psd() - 1f64.to_radians().powi(2)).abs() < 1e-15);
    }
}
