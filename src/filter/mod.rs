//! The filters: the source report's 6-state extended Kalman filter (docs/source-report.md §3.2,
//! docs/model.md: roll, pitch, yaw and three gyro biases), and the error-state inertial
//! navigator (`ins`, docs/model.md §16).
//!
//! Pure math: the filter owns no clock, channel or file. `predict` takes the gyro sample and
//! the step length, `update_accel` / `update_heading` take a measurement and its noise. The
//! caller (`crate::estimator`) decides time, units, mounting, Earth rate and gating policy.
//!
//! - `model`: the Euler-rate matrix, the gravity observation and their analytic Jacobians.
//! - `ekf`: state, covariance and the block-structured predict / sequential scalar updates.
//! - `init`: start-up on a moving boat (tilt averaged over a wave period, first headings).
//! - `params`: noise parameters in physical units.
//! - `status`: initializing / converging / converged / degraded, from the covariance.
//! - `earth`: the Earth's rotation rate in body axes.
//! - `ins`: the error-state inertial navigator and its measurement models.

pub mod earth;
pub mod ekf;
pub mod init;
pub mod ins;
pub mod model;
pub mod params;
pub mod status;

pub use ekf::{Ekf, UpdateOutcome};
pub use params::NoiseParams;
pub use status::FilterStatus;
