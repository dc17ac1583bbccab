//! A GNSS velocity, NED (from speed and course over ground, or gpsd's velN/velE/velD): the
//! velocity of the antenna, which sits at the state's `arm` (body axes, m) from the IMU:
//! v_a = v + R (ω × r), ω the bias-corrected body rate. The arm is a state: where it is not
//! configured, the rocking and the turns teach it.

use nalgebra::Vector3;

use super::super::Scalar;
use super::super::state::{I_ARM, I_BG, I_THETA, I_VEL, Nominal, Row, skew};
use super::arm_velocity;

/// The antenna's predicted NED velocity for gyro sample `gyro` (rad/s, bias not removed).
pub fn predict(x: &Nominal, gyro: &Vector3<f64>) -> Vector3<f64> {
    x.vel + x.rotation() * arm_velocity(&(gyro - x.bg), &x.arm)
}

/// Jacobian rows of `predict`, north, east, down.
pub fn rows(x: &Nominal, gyro: &Vector3<f64>) -> [Row; 3] {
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
        row
    })
}

/// The scalars of a measured velocity's components (`Some` ones, NED), each with its
/// variance (m²/s²).
pub fn scalars(
    x: &Nominal,
    gyro: &Vector3<f64>,
    measured: [Option<f64>; 3],
    variance: [f64; 3],
) -> Vec<Scalar> {
    let pred = predict(x, gyro);
    let rows = rows(x, gyro);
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
        for x in check::states() {
            check::jacobian(
                "gnss velocity",
                &x,
                &rows(&x, &gyro),
                |x| predict(x, &gyro).iter().copied().collect(),
                false,
            );
        }
    }
}
