//! Which filter the estimator runs (`[estimator] filter`), and the inertial navigator's
//! settings (`[estimator.ins]`, docs/model.md §16.5).

use serde::{Deserialize, Serialize};

/// The filter behind the estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
    /// The source report's 6-state Euler EKF with its learners (docs/model.md §3-§14).
    Report,
    /// The error-state inertial navigator (docs/model.md §16), the default.
    #[default]
    Ins,
}

impl FilterKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Report => "report",
            Self::Ins => "ins",
        }
    }
}

/// The navigator's settings: noise densities of the states it adds to the report's, and the
/// sea's pseudo-measurements.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsConfig {
    /// The covariance is propagated on the accumulated increments at least this often, s.
    pub covariance_interval_s: f64,
    /// Accelerometer velocity random walk, m/s/√s.
    pub accel_vrw_mps_rt_s: f64,
    /// Accelerometer bias random walk, m/s² per √s.
    pub accel_bias_rw_mps2_rt_s: f64,
    /// Prior σ of each accelerometer bias, m/s².
    pub init_accel_bias_std_mps2: f64,
    /// Random walk of the speed through the water, m/s/√s.
    pub speed_rw_mps_rt_s: f64,
    /// The surge, the speed's rate of change (a state of the navigator): its steady σ, m/s²,
    /// and its correlation time, s. A boat that slows or speeds up does it smoothly: the
    /// speed may wander far over minutes while staying smooth over a wave period.
    pub surge_std_mps2: f64,
    pub surge_time_s: f64,
    /// Random walk of the current, m/s/√s.
    pub current_rw_mps_rt_s: f64,
    /// The sea's pseudo-measurements are applied this often, s.
    pub sea_interval_s: f64,
    /// Least correlation time of the waves' motion in the pseudo-measurements, s (the learnt
    /// half period where that is longer): each is weighted as τ / `sea_interval_s`
    /// independent ones would be.
    pub sea_correlation_s: f64,
    /// Time constant of the learnt wave motion (the pseudo-measurements' σ), s.
    pub sea_learn_tau_s: f64,
    /// Starting and least σ of the wave motion: velocity (m/s) and level (m).
    pub sea_velocity_std_mps: f64,
    pub sea_level_std_m: f64,
    pub sea_velocity_floor_mps: f64,
    pub sea_level_floor_m: f64,
    /// Starting and least σ of the roll centre's distance from its mean track (the waves'
    /// horizontal orbit), m, and the track's random walk, m/√s: what the speed and the
    /// current do not explain of where the hull goes.
    pub sea_displacement_std_m: f64,
    pub sea_displacement_floor_m: f64,
    pub track_rw_m_rt_s: f64,
    /// σ of a configured speed through the water, m/s: the speed state starts there with
    /// it, and then follows `speed_rw_mps_rt_s` and the surge.
    pub speed_std_mps: f64,
    /// σ of a GNSS velocity component on top of the receiver's own, m/s.
    pub gnss_velocity_std_mps: f64,
    /// Age of a GNSS velocity when its line arrives, s: it is compared with the navigator's
    /// velocity of then. It is a state of the navigator, this its prior mean, with σ
    /// `gnss_latency_std_s` and a random walk (s/√s); the waves' and turns' accelerations
    /// teach it.
    pub gnss_latency_s: f64,
    pub gnss_latency_std_s: f64,
    pub gnss_latency_rw_s_rt_s: f64,
    /// Prior σ of the compass's constant deviation A and of its heading-dependent B and C,
    /// deg (states of the navigator: B and C are learnt over turns, A only with GNSS).
    pub deviation_a_std_deg: f64,
    pub deviation_bc_std_deg: f64,
    /// Random walk of A, B and C, deg/√s (a curve that changes is followed).
    pub deviation_rw_deg_rt_s: f64,
    /// Prior σ of the compass's lag about `compass_latency_s`, s, and its random walk, s/√s.
    pub lag_std_s: f64,
    pub lag_rw_s_rt_s: f64,
    /// Prior σ of each coordinate of the GNSS antenna's position, m, where
    /// `[estimator] gnss_antenna_m` is not set (it is learnt from the roll centre) and where
    /// it is (what a tape measure leaves).
    pub antenna_std_m: f64,
    pub antenna_told_std_m: f64,
}

