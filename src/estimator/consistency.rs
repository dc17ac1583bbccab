//! Whether an aiding sensor, on average over the last second, contradicts the attitude.
//!
//! A single sample of the accelerometer or the compass may disagree with the filter by a lot
//! (waves, noise); a one-second running mean of its innovation should not, beyond what the
//! filter's σ, the sensor's noise and the mean's own usual swing allow. On a sea whose waves
//! the filter cannot see through (a hull following the slope) that mean swings by itself, so
//! its mean square over `SPREAD_TAU_S` is part of the allowance.

use crate::filter::Ekf;

/// Time constant of the running mean of an innovation, s.
pub const MEAN_TAU_S: f64 = 1.0;
/// A running mean beyond this many of its allowed σ contradicts the attitude.
pub const CONTRADICTION_SIGMAS: f64 = 4.0;
/// Memory of the running mean's own spread, s.
pub const SPREAD_TAU_S: f64 = 60.0;
/// How long after a gyro anomaly a contradiction is blamed on the gyro, s.
pub const GYRO_SUSPECT_S: f64 = 5.0;

/// The running mean of one innovation (rad) and its mean square.
#[derive(Clone, Copy, Debug, Default)]
pub struct InnovationMean {
    mean: f64,
    spread: f64,
}

impl InnovationMean {
    /// Feeds one innovation `dt_s` after the previous one. `white_var` is the per-sample noise
    /// variance (rad²), `filter_std` the filter's σ of that angle (rad). Returns the mean's
    /// size when it contradicts the attitude (and starts the mean afresh).
    pub fn push(
        &mut self,
        innovation: f64,
        dt_s: f64,
        white_var: f64,
        filter_std: f64,
    ) -> Option<f64> {
        let a = (dt_s / MEAN_TAU_S).min(1.0);
        self.mean += a * (innovation - self.mean);
        // What white noise leaves in an exponential mean of weight a.
        let white = white_var * a / (2.0 - a);
        let sigma = (white + filter_std * filter_std + self.spread).sqrt();
        self.spread += (dt_s / SPREAD_TAU_S).min(1.0) * (self.mean * self.mean - self.spread);
        if a > 0.0 && self.mean.abs() > CONTRADICTION_SIGMAS * sigma {
            let by = self.mean.abs();
            self.mean = 0.0;
            Some(by)
        } else {
            None
        }
    }
}

/// A measurement contradicts the attitude by `by_rad`. Shortly after a gyro anomaly the gyro
/// is the suspect: every attitude variance is widened by the disagreement, so the aiding
/// sensors pull the estimate back. Otherwise either may be wrong, and only the published σ
/// carries the doubt (widening P would make the filter follow what may be the aiding
/// sensor's own error).
pub fn contradicted(ekf: &mut Ekf, doubt: &mut [f64; 3], by_rad: f64, since_gyro_anomaly_s: f64) {
    if since_gyro_anomaly_s < GYRO_SUSPECT_S {
        ekf.inflate_attitude(by_rad * by_rad);
    } else {
        for d in doubt.iter_mut() {
            *d = d.max(by_rad);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_offset_contradicts_noise_does_not() {
        let mut rng = crate::tools::sim::rng::Rng::new(2);
        let mut m = InnovationMean::default();
        let dt = 0.001;
        // White noise of σ 0.05 rad with a filter σ of 0.005 rad: never a contradiction.
        for _ in 0..200_000 {
            assert_eq!(
                m.push(0.05 * rng.normal(), dt, 0.05f64.powi(2), 0.005),
                None
            );
        }
        // A 0.1 rad offset stands out within a second.
        let hit = (0..1000).find_map(|_| m.push(0.1, dt, 0.05f64.powi(2), 0.005));
        assert!(hit.is_some_and(|by| by > 0.015 && by <= 0.1), "{hit:?}");
    }
}
