//! What the estimator does with a gyro rate that may still be a fault's: a rate taken after
//! a hold (`plausibility::GyroGuard`, its doubt).
//!
//! Each frame the navigator's attitude covariance is widened by the rotation the rate may
//! have made. A rotation whose tilt passes `GAP_TILT_STD_MAX_RAD` is then checked against
//! gravity once the rates are no longer in doubt: for `FAULT_CHECK_S` the accelerometer's
//! specific force, turned into the navigation frame by the filter's attitude at the doubt's
//! end carried on by the gyro, is averaged, and a mean further than `FAULT_TILT_RAD` from
//! the vertical says the rotation was the fault's and the filter went with it. The filter
//! then starts again from the accelerometer, its bias carried. A fast real motion (a slam, a
//! hand-held unit turned fast) is held and doubted the same way, and passes the check: the
//! filter followed it, and gravity agrees.
//!
//! Without it a 5 rad/s spike lasting 0.1 s on the roll gyro left the navigator 21° off with
//! a σ of 0.4°, and a 1 rad/s one lasting 1 s left the report's filter 7.8° off with a σ of
//! 1°, both `converged` (`tests/faults.rs`).

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::{Estimator, GAP_TILT_STD_MAX_RAD};

/// How long the accelerometer is compared with the attitude after a large doubt, s (about a
/// wave period, the start-up's tilt window).
pub const FAULT_CHECK_S: f64 = 2.0;
/// A mean specific force this far from the filter's vertical after a large doubt restarts the
/// filter, rad (5°: a hull's mean horizontal acceleration over 2 s is a degree or two of it).
pub const FAULT_TILT_RAD: f64 = 0.0873;

/// Where the estimator is with a large gyro doubt.
#[derive(Clone, Copy, Debug)]
pub(super) enum FaultWatch {
    /// The rates are in doubt, and their rotation has passed `GAP_TILT_STD_MAX_RAD` of tilt.
    Doubt,
    /// The doubt has ended at `since_s` (IMU time), the filter's attitude then `at_end`
    /// (body to navigation frame): the specific force is summed in the navigation frame of
    /// that attitude carried on by the gyro alone (`carried`, body now to body then), so
    /// that the aiding's corrections since do not hide what it was.
    Check {
        since_s: f64,
        at_end: Matrix3<f64>,
        carried: Rotation3<f64>,
        sum: Vector3<f64>,
    },
}

impl Estimator {
    /// Variances about the IMU's axes (rad²) as a covariance in body axes; None if all zero
    /// (also the doubt's squared rotation, for its tilt).
    pub(super) fn doubt_in_body(&self, var: &[f64; 3]) -> Option<Matrix3<f64>> {
        if var.iter().all(|v| *v == 0.0) {
            return None;
        }
        let d = Matrix3::from_diagonal(&Vector3::from(*var));
        Some(if self.mount_is_identity {
            d
        } else {
            self.mount * d * self.mount.transpose()
        })
    }

    /// Judges the rotation the rates now in doubt have made (`GyroGuard::turned`, IMU axes,
    /// rad) and, after a large one, the specific force (`accel`, body axes, used where
    /// `accel_ok`): true when the filter is to start again now.
    pub(super) fn gyro_fault_restart(
        &mut self,
        turned: &[f64; 3],
        gyro: &Vector3<f64>,
        dt: f64,
        accel: &Vector3<f64>,
        accel_ok: bool,
    ) -> bool {
        let in_doubt = self.doubt_in_body(&turned.map(|t| t * t));
        // Nearly every frame: no doubt, nothing watched.
        if in_doubt.is_none() && self.fault_watch.is_none() {
            return false;
        }
        let body_to_nav = match (&self.nav, &self.ekf) {
            (Some(nav), _) => nav.ins().map(|i| i.state().rotation()),
            (None, Some(ekf)) => {
                let a = ekf.attitude();
                Some(Rotation3::from_euler_angles(a.x, a.y, a.z).into_inner())
            }
            (None, None) => None,
        };
        let Some(r) = body_to_nav else {
            self.fault_watch = None;
            return false;
        };
        if let Some(d) = in_doubt {
            // The doubt in the navigation frame: its north and east parts are tilt.
            let n = r * d * r.transpose();
            if (n[(0, 0)] + n[(1, 1)]).sqrt() > GAP_TILT_STD_MAX_RAD {
                self.fault_watch = Some(FaultWatch::Doubt);
            }
            return false;
        }
        let t = self.imu_time_s;
        let (since_s, at_end, mut carried, mut sum) = match self.fault_watch {
            None => return false,
            Some(FaultWatch::Doubt) => (t, r, Rotation3::identity(), Vector3::zeros()),
            Some(FaultWatch::Check {
                since_s,
                at_end,
                carried,
                sum,
            }) => (since_s, at_end, carried, sum),
        };
        carried *= Rotation3::new(gyro * dt);
        if accel_ok {
            sum += at_end * (carried * accel);
        }
        if t - since_s < FAULT_CHECK_S {
            self.fault_watch = Some(FaultWatch::Check {
                since_s,
                at_end,
                carried,
                sum,
            });
            return false;
        }
        self.fault_watch = None;
        // Down is +z: the mean specific force of a hull whose attitude is right points up.
        sum.xy().norm().atan2(-sum.z) > FAULT_TILT_RAD
    }
}
