//! A compass heading (HDT/HDG/HDM once corrected to true by what is configured): the yaw of
//! R_nb as the compass reads it, off by its deviation and late by its lag,
//! z = ψ + A + B sin ψ + C cos ψ − ψ' L, the heading rate ψ' given (the lag's linear term).
//! The innovation is wrapped to (−π, π].

use super::super::Scalar;
use super::super::state::{I_DEVIATION, I_LAG, Nominal, Row};
use super::{angle_scalar, yaw_and_row};

/// The predicted reading and its Jacobian row, for heading rate `yaw_rate` (rad/s); None
/// where the heading is not defined (the body's x axis vertical).
pub fn predict_and_row(x: &Nominal, yaw_rate: f64) -> Option<(f64, Row)> {
    let (yaw, yaw_row) = yaw_and_row(x)?;
    let (s, c) = yaw.sin_cos();
    let d = &x.deviation;
    let mut row = yaw_row * (1.0 + d.y * c - d.z * s);
    row[I_DEVIATION] = 1.0;
    row[I_DEVIATION + 1] = s;
    row[I_DEVIATION + 2] = c;
    row[I_LAG] = -yaw_rate;
    Some((yaw + d.x + d.y * s + d.z * c - yaw_rate * x.lag, row))
}

/// The scalar of a reading `measured_rad` with noise `variance` (rad²).
pub fn scalar(x: &Nominal, measured_rad: f64, yaw_rate: f64, variance: f64) -> Option<Scalar> {
    Some(angle_scalar(
        predict_and_row(x, yaw_rate)?,
        measured_rad,
        variance,
    ))
}

#[cfg(test)]
mod tests {
    use super::super::check;
    use super::*;

    #[test]
    fn the_compass_row_matches_finite_differences_and_the_innovation_wraps() {
        for mut x in check::states() {
            x.deviation = nalgebra::Vector3::new(0.02, -0.05, 0.04);
            x.lag = 0.3;
            let (_, row) = predict_and_row(&x, 0.2).unwrap();
            check::jacobian(
                "compass",
                &x,
                &[row],
                |x| vec![predict_and_row(x, 0.2).unwrap().0],
                true,
            );
            let s = scalar(&x, 3.1, 0.2, 1e-4).unwrap();
            assert!(s.innovation.abs() <= std::f64::consts::PI);
        }
    }
}
