//! What the estimator keeps of the gyro biases when a filter starts again: after a
//! re-initialisation (the pitch guard, a non-finite state) and, through the daemon's state
//! file, across a restart.
//!
//! The gyro did not change when the attitude was lost, so a new filter begins from the last
//! bias a healthy filter vouched for, with its σ grown by the time since (the bias random
//! walk) and by an allowance for what else may have changed, root-sum-square.

use serde::{Deserialize, Serialize};

/// A gyro-bias estimate and its σ per axis, in the published units (deg/s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BiasBelief {
    pub bias_dps: [f64; 3],
    pub std_dps: [f64; 3],
}

impl BiasBelief {
    /// True when every value is finite and every σ positive.
    pub fn is_usable(&self) -> bool {
        usable(&self.bias_dps, &self.std_dps)
    }

    /// The belief `elapsed_s` later: each variance grows by `rw_dps_rt_s`² × elapsed, plus
    /// `extra_std_dps`² (a turn-on repeatability, or the allowance of a re-initialisation).
    pub fn aged(&self, elapsed_s: f64, rw_dps_rt_s: f64, extra_std_dps: f64) -> Self {
        let grow = rw_dps_rt_s * rw_dps_rt_s * elapsed_s.max(0.0) + extra_std_dps * extra_std_dps;
        Self {
            bias_dps: self.bias_dps,
            std_dps: self.std_dps.map(|s| (s * s + grow).sqrt()),
        }
    }
}

/// An accelerometer-bias estimate and its σ per axis, body axes, m/s² (the navigator's).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelBelief {
    pub bias_mps2: [f64; 3],
    pub std_mps2: [f64; 3],
}

impl AccelBelief {
    /// True when every value is finite and every σ positive.
    pub fn is_usable(&self) -> bool {
        usable(&self.bias_mps2, &self.std_mps2)
    }
}

/// Every value finite and every σ finite and positive.
fn usable(values: &[f64; 3], std: &[f64; 3]) -> bool {
    values.iter().all(|v| v.is_finite()) && std.iter().all(|v| v.is_finite() && *v > 0.0)
}

/// Snapshots of a healthy filter's bias, taken every `PERIOD_S` of IMU time. A restart uses
/// the older of the last two, taken 1-2 periods before the fault, so a bias that the fault
/// itself had begun to spoil is not carried.
#[derive(Clone, Debug, Default)]
pub struct BiasMemory {
    older: Option<(BiasBelief, f64)>,
    newer: Option<(BiasBelief, f64)>,
}

impl BiasMemory {
    /// Snapshot interval, s of IMU time.
    pub const PERIOD_S: f64 = 1.0;

    /// Offers the healthy filter's belief at IMU time `t_s`; kept once a period (asked for
    /// only then; None: the filter has none to give).
    pub fn offer(&mut self, t_s: f64, belief: impl FnOnce() -> Option<BiasBelief>) {
        let due = self
            .newer
            .is_none_or(|(_, t)| t_s - t >= Self::PERIOD_S || t_s < t);
        if due {
            if let Some(b) = belief().filter(BiasBelief::is_usable) {
                self.older = self.newer;
                self.newer = Some((b, t_s));
            }
        }
    }

    /// The belief to carry into a new filter at IMU time `t_s` (aged to then), if any.
    pub fn carried(&self, t_s: f64, rw_dps_rt_s: f64, extra_std_dps: f64) -> Option<BiasBelief> {
        let (b, t) = self.older.or(self.newer)?;
        Some(b.aged(t_s - t, rw_dps_rt_s, extra_std_dps))
    }

    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn belief(b: f64, s: f64) -> BiasBelief {
        BiasBelief {
            bias_dps: [b; 3],
            std_dps: [s; 3],
        }
    }

    #[test]
    fn ageing_adds_random_walk_and_allowance_in_quadrature() {
        let a = belief(0.5, 0.003).aged(100.0, 4e-4, 0.0);
        // 0.003² + (4e-4)² · 100 = 9e-6 + 1.6e-5 = 2.5e-5
        assert!((a.std_dps[0] - 0.005).abs() < 1e-12);
        assert_eq!(a.bias_dps, [0.5; 3]);
        let b = belief(0.5, 0.003).aged(0.0, 4e-4, 0.004);
        assert!((b.std_dps[1] - 0.005).abs() < 1e-12);
        // Negative elapsed time (a clock step) never shrinks σ.
        assert_eq!(belief(0.1, 0.01).aged(-50.0, 1.0, 0.0).std_dps, [0.01; 3]);
    }

    #[test]
    fn memory_carries_the_snapshot_from_one_to_two_periods_back() {
        let mut m = BiasMemory::default();
        assert!(m.carried(0.0, 0.0, 0.0).is_none());
        for k in 0..50 {
            let t = k as f64 * 0.1;
            m.offer(t, || Some(belief(t, 0.01)));
        }
        // Snapshots at 0, 1, 2, 3, 4 s: the older of the last two is 3 s.
        let c = m.carried(4.95, 0.0, 0.0).unwrap();
        assert_eq!(c.bias_dps, [3.0; 3]);
        m.offer(5.0, || Some(belief(99.0, f64::NAN)));
        assert_eq!(m.carried(5.0, 0.0, 0.0).unwrap().bias_dps, [3.0; 3]);
        m.clear();
        assert!(m.carried(5.0, 0.0, 0.0).is_none());
    }
}
