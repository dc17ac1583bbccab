//! Probation of a bias the filter did not learn itself: one carried across a
//! re-initialisation or loaded from the daemon's state file.
//!
//! A wrong warm bias with a small σ is the dangerous case: the filter would trust it, gate
//! out the measurements that contradict it, and publish a drifting attitude as `converged`.
//! So while the warm filter runs, a shadow filter starts cold (zero bias, the prior σ) from
//! the same attitude and takes the same samples. Once the shadow has learnt the bias to
//! `TEST_STD_DPS`, the difference of the two estimates is tested against their summed
//! covariance (χ², 3 degrees of freedom; the summed covariance ignores their positive
//! correlation, so the test errs towards keeping the warm bias). A failed test hands over to
//! the shadow, which has been learning since the start; a passed test, or `MAX_S` of IMU time,
//! ends the probation.

use nalgebra::{Matrix3, Vector3};

use crate::filter::Ekf;

/// The shadow's largest bias σ at which the test is made, deg/s.
pub const TEST_STD_DPS: f64 = 0.03;
/// χ²(3) 99.9 % quantile.
pub const GATE_CHI2: f64 = 16.27;
/// Probation ends after this much IMU time whatever the shadow knows, s.
pub const MAX_S: f64 = 300.0;

/// The outcome of one check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Not decided yet.
    Pending,
    /// The warm bias agrees with what the data say (or the probation timed out).
    Kept,
    /// The warm bias is contradicted: the shadow takes over.
    Rejected { nis: f64 },
}

/// The cold shadow filter and when it started.
#[derive(Clone, Debug)]
pub struct Probation {
    pub shadow: Ekf,
    started_s: f64,
}

impl Probation {
    pub fn new(shadow: Ekf, started_s: f64) -> Self {
        Self { shadow, started_s }
    }

    /// Compares `warm` with the shadow at IMU time `t_s`.
    pub fn check(&self, warm: &Ekf, t_s: f64) -> Verdict {
        let shadow_std = self.shadow.bias_std().amax().to_degrees();
        if shadow_std <= TEST_STD_DPS {
            let nis = bias_difference_nis(warm, &self.shadow);
            return if nis.is_finite() && nis <= GATE_CHI2 {
                Verdict::Kept
            } else {
                Verdict::Rejected { nis }
            };
        }
        if t_s - self.started_s >= MAX_S {
            Verdict::Kept
        } else {
            Verdict::Pending
        }
    }
}

/// dᵀ (P_a + P_b)⁻¹ d for the bias difference d of two filters (∞ when singular).
pub fn bias_difference_nis(a: &Ekf, b: &Ekf) -> f64 {
    let d: Vector3<f64> = a.bias() - b.bias();
    let s: Matrix3<f64> = a.bias_covariance() + b.bias_covariance();
    match s.cholesky() {
        Some(c) => d.dot(&c.solve(&d)),
        None => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::NoiseParams;

    fn filter(bias_dps: [f64; 3], std_dps: f64) -> Ekf {
        Ekf::with_bias_std(
            Vector3::zeros(),
            Vector3::from(bias_dps).map(f64::to_radians),
            Vector3::repeat(std_dps.to_radians()),
            &NoiseParams::default(),
        )
    }

    #[test]
    fn waits_for_the_shadow_then_keeps_an_agreeing_bias() {
        let warm = filter([0.5, -0.7, 0.9], 0.01);
        let p = Probation::new(filter([0.0; 3], 1.0), 0.0);
        assert_eq!(p.check(&warm, 10.0), Verdict::Pending);
        assert_eq!(p.check(&warm, MAX_S), Verdict::Kept);
        let p = Probation::new(filter([0.51, -0.69, 0.9], 0.02), 0.0);
        assert_eq!(p.check(&warm, 10.0), Verdict::Kept);
    }

    #[test]
    fn rejects_a_bias_the_shadow_contradicts() {
        let warm = filter([0.5, -0.7, 0.9], 0.01);
        // 0.2 deg/s off on one axis with σ 0.01 and 0.02: NIS = 0.04 / 5e-4 = 80.
        let p = Probation::new(filter([0.7, -0.7, 0.9], 0.02), 0.0);
        match p.check(&warm, 10.0) {
            Verdict::Rejected { nis } => assert!((nis - 80.0).abs() < 1e-6, "{nis}"),
            v => panic!("{v:?}"),
        }
    }
}
