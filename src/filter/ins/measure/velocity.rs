//! A GNSS velocity, NED (from speed and course over ground, or gpsd's velN/velE/velD): the
//! velocity of the antenna, which sits at the state's `arm` (body axes, m) from the IMU, as it
//! was the state's `gnss_delay` (τ) before the line arrived:
//! v_a = v + R (ω × r) − a (τ − τ₀), ω the bias-corrected body rate, and a the NED
//! acceleration at τ₀ ago, the age the caller has already taken the velocity back to (its
//! history; to first order about it). The arm and the age are states: where they are not
//! configured, the rocking, the turns and the waves' accelerations teach them.

use nalgebra::Vector3;

use super::super::Scalar;
use super::super::state::{I_ARM, I_BG, I_DELAY, I_THETA, I_VEL, Nominal, Row, skew};
use super::arm_velocity;

/// Where the age is taken: the velocity history's acceleration `accel` (NED, m/s²) at the
/// age `delay0` (s) the measured velocity was carried over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Age {
    pub accel: Vector3<f64>,
    pub delay0: f64,
}

/// The antenna's predicted NED velocity for gyro sample `gyro` (rad/s, bias not removed).
pub fn predict(x: &Nominal, gyro: &Vector3<f64>, age: &Age) -> Vector3<f64> {
    x.vel + x.rotation() * arm_velocity(&(gyro - x.bg), &x.arm)
        - age.accel * (x.gnss_delay - age.delay0)
}

/// Jacobian rows of `predict`, north, east, down.
pub fn rows(x: &Nominal, gyro: &Vector3<f64>, age: &Age) -> [Row; 3] {
    let r = x.rotation();
    let w = gyro - x.bg;
    let v_arm = arm_velocity(&w, &x.arm);
    // δ(R v) = −R [v]× δθ; ∂(ω × r)/∂bg = [r]×; ∂(ω × r)/∂r = [ω]×.
    let h_theta = -r * skew(&v_arm);
    let h_bg = r * skew(&x.arm);
    let h_arm = r * skew(&w);
    std::array::from_fn(|i| {
        let mut row = Row::zeros();
        row[I_VEL + i] = 1.0;
        for k in 0..3 {
            row[I_THETA + k] = h_theta[(i, k)];
            row[I_BG + k] = h_bg[(i, k)];
            row[I_ARM + k] = h_arm[(i, k)];
        }
        row[I_DELAY] = -age.accel[i];
        row
    })
}

/// The scalars of a measured velocity's components (`Some` ones, NED), each with its
/// variance (m²/s²).
pub fn scalars(
    x: &Nominal,
    gyro: &Vector3<f64>,
    age: &Age,
    measured: [Option<f64>; 3],
    variance: [f64; 3],
) -> Vec<Scalar> {
    let pred = predict(x, gyro, age);
    let rows = rows(x, gyro, age);
    (0..3)
        .filter_map(|i| {
            measured[i].map(|m| Scalar {
                row: rows[i],
                innovation: m - pred[i],
                variance: variance[i],
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::check;
    use super::*;

    #[test]
    fn the_velocity_rows_match_finite_differences() {
        let gyro = Vector3::new(0.3, -0.5, 0.2);
        let age = Age {
            accel: Vector3::new(0.8, -1.1, 0.4),
            delay0: 0.1,
        };
        for x in check::states() {
            check::jacobian(
                "gnss velocity",
                &x,
                &rows(&x, &gyro, &age),
                |x| predict(x, &gyro, &age).iter().copied().collect(),
                false,
            );
        }
    }
}
