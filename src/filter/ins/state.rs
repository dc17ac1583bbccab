//! The navigator's nominal state and its error-state layout (docs/model.md §16.1).
//!
//! Nominal: attitude R_nb (a unit quaternion, body to NED), NED velocity and position of the
//! IMU, gyro and accelerometer biases, the sea's slow states (the hull's speed through the
//! water along its heading, and the current: the water's NED velocity, north and east), and
//! the compass's: its deviation A + B sin ψ + C cos ψ and its lag; and the Earth's rate
//! about north (a state where the latitude is not known); and the GNSS antenna's position and
//! the age of its velocities; and the mean track: where the roll centre would be without the
//! waves; and the surge: the rate at which the speed through the water changes.
//!
//! The error state δx has `N` components, in the order of the `I_*` offsets. The attitude
//! error is a body-frame rotation vector: R = R̂ Exp(δθ). Every other component is additive.

use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector2, Vector3};

/// Error-state dimension.
pub const N: usize = 30;
/// Offsets of the error-state blocks.
pub const I_THETA: usize = 0;
pub const I_VEL: usize = 3;
pub const I_POS: usize = 6;
pub const I_BG: usize = 9;
pub const I_BA: usize = 12;
/// Speed through the water along the heading, m/s.
pub const I_SPEED: usize = 15;
/// Current, north and east, m/s.
pub const I_CURRENT: usize = 16;
/// Compass deviation A, B, C, rad.
pub const I_DEVIATION: usize = 18;
/// Compass lag, s.
pub const I_LAG: usize = 21;
/// The Earth's rate about north, rad/s.
pub const I_EARTH: usize = 22;
/// The GNSS antenna's position from the IMU, body axes, m.
pub const I_ARM: usize = 23;
/// The age of a GNSS velocity when its line arrives, s.
pub const I_DELAY: usize = 26;
/// The mean track's position, north and east, m.
pub const I_TRACK: usize = 27;
/// The surge: the rate of change of the speed through the water, m/s².
pub const I_SURGE: usize = 29;

/// An error-state vector.
pub type ErrorVector = SVector<f64, N>;
/// One row of a measurement Jacobian (∂h/∂δx).
pub type Row = SVector<f64, N>;

/// The nominal state.
#[derive(Clone, Debug, PartialEq)]
pub struct Nominal {
    /// Body to NED.
    pub q: UnitQuaternion<f64>,
    /// IMU velocity, NED, m/s.
    pub vel: Vector3<f64>,
    /// IMU position, NED from the start point, m.
    pub pos: Vector3<f64>,
    /// Gyro bias, rad/s.
    pub bg: Vector3<f64>,
    /// Accelerometer bias, m/s².
    pub ba: Vector3<f64>,
    /// Speed through the water along the heading, m/s.
    pub speed: f64,
    /// Current, north and east, m/s.
    pub current: Vector2<f64>,
    /// Compass deviation A, B, C (the compass reads ψ + A + B sin ψ + C cos ψ), rad.
    pub deviation: Vector3<f64>,
    /// Compass lag: the heading a line carries is the one of this long before, s.
    pub lag: f64,
    /// The Earth's rate about north, Ω cos(latitude), rad/s.
    pub earth_north: f64,
    /// The GNSS antenna's position from the IMU, body axes, m.
    pub arm: Vector3<f64>,
    /// The age of a GNSS velocity when its line arrives, s.
    pub gnss_delay: f64,
    /// The mean track's position, north and east from the start point, m: it moves at the
    /// speed along the heading plus the current, and the roll centre's horizontal position
    /// is on it up to the waves' orbit (docs/model.md §16.4).
    pub track: Vector2<f64>,
    /// The surge: how fast the speed through the water is changing, m/s² (a Gauss-Markov
    /// process: a boat that slows or speeds up does so smoothly, over tens of seconds).
    pub surge: f64,
}

