//! Strapdown integration of one IMU sample (docs/model.md §16.2): attitude, velocity and
//! position at the IMU rate, with the Earth's rate, Coriolis, and the coning and sculling
//! corrections of samples that are rates (not increments) held over their period.
//!
//! The samples are taken as constant over their period; the correction terms use the
//! previous sample's increments (the two-sample forms): Δθ' = Δθ + (1/12) Δθ₋ × Δθ and
//! Δv' = Δv + ½ Δθ × Δv + (1/12)(Δθ₋ × Δv + Δv₋ × Δθ).

use nalgebra::{UnitQuaternion, Vector3};

use super::state::Nominal;

/// One IMU sample in body axes, bias not removed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuStep {
    /// Angular rate, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force, m/s².
    pub accel: Vector3<f64>,
    /// The sample's period, s.
    pub dt: f64,
}

/// What the last sample left for the next one's coning and sculling terms.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Increments {
    dtheta: Vector3<f64>,
    dvel: Vector3<f64>,
    valid: bool,
}

impl Increments {
    /// Forgets the previous sample (after a gap: its increments no longer border the next).
    pub fn break_chain(&mut self) {
        self.valid = false;
    }
}

/// The NED-frame terms of one step the covariance propagation needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTerms {
    /// Specific force in NED, bias removed, integrated over the step: ∫ R f dt, m/s.
    pub dvel_n: Vector3<f64>,
}

/// Advances `x` by one IMU sample, in a local NED frame with gravity `gravity_n` (m/s², down
/// positive in z) that turns with the Earth at `earth_n` (rad/s, NED).
pub fn step(
    x: &mut Nominal,
    imu: &ImuStep,
    prev: &mut Increments,
    gravity_n: &Vector3<f64>,
    earth_n: &Vector3<f64>,
) -> StepTerms {
    let dt = imu.dt;
    let dtheta = (imu.gyro - x.bg) * dt;
    let dvel = (imu.accel - x.ba) * dt;
    let (dtheta_c, dvel_c) = if prev.valid {
        (
            dtheta + prev.dtheta.cross(&dtheta) / 12.0,
            dvel + dtheta.cross(&dvel) * 0.5
                + (prev.dtheta.cross(&dvel) + prev.dvel.cross(&dtheta)) / 12.0,
        )
    } else {
        (dtheta, dvel + dtheta.cross(&dvel) * 0.5)
    };
    *prev = Increments {
        dtheta,
        dvel,
        valid: true,
    };
    // The specific force is resolved at the step's start attitude (the sculling term carries
    // the rotation within the step).
    let dvel_n = x.q * dvel_c;
    let earth = UnitQuaternion::from_scaled_axis(-earth_n * dt);
    x.q = earth * x.q * UnitQuaternion::from_scaled_axis(dtheta_c);
    x.q.renormalize_fast();
    let coriolis = -2.0 * earth_n.cross(&x.vel);
    let v0 = x.vel;
    x.vel += dvel_n + (gravity_n + coriolis) * dt;
    x.pos += (v0 + x.vel) * (0.5 * dt);
    StepTerms { dvel_n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::ins::state::quaternion_of;

    const G: f64 = 9.80665;

    #[test]
    fn at_rest_level_nothing_moves() {
        let mut x = Nominal::at_rest(quaternion_of(&Vector3::new(0.0, 0.0, 0.7)));
        let imu = ImuStep {
            gyro: Vector3::zeros(),
            accel: Vector3::new(0.0, 0.0, -G),
            dt: 0.01,
        };
        let mut prev = Increments::default();
        for _ in 0..10_000 {
            step(
                &mut x,
                &imu,
                &mut prev,
                &Vector3::new(0.0, 0.0, G),
                &Vector3::zeros(),
            );
        }
        assert!(x.vel.norm() < 1e-9 && x.pos.norm() < 1e-6, "{x:?}");
        assert!((x.euler() - Vector3::new(0.0, 0.0, 0.7)).amax() < 1e-12);
    }

    #[test]
    fn coning_motion_keeps_the_attitude() {
        // Classic coning motion (the body's x axis traces a 1° cone at 10 Hz), sampled as
        // a unit that outputs angle increments does: a 1 kHz integration with and without
        // the coning term against the rotation composed at 1 MHz.
        let omega = std::f64::consts::TAU * 10.0;
        let alpha = 1f64.to_radians();
        let rate = |t: f64| {
            // Ω (−2 sin²(α/2), −sin α sin Ωt, sin α cos Ωt)
            Vector3::new(
                -2.0 * (alpha / 2.0).sin().powi(2) * omega,
                -alpha.sin() * (omega * t).sin() * omega,
                alpha.sin() * (omega * t).cos() * omega,
            )
        };
        let h = 1e-6;
        let mut truth = UnitQuaternion::identity();
        for k in 0..1_000_000 {
            truth *= UnitQuaternion::from_scaled_axis(rate((k as f64 + 0.5) * h) * h);
        }
        let run = |coning: bool| {
            let dt = 1e-3;
            let mut x = Nominal::at_rest(UnitQuaternion::identity());
            let mut prev = Increments::default();
            for k in 0..1000 {
                // The sample's increment over its period (midpoint sums), as a mean rate.
                let sub = 100;
                let inc: Vector3<f64> = (0..sub)
                    .map(|j| rate(k as f64 * dt + (j as f64 + 0.5) * dt / sub as f64))
                    .sum::<Vector3<f64>>()
                    / sub as f64;
                let imu = ImuStep {
                    gyro: inc,
                    accel: Vector3::zeros(),
                    dt,
                };
                if !coning {
                    prev.break_chain();
                }
                step(
                    &mut x,
                    &imu,
                    &mut prev,
                    &Vector3::zeros(),
                    &Vector3::zeros(),
                );
            }
            x.q
        };
        let with = truth.angle_to(&run(true));
        let without = truth.angle_to(&run(false));
        assert!(with < 0.2 * without, "with {with:e} without {without:e}");
    }

    #[test]
    fn earth_rate_turns_a_still_imu_in_the_local_frame() {
        // A gyro that senses the Earth's rate, integrated in a frame that turns with the
        // Earth: the attitude stays put.
        let lat: f64 = 35f64.to_radians();
        let w = crate::filter::earth::EARTH_RATE_RPS;
        let earth_n = Vector3::new(w * lat.cos(), 0.0, -w * lat.sin());
        let q0 = quaternion_of(&Vector3::new(0.05, -0.02, 1.2));
        let mut x = Nominal::at_rest(q0);
        let imu = ImuStep {
            gyro: q0.inverse() * earth_n,
            accel: q0.inverse() * Vector3::new(0.0, 0.0, -G),
            dt: 0.01,
        };
        let mut prev = Increments::default();
        for _ in 0..60_000 {
            step(
                &mut x,
                &imu,
                &mut prev,
                &Vector3::new(0.0, 0.0, G),
                &earth_n,
            );
        }
        // 600 s: the Earth turned 2.5°; without the frame's turn the attitude would too.
        assert!(x.q.angle_to(&q0) < 1e-4, "{}", x.q.angle_to(&q0));
    }
}
