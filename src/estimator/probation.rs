//! Probation of a bias the filter did not learn itself: one carried across a
//! re-initialisation or loaded from the daemon's state file.
//!
//! A wrong warm bias with a small σ is the dangerous case: the filter would trust it, gate
//! out the measurements that contradict it, and publish a drifting attitude as `converged`.
//! So while the warm filter runs, a shadow filter of the same kind starts cold (zero bias,
//! the prior σ) from the same attitude and takes the same samples. On every check the
//! difference of the two biases is tested against their summed covariance (χ², 3 degrees of
//! freedom; the summed covariance ignores their positive correlation, so the test errs
//! towards keeping the warm bias). A failed test hands over to the shadow, which has been
//! learning since the start, as soon as the shadow's σ is small enough for the difference
//! to show. A passed test ends the probation once the shadow has learnt the bias to
//! `TEST_STD_DPS` (or after `MAX_S` of IMU time), and the kept bias's σ is widened to what
//! the test could check (`kept_bias_inflation`).
//!
//! Where the filter gives its attitude's covariance (the navigator), the two attitudes are
//! also compared on every check, from the start: a wrong bias turns the warm attitude away
//! from the cold one long before the shadow knows the bias.
//!
//! Until the probation ends, the attitude and bias σ published cover both alternatives, the
//! warm filter and the shadow (`attitude_std_on_probation`, `bias_std_on_probation`): a
//! wrong file is never published with a σ that vouches for it, and its bias is never
//! `converged`.

use nalgebra::{Matrix3, Vector3};

use crate::filter::Ekf;

/// The shadow's largest bias σ at which the test is made, deg/s.
pub const TEST_STD_DPS: f64 = 0.02;
/// χ²(3) 99.9 % quantile.
pub const GATE_CHI2: f64 = 16.27;
/// χ²(9) 99.9 % quantile, for the attitude and both biases together.
pub const JOINT_GATE_CHI2: f64 = 27.88;
/// The shadow's largest accelerometer-bias σ at which the navigator's warm biases may be
/// kept, m/s² (0.03° of tilt).
pub const ACCEL_TEST_STD_MPS2: f64 = 0.005;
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

/// A filter's gyro bias (rad/s) and its covariance ((rad/s)²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasEstimate {
    pub bias: Vector3<f64>,
    pub covariance: Matrix3<f64>,
}

impl BiasEstimate {
    pub fn of_ekf(ekf: &Ekf) -> Self {
        Self {
            bias: ekf.bias(),
            covariance: ekf.bias_covariance(),
        }
    }

    /// The largest σ of the three axes, deg/s.
    fn max_std_dps(&self) -> f64 {
        (0..3)
            .map(|i| self.covariance[(i, i)].max(0.0).sqrt())
            .fold(0.0, f64::max)
            .to_degrees()
    }
}

/// An attitude (body to NED) with the gyro bias (rad/s) and the accelerometer bias (m/s²),
/// and their joint covariance: the attitude's body-frame error (R = R̂ Exp(δθ)) first, then
/// the gyro bias's, then the accelerometer bias's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeEstimate {
    pub rotation: Matrix3<f64>,
    pub bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    pub covariance: Matrix9<f64>,
}

/// 9 × 9, for the attitude and both biases.
pub type Matrix9<T> = nalgebra::SMatrix<T, 9, 9>;

/// The cold shadow filter and when it started.
#[derive(Clone, Debug)]
pub struct Probation<S> {
    pub shadow: S,
    started_s: f64,
}

impl<S> Probation<S> {
    pub fn new(shadow: S, started_s: f64) -> Self {
        Self { shadow, started_s }
    }

    /// Whether the probation has lasted `MAX_S` at IMU time `t_s`.
    pub fn timed_out(&self, t_s: f64) -> bool {
        t_s - self.started_s >= MAX_S
    }