impl Default for InsConfig {
    fn default() -> Self {
        Self {
            covariance_interval_s: 0.02,
            accel_vrw_mps_rt_s: 0.005,
            accel_bias_rw_mps2_rt_s: 1e-5,
            init_accel_bias_std_mps2: 0.05,
            speed_rw_mps_rt_s: 0.02,
            surge_std_mps2: 0.04,
            surge_time_s: 10.0,
            current_rw_mps_rt_s: 0.002,
            sea_interval_s: 0.1,
            sea_correlation_s: 3.0,
            sea_learn_tau_s: 30.0,
            sea_velocity_std_mps: 0.5,
            sea_level_std_m: 0.5,
            sea_velocity_floor_mps: 0.05,
            sea_level_floor_m: 0.05,
            sea_displacement_std_m: 1.0,
            sea_displacement_floor_m: 0.05,
            track_rw_m_rt_s: 0.01,
            speed_std_mps: 0.3,
            gnss_velocity_std_mps: 0.1,
            gnss_latency_s: 0.1,
            gnss_latency_std_s: 0.1,
            gnss_latency_rw_s_rt_s: 1e-4,
            deviation_a_std_deg: 1.0,
            deviation_bc_std_deg: 3.0,
            deviation_rw_deg_rt_s: 0.01,
            lag_std_s: 0.3,
            lag_rw_s_rt_s: 1e-4,
            antenna_std_m: 2.0,
            antenna_told_std_m: 0.05,
        }
    }
}

