//! A dual-antenna GNSS heading (its baseline's offset already added): the yaw of R_nb as it
//! was when the receiver measured it, z = ψ − Δψ, Δψ the yaw's change since then (over the
//! receiver's configured latency, from the navigator's history of its own yaw) given. No
//! deviation or lag states: a satellite heading has no magnetic error, and its latency is the
//! receiver's, configured. The innovation is wrapped to (−π, π].

use super::super::Scalar;
use super::super::state::{Nominal, Row};
use super::{angle_scalar, yaw_and_row};

/// The predicted reading and its Jacobian row, for a yaw that turned by `yaw_change` (rad)
/// since the heading's instant; None where the heading is not defined.
pub fn predict_and_row(x: &Nominal, yaw_change: f64) -> Option<(f64, Row)> {
    let (yaw, row) = yaw_and_row(x)?;
    Some((yaw - yaw_change, row))
}

/// The scalar of a reading `measured_rad` with noise `variance` (rad²).
pub fn scalar(x: &Nominal, measured_rad: f64, yaw_change: f64, variance: f64) -> Option<Scalar> {
    Some(angle_scalar(
        predict_and_row(x, yaw_change)?,
        measured_rad,
        variance,
    ))
}

#[cfg(test)]
mod tests {
    use super::super::super::state::{I_DEVIATION, I_LAG};
    use super::super::check;
    use super::*;

    #[test]
    fn the_antenna_row_matches_finite_differences_and_leaves_the_compass_states_alone() {
        for mut x in check::states() {
            // A compass's deviation and lag in the state change nothing of this reading.
            x.deviation = nalgebra::Vector3::new(0.02, -0.05, 0.04);
            x.lag = 0.3;
            let h = |x: &Nominal| vec![predict_and_row(x, 0.03).unwrap().0];
            let row = predict_and_row(&x, 0.03).unwrap().1;
            check::jacobian("antenna heading", &x, &[row], h, true);
            let untouched = (I_DEVIATION..I_DEVIATION + 3).chain([I_LAG]);
            assert!(untouched.into_iter().all(|i| row[i] == 0.0), "{row}");
            // The reading is the yaw of 0.03 rad of turning ago, wrapped.
            let s = scalar(&x, 3.1, 0.03, 1e-4).unwrap();
            assert!(s.innovation.abs() <= std::f64::consts::PI);
        }
    }
}
