//! The navigator's measurement models (docs/model.md §16.3). Each one predicts what its sensor
//! should read from a nominal state and gives the Jacobian rows of that prediction with
//! respect to the error state, checked against finite differences in its tests.
//!
//! - `heading`: a compass's true heading, the yaw of R_nb with its deviation and lag;
//! - `antenna_heading`: a dual-antenna GNSS heading, the yaw of R_nb a configured latency ago;
//! - `velocity`: a GNSS velocity, NED, at an antenna on a lever arm;
//! - `sea`: without GNSS, what the hull's motion on the sea says: along its heading it moves
//!   at its speed through the water plus the current, across it not at all, and it stays on
//!   the mean sea level, each up to the waves' motion.

pub mod antenna_heading;
pub mod heading;
pub mod sea;
pub mod velocity;

use nalgebra::Vector3;

use super::Scalar;
use super::state::{I_POS, I_THETA, Nominal, Row, skew};

/// Yaw of R_nb (rad) and its Jacobian row with respect to the body-frame attitude error.
/// `None` where the heading is not defined: the body's x axis within about 0.6° of the
/// vertical.
pub fn yaw_and_row(x: &Nominal) -> Option<(f64, Row)> {
    let r = x.rotation();
    let (r00, r10) = (r[(0, 0)], r[(1, 0)]);
    let d = r00 * r00 + r10 * r10;
    if d < 1e-4 {
        return None;
    }
    // δR = R [δθ]×: its column 0 is (R[·,1] δθz − R[·,2] δθy).
    let mut row = Row::zeros();
    row[I_THETA + 1] = (-r00 * r[(1, 2)] + r10 * r[(0, 2)]) / d;
    row[I_THETA + 2] = (r00 * r[(1, 1)] - r10 * r[(0, 1)]) / d;
    Some((r10.atan2(r00), row))
}

/// The NED position of a point `arm` (body axes, m) from the IMU, p + R arm, and the Jacobian
/// rows of its north, east and down: δ(p + R arm) = δp − R [arm]× δθ.
pub fn point_position_and_rows(x: &Nominal, arm: &Vector3<f64>) -> (Vector3<f64>, [Row; 3]) {
    let r = x.rotation();
    let dp_theta = -r * skew(arm);
    let rows = std::array::from_fn(|k| {
        let mut row = Row::zeros();
        row[I_POS + k] = 1.0;
        for j in 0..3 {
            row[I_THETA + j] = dp_theta[(k, j)];
        }
        row
    });
    (x.pos + r * arm, rows)
}

/// The rotation of a lever arm's end, body rate `w` (rad/s) × arm `r` (m), in body axes.
pub fn arm_velocity(w: &Vector3<f64>, r: &Vector3<f64>) -> Vector3<f64> {
    w.cross(r)
}

/// The scalar of an angle reading `measured_rad` predicted as `predicted` (its value and row),
/// with noise `variance` (rad²): the innovation wrapped to (−π, π].
pub fn angle_scalar((predicted, row): (f64, Row), measured_rad: f64, variance: f64) -> Scalar {
    Scalar {
        row,
        innovation: crate::filter::model::wrap_pi(measured_rad - predicted),
        variance,
    }
}

#[cfg(test)]
pub(crate) mod check {
    //! Finite-difference checks of a model's Jacobian rows.
    use super::super::state::{ErrorVector, N, Nominal, Row};

    /// Compares `rows` against central differences of `h` about `x`; angles are wrapped when
    /// `angle` is set. Panics naming the row and the component that disagree.
    pub fn jacobian(
        name: &str,
        x: &Nominal,
        rows: &[Row],
        h: impl Fn(&Nominal) -> Vec<f64>,
        angle: bool,
    ) {
        let eps = 1e-6;
        for i in 0..N {
            let mut dx = ErrorVector::zeros();
            dx[i] = eps;
            let (up, down) = (h(&x.plus(&dx)), h(&x.plus(&(-dx))));
            for (m, row) in rows.iter().enumerate() {
                let mut diff = up[m] - down[m];
                if angle {
                    diff = crate::filter::model::wrap_pi(diff);
                }
                let fd = diff / (2.0 * eps);
                let tol = 1e-6 * (1.0 + fd.abs());
                assert!(
                    (fd - row[i]).abs() <= tol,
                    "{name}: row {m}, state {i}: analytic {} finite difference {fd}",
                    row[i]
                );
            }
        }
    }

    /// Some states that are not special: tilted, turning, moving, with biases.
    pub fn states() -> Vec<Nominal> {
        use nalgebra::{Vector2, Vector3};
        [
            (0.0, 0.0, 0.0),
            (0.3, -0.2, 1.0),
            (-0.6, 0.5, -2.5),
            (1.2, 1.3, 3.0),
            (2.9, -0.1, -0.7),
        ]
        .iter()
        .map(|&(r, p, y)| {
            let mut x =
                Nominal::at_rest(super::super::state::quaternion_of(&Vector3::new(r, p, y)));
            x.vel = Vector3::new(1.5, -0.7, 0.2);
            x.pos = Vector3::new(10.0, -4.0, 0.3);
            x.bg = Vector3::new(0.01, -0.02, 0.005);
            x.ba = Vector3::new(0.02, 0.01, -0.03);
            x.speed = 2.1;
            x.current = Vector2::new(0.3, -0.2);
            x.arm = Vector3::new(-1.0, 0.4, -2.5);
            x.gnss_delay = 0.13;
            x
        })
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_yaw_row_matches_finite_differences() {
        for x in check::states() {
            let (_, row) = yaw_and_row(&x).unwrap();
            check::jacobian("yaw", &x, &[row], |x| vec![x.euler().z], true);
        }
    }
}