impl Nominal {
    /// At rest at the origin with attitude `q`.
    pub fn at_rest(q: UnitQuaternion<f64>) -> Self {
        Self {
            q,
            vel: Vector3::zeros(),
            pos: Vector3::zeros(),
            bg: Vector3::zeros(),
            ba: Vector3::zeros(),
            speed: 0.0,
            current: Vector2::zeros(),
            deviation: Vector3::zeros(),
            lag: 0.0,
            earth_north: 0.0,
            arm: Vector3::zeros(),
            gnss_delay: 0.0,
            track: Vector2::zeros(),
            surge: 0.0,
        }
    }

    /// R_nb, body to NED.
    pub fn rotation(&self) -> Matrix3<f64> {
        self.q.to_rotation_matrix().into_inner()
    }

    /// The state moved by the error `dx` (x ⊞ δx).
    pub fn plus(&self, dx: &ErrorVector) -> Self {
        let mut x = self.clone();
        x.inject(dx);
        x
    }

    /// Moves the state by the error `dx` in place.
    pub fn inject(&mut self, dx: &ErrorVector) {
        let dtheta = dx.fixed_rows::<3>(I_THETA).into_owned();
        self.q *= UnitQuaternion::from_scaled_axis(dtheta);
        self.q.renormalize_fast();
        self.vel += dx.fixed_rows::<3>(I_VEL);
        self.pos += dx.fixed_rows::<3>(I_POS);
        self.bg += dx.fixed_rows::<3>(I_BG);
        self.ba += dx.fixed_rows::<3>(I_BA);
        self.speed += dx[I_SPEED];
        self.current += dx.fixed_rows::<2>(I_CURRENT);
        self.deviation += dx.fixed_rows::<3>(I_DEVIATION);
        self.lag += dx[I_LAG];
        self.earth_north += dx[I_EARTH];
        self.arm += dx.fixed_rows::<3>(I_ARM);
        self.gnss_delay += dx[I_DELAY];
        self.track += dx.fixed_rows::<2>(I_TRACK);
        self.surge += dx[I_SURGE];
    }

    /// Roll, pitch, yaw (Z-Y-X), rad; yaw in (−π, π].
    pub fn euler(&self) -> Vector3<f64> {
        euler_of(&self.rotation())
    }
}

/// Z-Y-X Euler angles (roll, pitch, yaw) of R_nb, rad. Pitch is asin(−r20), clamped so that a
/// rounding past ±1 gives ±90° and not NaN.
pub fn euler_of(r: &Matrix3<f64>) -> Vector3<f64> {
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    Vector3::new(roll, pitch, yaw)
}

/// R_nb from Z-Y-X Euler angles (roll, pitch, yaw), rad.
pub fn quaternion_of(euler: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(euler.x, euler.y, euler.z)
}

/// The cross-product matrix [v]×.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_the_body_frame_error() {
        let e = Vector3::new(0.3, -0.4, 2.5);
        let x = Nominal::at_rest(quaternion_of(&e));
        assert!((x.euler() - e).amax() < 1e-12);
        // nalgebra's Euler convention is the filter's: roll about x, then pitch, then yaw.
        let r = x.rotation();
        let m = crate::filter::model::rotation_body_from_level(e.x, e.y, e.z).transpose();
        assert!((r - m).amax() < 1e-12);
        // A small body-frame rotation about x moves roll by its size at zero pitch.
        let level = Nominal::at_rest(quaternion_of(&Vector3::new(0.0, 0.0, 1.0)));
        let mut dx = ErrorVector::zeros();
        dx[I_THETA] = 1e-3;
        let moved = level.plus(&dx).euler();
        assert!((moved.x - 1e-3).abs() < 1e-9 && moved.y.abs() < 1e-9);
    }

    #[test]
    fn pitch_past_ninety_degrees_is_a_number() {
        let x = Nominal::at_rest(quaternion_of(&Vector3::new(
            0.1,
            std::f64::consts::FRAC_PI_2,
            0.2,
        )));
        assert!(x.euler().iter().all(|v| v.is_finite()));
    }
}