    /// Compares the warm filter's bias with the shadow's at IMU time `t_s`. A contradiction
    /// rejects the warm bias whenever it shows, however little the shadow knows yet; the
    /// warm bias is kept only once the shadow knows the bias to `TEST_STD_DPS`.
    pub fn check(&self, warm: &BiasEstimate, shadow: &BiasEstimate, t_s: f64) -> Verdict {
        let nis = difference_nis(
            &(warm.bias - shadow.bias),
            &(warm.covariance + shadow.covariance),
        );
        if !nis.is_finite() || nis > GATE_CHI2 {
            return Verdict::Rejected { nis };
        }
        if shadow.max_std_dps() <= TEST_STD_DPS || self.timed_out(t_s) {
            Verdict::Kept
        } else {
            Verdict::Pending
        }
    }
}

/// Whether the warm attitude and biases, together, are further from the shadow's than their
/// summed covariance allows (χ²(9), `JOINT_GATE_CHI2`): the NIS when they are. An
/// accelerometer bias shows as a tilt, and a gyro bias as a drifting one: together they say
/// more than either σ alone.
pub fn joint_contradiction(warm: &AttitudeEstimate, shadow: &AttitudeEstimate) -> Option<f64> {
    let nis = joint_nis(warm, shadow);
    (!nis.is_finite() || nis > JOINT_GATE_CHI2).then_some(nis)
}

/// The NIS of the warm attitude and bias against the shadow's (∞ when singular).
pub fn joint_nis(warm: &AttitudeEstimate, shadow: &AttitudeEstimate) -> f64 {
    // The warm attitude as a body-frame error of the shadow's: R_w = R_s Exp(d).
    let between =
        nalgebra::Rotation3::from_matrix_unchecked(shadow.rotation.transpose() * warm.rotation);
    let d_theta = between.scaled_axis();
    let d_bias = warm.bias - shadow.bias;
    let d_accel = warm.accel_bias - shadow.accel_bias;
    let mut d = nalgebra::SVector::<f64, 9>::zeros();
    d.fixed_rows_mut::<3>(0).copy_from(&d_theta);
    d.fixed_rows_mut::<3>(3).copy_from(&d_bias);
    d.fixed_rows_mut::<3>(6).copy_from(&d_accel);
    // The two body frames differ by d only: the warm covariance is taken in the shadow's
    // frame as it is.
    difference_nis(&d, &(warm.covariance + shadow.covariance))
}

/// The attitude σ (roll, pitch, yaw; rad) a filter on probation publishes: `covering` its
/// own σ `std` and the shadow's attitude (Euler, rad; yaw wrapped) and σ. Until the shadow
/// can judge the warm bias, the two attitudes are the alternatives the data allow, and a
/// wrong warm bias shows first as their disagreement.
pub fn attitude_std_on_probation(
    std: &Vector3<f64>,
    warm: &Vector3<f64>,
    shadow: &Vector3<f64>,
    shadow_std: &Vector3<f64>,
) -> Vector3<f64> {
    let mut d = warm - shadow;
    d.z = (d.z + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    covering(std, &d, shadow_std)
}

/// The gyro-bias σ (rad/s) a filter on probation publishes: `covering` its own σ `std` and
/// the shadow's bias and σ. So a warm bias is `converged` (`Estimate::converged`) only once
/// the shadow has learnt it too, or the probation has kept it.
pub fn bias_std_on_probation(
    std: &Vector3<f64>,
    warm: &Vector3<f64>,
    shadow: &Vector3<f64>,
    shadow_std: &Vector3<f64>,
) -> Vector3<f64> {
    covering(std, &(warm - shadow), shadow_std)
}

/// The variance (rad/s)² to add to each axis of a kept warm bias: the shadow's variance and
/// the two biases' squared distance, so that the kept filter's σ is the one published on
/// probation (`bias_std_on_probation`). The test keeps a bias as soon as the shadow cannot
/// contradict it, which bounds its error only to about the shadow's σ (`TEST_STD_DPS`), not
/// to the warm σ: a file 0.03 deg/s off may pass it, and with its own σ (a few thousandths)
/// the warm filter would hold on to that error for minutes while vouching for it. Widened,
/// it goes on learning. `TEST_STD_DPS` is the convergence threshold, so the widened σ stays
/// within the status's hysteresis and a kept bias stays `converged`.
pub fn kept_bias_inflation(warm: &BiasEstimate, shadow: &BiasEstimate) -> Vector3<f64> {
    Vector3::from_fn(|i, _| {
        (warm.bias[i] - shadow.bias[i]).powi(2) + shadow.covariance[(i, i)].max(0.0)
    })
}

/// A σ that holds whichever of the two filters is right: per axis, the root-sum-square of
/// the warm filter's σ `std`, the distance `d` of its value from the shadow's and the
/// shadow's σ `shadow_std`. If the warm filter is right its error is within its own σ; if
/// the shadow is, the published value is `d` from it, give or take the shadow's σ.
fn covering(std: &Vector3<f64>, d: &Vector3<f64>, shadow_std: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|i, _| std[i].hypot(d[i]).hypot(shadow_std[i]))
}

