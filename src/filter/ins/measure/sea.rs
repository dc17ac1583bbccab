//! What the hull's motion on the sea says without GNSS (docs/model.md §16.4), as
//! pseudo-measurements of the roll centre, which sits at `arm` (body axes, m) from the IMU
//! (the IMU's lever arm, negated):
//!
//! - along the heading it moves at its speed through the water plus the current
//!   (`forward`: 0 = c·(v_c − current) − speed, c the heading's unit vector);
//! - across the heading it moves with the current only (`lateral`: 0 = c⊥·(v_c − current));
//! - it stays on the mean sea level (`level`: 0 = p_c,down);
//! - it stays on its mean track, along and across the heading (`displacement`: 0 = c·d and
//!   0 = c⊥·d, d = p_c,horizontal − track): the waves move it in an orbit, not away.
//!
//! A configured speed is not measured here: it is where the speed state starts.
//!
//! Each holds up to the waves' motion, which the caller's noise covers. v_c = v + R (ω × a)
//! and p_c = p + R a, ω the bias-corrected body rate.

use nalgebra::Vector3;

use super::super::Scalar;
use super::super::state::{I_BG, I_CURRENT, I_SPEED, I_THETA, I_TRACK, I_VEL, Nominal, Row, skew};
use super::{arm_velocity, point_position_and_rows, yaw_and_row};

/// The predictions (forward, lateral, level) and their Jacobian rows; None where the
/// heading is not defined.
pub fn predict_and_rows(
    x: &Nominal,
    gyro: &Vector3<f64>,
    arm: &Vector3<f64>,
) -> Option<([f64; 3], [Row; 3])> {
    let (yaw, yaw_row) = yaw_and_row(x)?;
    let (s, c) = yaw.sin_cos();
    let r = x.rotation();
    let w = arm_velocity(&(gyro - x.bg), arm);
    let vc = x.vel + r * w;
    let (a, b) = (vc.x - x.current.x, vc.y - x.current.y);
    let along = c * a + s * b;
    let across = -s * a + c * b;
    // δv_c = δv − R [w]× δθ + R [arm]× δbg.
    let dv_theta = -r * skew(&w);
    let dv_bg = r * skew(arm);
    let mut fwd = Row::zeros();
    let mut lat = Row::zeros();
    for k in 0..3 {
        let (uf, ul) = ([c, s, 0.0][k], [-s, c, 0.0][k]);
        fwd[I_VEL + k] = uf;
        lat[I_VEL + k] = ul;
        for j in 0..3 {
            fwd[I_THETA + j] += uf * dv_theta[(k, j)];
            lat[I_THETA + j] += ul * dv_theta[(k, j)];
            fwd[I_BG + j] += uf * dv_bg[(k, j)];
            lat[I_BG + j] += ul * dv_bg[(k, j)];
        }
    }
    // Through the heading: ∂along/∂ψ = across, ∂across/∂ψ = −along.
    fwd += yaw_row * across;
    lat -= yaw_row * along;
    fwd[I_CURRENT] = -c;
    fwd[I_CURRENT + 1] = -s;
    lat[I_CURRENT] = s;
    lat[I_CURRENT + 1] = -c;
    fwd[I_SPEED] = -1.0;
    let (pc, [_, _, lvl]) = point_position_and_rows(x, arm);
    Some(([along - x.speed, across, pc.z], [fwd, lat, lvl]))
}

/// The displacement from the mean track along and across the heading, and its Jacobian
/// rows; None where the heading is not defined.
pub fn displacement_and_rows(x: &Nominal, arm: &Vector3<f64>) -> Option<([f64; 2], [Row; 2])> {
    let (yaw, yaw_row) = yaw_and_row(x)?;
    let (s, c) = yaw.sin_cos();
    let (pc, [north, east, _]) = point_position_and_rows(x, arm);
    let (dn, de) = (pc.x - x.track.x, pc.y - x.track.y);
    let along = c * dn + s * de;
    let across = -s * dn + c * de;
    // δd = δp_c,horizontal − δtrack, along and across.
    let mut rows = [north * c + east * s, east * c - north * s];
    for (row, u) in rows.iter_mut().zip([[c, s], [-s, c]]) {
        row[I_TRACK] = -u[0];
        row[I_TRACK + 1] = -u[1];
    }
    rows[0] += yaw_row * across;
    rows[1] -= yaw_row * along;
    Some(([along, across], rows))
}

/// The displacement's two pseudo-measurements (both read 0) with their variances, m².
pub fn displacement(x: &Nominal, arm: &Vector3<f64>, variance: [f64; 2]) -> Option<[Scalar; 2]> {
    let (pred, rows) = displacement_and_rows(x, arm)?;
    Some(std::array::from_fn(|i| Scalar {
        row: rows[i],
        innovation: -pred[i],
        variance: variance[i],
    }))
}

/// The three pseudo-measurements (all read 0) with their variances (forward and lateral,
/// m²/s²; level, m²).
pub fn scalars(
    x: &Nominal,
    gyro: &Vector3<f64>,
    arm: &Vector3<f64>,
    variance: [f64; 3],
) -> Option<[Scalar; 3]> {
    let (pred, rows) = predict_and_rows(x, gyro, arm)?;
    Some(std::array::from_fn(|i| Scalar {
        row: rows[i],
        innovation: -pred[i],
        variance: variance[i],
    }))
}

#[cfg(test)]
mod tests {
    use super::super::check;
    use super::*;

    #[test]
    fn the_sea_rows_match_finite_differences() {
        let gyro = Vector3::new(0.3, -0.5, 0.2);
        let arm = Vector3::new(0.5, -0.3, 1.2);
        for x in check::states() {
            let (_, rows) = predict_and_rows(&x, &gyro, &arm).unwrap();
            check::jacobian(
                "sea",
                &x,
                &rows,
                |x| predict_and_rows(x, &gyro, &arm).unwrap().0.to_vec(),
                false,
            );
        }
    }

    #[test]
    fn the_displacement_rows_match_finite_differences() {
        let arm = Vector3::new(0.5, -0.3, 1.2);
        for mut x in check::states() {
            x.track = nalgebra::Vector2::new(9.0, -3.5);
            let (_, rows) = displacement_and_rows(&x, &arm).unwrap();
            check::jacobian(
                "displacement",
                &x,
                &rows,
                |x| displacement_and_rows(x, &arm).unwrap().0.to_vec(),
                false,
            );
        }
    }

    #[test]
    fn a_hull_at_its_speed_on_its_heading_reads_zero() {
        let mut x = Nominal::at_rest(super::super::super::state::quaternion_of(&Vector3::new(
            0.0, 0.0, 0.5,
        )));
        x.speed = 2.0;
        x.current = nalgebra::Vector2::new(0.1, 0.2);
        x.vel = Vector3::new(2.0 * 0.5f64.cos() + 0.1, 2.0 * 0.5f64.sin() + 0.2, 0.0);
        let (pred, _) = predict_and_rows(&x, &Vector3::zeros(), &Vector3::zeros()).unwrap();
        assert!(pred.iter().all(|p| p.abs() < 1e-12), "{pred:?}");
    }
}