/// One bad value: the key (within `[estimator.ins]`), the value, the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: {rule}")]
pub struct InsConfigError {
    pub key: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

impl InsConfig {
    /// Checks every value against its range.
    pub fn validate(&self) -> Result<(), InsConfigError> {
        let ranged: [(&'static str, f64, f64, f64, &'static str); 30] = [
            (
                "covariance_interval_s",
                self.covariance_interval_s,
                0.0,
                0.1,
                "must be in [0, 0.1] s",
            ),
            (
                "accel_vrw_mps_rt_s",
                self.accel_vrw_mps_rt_s,
                1e-6,
                1.0,
                "must be in [1e-6, 1] m/s/√s",
            ),
            (
                "accel_bias_rw_mps2_rt_s",
                self.accel_bias_rw_mps2_rt_s,
                0.0,
                0.01,
                "must be in [0, 0.01] m/s²/√s",
            ),
            (
                "init_accel_bias_std_mps2",
                self.init_accel_bias_std_mps2,
                1e-4,
                2.0,
                "must be in [1e-4, 2] m/s²",
            ),
            (
                "speed_rw_mps_rt_s",
                self.speed_rw_mps_rt_s,
                1e-4,
                1.0,
                "must be in [1e-4, 1] m/s/√s",
            ),
            (
                "surge_std_mps2",
                self.surge_std_mps2,
                1e-4,
                1.0,
                "must be in [1e-4, 1] m/s²",
            ),
            (
                "surge_time_s",
                self.surge_time_s,
                1.0,
                3600.0,
                "must be in [1, 3600] s",
            ),
            (
                "current_rw_mps_rt_s",
                self.current_rw_mps_rt_s,
                1e-5,
                0.1,
                "must be in [1e-5, 0.1] m/s/√s",
            ),
            (
                "sea_interval_s",
                self.sea_interval_s,
                0.005,
                5.0,
                "must be in [0.005, 5] s",
            ),
            (
                "sea_correlation_s",
                self.sea_correlation_s,
                0.01,
                60.0,
                "must be in [0.01, 60] s",
            ),
            (
                "sea_learn_tau_s",
                self.sea_learn_tau_s,
                1.0,
                3600.0,
                "must be in [1, 3600] s",
            ),
            (
                "sea_velocity_std_mps",
                self.sea_velocity_std_mps,
                1e-3,
                20.0,
                "must be in [0.001, 20] m/s",
            ),
            (
                "sea_level_std_m",
                self.sea_level_std_m,
                1e-3,
                50.0,
                "must be in [0.001, 50] m",
            ),
            (
                "sea_velocity_floor_mps",
                self.sea_velocity_floor_mps,
                1e-3,
                20.0,
                "must be in [0.001, 20] m/s",
            ),
            (
                "sea_level_floor_m",
                self.sea_level_floor_m,
                1e-3,
                50.0,
                "must be in [0.001, 50] m",
            ),
            (
                "sea_displacement_std_m",
                self.sea_displacement_std_m,
                1e-3,
                100.0,
                "must be in [0.001, 100] m",
            ),
            (
                "sea_displacement_floor_m",
                self.sea_displacement_floor_m,
                1e-3,
                100.0,
                "must be in [0.001, 100] m",
            ),
            (
                "track_rw_m_rt_s",
                self.track_rw_m_rt_s,
                0.0,
                10.0,
                "must be in [0, 10] m/√s",
            ),
            (
                "speed_std_mps",
                self.speed_std_mps,
                1e-3,
                10.0,
                "must be in [0.001, 10] m/s",
            ),
            (
                "gnss_velocity_std_mps",
                self.gnss_velocity_std_mps,
                1e-3,
                10.0,
                "must be in [0.001, 10] m/s",
            ),
            (
                "deviation_a_std_deg",
                self.deviation_a_std_deg,
                1e-3,
                30.0,
                "must be in [0.001, 30] deg",
            ),
            (
                "deviation_bc_std_deg",
                self.deviation_bc_std_deg,
                1e-3,
                30.0,
                "must be in [0.001, 30] deg",
            ),
            (
                "deviation_rw_deg_rt_s",
                self.deviation_rw_deg_rt_s,
                0.0,
                1.0,
                "must be in [0, 1] deg/√s",
            ),
            (
                "gnss_latency_s",
                self.gnss_latency_s,
                0.0,
                0.8,
                "must be in [0, 0.8] s",
            ),
            (
                "gnss_latency_std_s",
                self.gnss_latency_std_s,
                1e-3,
                0.5,
                "must be in [0.001, 0.5] s",
            ),
            (
                "gnss_latency_rw_s_rt_s",
                self.gnss_latency_rw_s_rt_s,
                0.0,
                0.01,
                "must be in [0, 0.01] s/√s",
            ),
            (
                "lag_std_s",
                self.lag_std_s,
                1e-3,
                2.0,
                "must be in [0.001, 2] s",
            ),
            (
                "lag_rw_s_rt_s",
                self.lag_rw_s_rt_s,
                0.0,
                0.1,
                "must be in [0, 0.1] s/√s",
            ),
            (
                "antenna_std_m",
                self.antenna_std_m,
                1e-3,
                20.0,
                "must be in [0.001, 20] m",
            ),
            (
                "antenna_told_std_m",
                self.antenna_told_std_m,
                1e-3,
                20.0,
                "must be in [0.001, 20] m",
            ),
        ];
        match ranged.iter().find(|r| !(r.2 <= r.1 && r.1 <= r.3)) {
            Some(&(key, value, _, _, rule)) => Err(InsConfigError { key, value, rule }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_and_a_bad_value_is_named() {
        assert_eq!(InsConfig::default().validate(), Ok(()));
        for bad in [f64::NAN, -1.0, 1e300] {
            let cfg = InsConfig {
                sea_correlation_s: bad,
                ..InsConfig::default()
            };
            assert_eq!(cfg.validate().unwrap_err().key, "sea_correlation_s");
        }
    }
}