/// dᵀ S⁻¹ d (∞ when S is singular).
fn difference_nis<const D: usize>(
    d: &nalgebra::SVector<f64, D>,
    s: &nalgebra::SMatrix<f64, D, D>,
) -> f64 {
    match s.cholesky() {
        Some(c) => d.dot(&c.solve(d)),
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

    fn check(p: &Probation<Ekf>, warm: &Ekf, t: f64) -> Verdict {
        p.check(
            &BiasEstimate::of_ekf(warm),
            &BiasEstimate::of_ekf(&p.shadow),
            t,
        )
    }

    #[test]
    fn waits_for_the_shadow_then_keeps_an_agreeing_bias() {
        let warm = filter([0.5, -0.7, 0.9], 0.01);
        let p = Probation::new(filter([0.0; 3], 1.0), 0.0);
        assert_eq!(check(&p, &warm, 10.0), Verdict::Pending);
        assert_eq!(check(&p, &warm, MAX_S), Verdict::Kept);
        let p = Probation::new(filter([0.51, -0.69, 0.9], 0.02), 0.0);
        assert_eq!(check(&p, &warm, 10.0), Verdict::Kept);
    }

    #[test]
    fn rejects_a_bias_the_shadow_contradicts() {
        let warm = filter([0.5, -0.7, 0.9], 0.01);
        // 0.2 deg/s off on one axis with σ 0.01 and 0.02: NIS = 0.04 / 5e-4 = 80.
        let p = Probation::new(filter([0.7, -0.7, 0.9], 0.02), 0.0);
        match check(&p, &warm, 10.0) {
            Verdict::Rejected { nis } => assert!((nis - 80.0).abs() < 1e-6, "{nis}"),
            v => panic!("{v:?}"),
        }
        // Before the shadow knows the bias to TEST_STD_DPS (σ 0.05 here), a difference it
        // already contradicts rejects: 0.4 deg/s off, NIS 0.16 / 0.0026 ≈ 61.5.
        let p = Probation::new(filter([0.9, -0.7, 0.9], 0.05), 0.0);
        assert!(matches!(check(&p, &warm, 10.0), Verdict::Rejected { nis } if nis > GATE_CHI2));
        // ... and one it does not is pending, not kept.
        let p = Probation::new(filter([0.55, -0.7, 0.9], 0.05), 0.0);
        assert_eq!(check(&p, &warm, 10.0), Verdict::Pending);
    }

    #[test]
    fn an_attitude_and_biases_beyond_their_summed_covariance_contradict() {
        use nalgebra::Rotation3;
        let sd = 0.01f64.to_radians();
        let cov = Matrix9::from_diagonal_element(sd * sd);
        let shadow = AttitudeEstimate {
            rotation: Rotation3::from_euler_angles(0.1, -0.2, 1.0).into_inner(),
            bias: Vector3::new(0.01, 0.0, -0.01),
            accel_bias: Vector3::new(0.001, 0.0, 0.0),
            covariance: cov * 4.0,
        };
        // Summed σ √5 × 0.01 per component: 0.05° of roll is NIS 5 (kept), 0.1° 20 and
        // 0.01 deg/s of bias on top 20 + 0.2 (also kept), 0.12° 28.8 (not).
        for (roll_deg, bias_dps, want) in [
            (0.05, 0.0, None),
            (0.1, 0.01, None),
            (0.12, 0.0, Some(28.8)),
        ] {
            let turn = Rotation3::from_euler_angles(f64::to_radians(roll_deg), 0.0, 0.0);
            let warm = AttitudeEstimate {
                rotation: shadow.rotation * turn.into_inner(),
                bias: shadow.bias + Vector3::new(0.0, f64::to_radians(bias_dps), 0.0),
                accel_bias: shadow.accel_bias,
                covariance: cov,
            };
            let got = joint_contradiction(&warm, &shadow);
            match (got, want) {
                (None, None) => {}
                (Some(nis), Some(w)) => assert!((nis - w).abs() < 1e-6, "{roll_deg}: {nis}"),
                _ => panic!("{roll_deg}, {bias_dps}: {got:?}, wanted {want:?}"),
            }
        }
    }

    #[test]
    fn a_kept_bias_is_widened_to_the_sigma_published_on_probation() {
        let (warm, shadow) = (
            filter([0.53, -0.7, 0.9], 0.003),
            filter([0.5, -0.7, 0.9], 0.02),
        );
        let (w, s) = (BiasEstimate::of_ekf(&warm), BiasEstimate::of_ekf(&shadow));
        let add = kept_bias_inflation(&w, &s);
        let published = bias_std_on_probation(
            &warm.bias_std(),
            &warm.bias(),
            &shadow.bias(),
            &shadow.bias_std(),
        );
        for i in 0..3 {
            let kept = (warm.bias_std()[i].powi(2) + add[i]).sqrt();
            assert!(
                (kept - published[i]).abs() < 1e-12,
                "{i}: {kept} {published}"
            );
        }
        // Roll: √(0.003² + 0.03² + 0.02²) = 0.0362 deg/s; pitch √(0.003² + 0.02²) = 0.0202.
        assert!(
            (published.x.to_degrees() - 0.036180).abs() < 1e-5,
            "{published}"
        );
        assert!(
            (published.y.to_degrees() - 0.020224).abs() < 1e-5,
            "{published}"
        );
    }

    #[test]
    fn the_published_bias_sigma_covers_the_shadow_and_its_own_sigma() {
        let std = Vector3::new(0.003, 0.003, 0.003);
        // Roll 0.004 from the shadow, whose σ is 0.012: √(0.003² + 0.004² + 0.012²) = 0.013.
        let warm = Vector3::new(0.104, -0.2, 0.0);
        let shadow = Vector3::new(0.1, -0.2, 0.0);
        let shadow_std = Vector3::new(0.012, 0.0, 0.004);
        let w = bias_std_on_probation(&std, &warm, &shadow, &shadow_std);
        assert!((w.x - 0.013).abs() < 1e-12, "{w}");
        assert!((w.y - 0.003).abs() < 1e-12, "{w}");
        assert!((w.z - 0.005).abs() < 1e-12, "{w}");
    }

    #[test]
    fn the_published_sigma_covers_the_disagreement_with_the_shadow() {
        let std = Vector3::new(0.003, 0.004, 0.01);
        // 0.004 of roll apart: hypot(0.003, 0.004) = 0.005; pitch the shadow's σ 0.003 on
        // top of its own: 0.005; yaw across ±π: 0.02 apart.
        let pi = std::f64::consts::PI;
        let warm = Vector3::new(0.104, 0.0, pi - 0.01);
        let shadow = Vector3::new(0.1, 0.0, -pi + 0.01);
        let shadow_std = Vector3::new(0.0, 0.003, 0.0);
        let w = attitude_std_on_probation(&std, &warm, &shadow, &shadow_std);
        assert!((w.x - 0.005).abs() < 1e-12, "{w}");
        assert!((w.y - 0.005).abs() < 1e-12, "{w}");
        assert!((w.z - 0.01f64.hypot(0.02)).abs() < 1e-9, "{w}");
    }
}
