//! Known non-gravity terms of the accelerometer on a rocking, turning boat (docs/model.md §6), so the
//! filter's gravity-only observation sees less of them:
//!
//! - lever arm: the IMU at r from the roll/pitch centre feels α × r + ω × (ω × r);
//! - turn: at speed V with course rate χ', the centripetal V χ' points to starboard in the
//!   heading frame, which is (0, V χ' cos φ, −V χ' sin φ) in body axes.
//!
//! What remains (heave, surge, waves' orbital motion) is handled by the adaptive noise and the
//! χ² gate in the estimator.

use nalgebra::Vector3;

use crate::filter::model::Trig;

/// α × r + ω × (ω × r), m/s².
#[inline]
pub fn lever_arm_accel(
    omega: &Vector3<f64>,
    alpha: &Vector3<f64>,
    r: &Vector3<f64>,
) -> Vector3<f64> {
    alpha.cross(r) + omega.cross(&omega.cross(r))
}

/// Specific force of the turn's centripetal acceleration in body axes, m/s².
#[inline]
pub fn turn_accel(speed_mps: f64, course_rate_rps: f64, trig: &Trig) -> Vector3<f64> {
    let a = speed_mps * course_rate_rps;
    Vector3::new(0.0, a * trig.cos_roll, -a * trig.sin_roll)
}

/// First-order low-pass (exponential moving average) with time constant `tau_s`.
#[derive(Clone, Copy, Debug, Default)]
pub struct LowPass {
    value: f64,
    primed: bool,
}

impl LowPass {
    #[inline]
    pub fn update(&mut self, x: f64, dt_s: f64, tau_s: f64) -> f64 {
        if !self.primed {
            self.value = x;
            self.primed = true;
        } else {
            let k = dt_s / (tau_s + dt_s);
            self.value += k * (x - self.value);
        }
        self.value
    }

    pub fn value(&self) -> f64 {
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::sim::motion::MotionState;
    use crate::tools::sim::sensors::specific_force;

    #[test]
    fn removing_both_terms_leaves_gravity() {
        let att = Vector3::new(0.12, -0.05, 0.8);
        let m = MotionState {
            att,
            att_rate: Vector3::zeros(),
            omega: Vector3::new(0.6, -0.3, 0.1),
            course_rad: 0.8,
            course_rate_rps: 0.2,
            heave_accel_mps2: 0.0,
            heave_m: 0.0,
            heave_velocity_mps: 0.0,
            roll_integral: 0.0,
            pitch_integral: 0.0,
        };
        let alpha = Vector3::new(3.0, -1.0, 0.2);
        let r = Vector3::new(0.4, 0.1, -0.3);
        let g = 9.80665;
        let f = specific_force(&m, &alpha, &r, 1.5, g);
        let t = Trig::new(att.x, att.y);
        let rest = f - lever_arm_accel(&m.omega, &alpha, &r) - turn_accel(1.5, 0.2, &t);
        let gravity = crate::filter::model::gravity_specific_force(&t, g);
        // Course equals heading here, so the two terms are all there is.
        assert!(
            (rest - gravity).norm() < 1e-9,
            "{}",
            (rest - gravity).norm()
        );
    }

    #[test]
    fn low_pass_converges() {
        let mut lp = LowPass::default();
        for _ in 0..10_000 {
            lp.update(2.0, 0.001, 1.0);
        }
        assert!((lp.value() - 2.0).abs() < 1e-12);
    }
}
