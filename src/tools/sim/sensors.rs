//! Sensor models: what the FOG/accelerometer unit and the compass would report for a true
//! motion state, with their errors (bias and its drift, noise, Earth rate, lever arm,
//! reported and unreported deviation).

use nalgebra::{Matrix3, Vector3};

use super::motion::MotionState;
use super::rng::Rng;
use crate::filter::earth::earth_rate_body;
use crate::filter::model::rotation_body_from_level;

pub use crate::filter::model::STANDARD_GRAVITY;

/// True specific force at the IMU in body axes, m/s²:
/// f = R_bn (a_n − g_n) + α × r + ω × (ω × r), with a_n the centripetal acceleration of the
/// turn at `speed_mps` plus heave.
pub fn specific_force(
    m: &MotionState,
    alpha: &Vector3<f64>,
    lever_arm_m: &Vector3<f64>,
    speed_mps: f64,
    g: f64,
) -> Vector3<f64> {
    let (sc, cc) = m.course_rad.sin_cos();
    let centripetal = speed_mps * m.course_rate_rps;
    let a_n = Vector3::new(-centripetal * sc, centripetal * cc, m.heave_accel_mps2);
    let r_bn = rotation_body_from_level(m.att.x, m.att.y, m.att.z);
    let w = m.omega;
    r_bn * (a_n - Vector3::new(0.0, 0.0, g))
        + alpha.cross(lever_arm_m)
        + w.cross(&w.cross(lever_arm_m))
}

/// Specific force of an along-track acceleration `surge_mps2` (the boat speeding up along its
/// course) in body axes, m/s².
pub fn surge_force(m: &MotionState, surge_mps2: f64) -> Vector3<f64> {
    let (sc, cc) = m.course_rad.sin_cos();
    rotation_body_from_level(m.att.x, m.att.y, m.att.z)
        * Vector3::new(surge_mps2 * cc, surge_mps2 * sc, 0.0)
}

/// Horizontal wave acceleration, level frame (north, east, down), m/s², of a hull that
/// follows the wave surface by `following` (0: none, 1: a raft riding the slope): the orbital
/// acceleration that tilts the apparent vertical towards the surface normal, so that the
/// accelerometer alone would see `1 − following` of the wave roll and pitch (to first order,
/// as linear wave theory has it: g times the slope). This is what makes an accelerometer a
/// poor vertical reference at wave frequency on a real sea.
///
/// It is the derivative of `orbital_velocity`: the orbit is along and across the course, so
/// a turn carries the orbital velocity round with it.
pub fn wave_following_accel(m: &MotionState, following: f64, g: f64) -> Vector3<f64> {
    if following == 0.0 {
        return Vector3::zeros();
    }
    let k = following * g;
    let (along, across) = (-k * m.att.y, k * m.att.x);
    let (s, c) = m.course_rad.sin_cos();
    // The turn rotates the orbital velocity v: d(R v)/dt adds ψ' (−v_E, v_N).
    let [v_n, v_e] = orbital_velocity(m, following, g);
    let w = m.course_rate_rps;
    Vector3::new(
        along * c - across * s - w * v_e,
        along * s + across * c + w * v_n,
        0.0,
    )
}

/// The hull's orbital velocity (north, east), m/s, where it follows the wave surface by
/// `following`: the zero-mean integral of the wave slope's acceleration along and across the
/// course. The GNSS antenna moves with it, and it is the integral of what the accelerometer
/// feels of the waves (`wave_following_accel`).
pub fn orbital_velocity(m: &MotionState, following: f64, g: f64) -> [f64; 2] {
    let k = following * g;
    let (v_along, v_across) = (-k * m.pitch_integral, k * m.roll_integral);
    let (s, c) = m.course_rad.sin_cos();
    [v_along * c - v_across * s, v_along * s + v_across * c]
}

/// `wave_following_accel` as specific force in body axes, m/s².
pub fn wave_following_force(m: &MotionState, following: f64, g: f64) -> Vector3<f64> {
    if following == 0.0 {
        return Vector3::zeros();
    }
    rotation_body_from_level(m.att.x, m.att.y, m.att.z) * wave_following_accel(m, following, g)
}

/// Errors of the inertial unit.
#[derive(Clone, Debug)]
pub struct ImuErrors {
    pub gyro_bias_rps: Vector3<f64>,
    /// Per-sample white gyro noise σ, rad/s.
    pub gyro_noise_std_rps: f64,
    pub accel_bias_mps2: Vector3<f64>,
    /// Per-sample white accelerometer noise σ, m/s².
    pub accel_noise_std_mps2: f64,
    /// Latitude for the Earth rate the gyro senses, deg (None: no Earth rate).
    pub latitude_deg: Option<f64>,
    /// Rotation from IMU axes to body axes (body = R · imu).
    pub mount: Matrix3<f64>,
}

/// One IMU sample in the IMU's own axes: gyro rad/s, accel in g. `drift_rps` is the bias's
/// wander at this instant, added to `e.gyro_bias_rps`.
pub fn imu_sample(
    m: &MotionState,
    f_body: &Vector3<f64>,
    e: &ImuErrors,
    drift_rps: &Vector3<f64>,
    rng: &mut Rng,
) -> ([f32; 3], [f32; 3]) {
    let earth = e
        .latitude_deg
        .map(|lat| earth_rate_body(lat, &m.att))
        .unwrap_or_else(Vector3::zeros);
    let to_imu = e.mount.transpose();
    let gyro = to_imu * (m.omega + earth)
        + (e.gyro_bias_rps + drift_rps)
        + noise3(rng, e.gyro_noise_std_rps);
    let accel = (to_imu * f_body + e.accel_bias_mps2 + noise3(rng, e.accel_noise_std_mps2))
        / STANDARD_GRAVITY;
    (
        [gyro.x as f32, gyro.y as f32, gyro.z as f32],
        [accel.x as f32, accel.y as f32, accel.z as f32],
    )
}

fn noise3(rng: &mut Rng, std: f64) -> Vector3<f64> {
    Vector3::new(rng.normal() * std, rng.normal() * std, rng.normal() * std)
}

/// Errors of the magnetic compass.
#[derive(Clone, Copy, Debug)]
pub struct CompassErrors {
    /// Local magnetic variation, deg (E positive): reported in the HDG sentence.
    pub variation_deg: f64,
    /// Amplitude of the heading-dependent deviation the compass reports (deg): d sin ψ + d/2 cos 2ψ.
    pub deviation_amp_deg: f64,
    /// Amplitude of the residual deviation the compass does not know about (deg, sin(ψ + 1)).
    pub residual_amp_deg: f64,
    /// Unreported deviation curve (A, B, C), deg: A + B sin ψ + C cos ψ.
    pub uncompensated_deg: [f64; 3],
    pub noise_std_deg: f64,
}

/// The unreported deviation A + B sin ψ + C cos ψ at true heading `heading_deg`, deg.
pub fn deviation_curve_deg(abc: &[f64; 3], heading_deg: f64) -> f64 {
    let (s, c) = heading_deg.to_radians().sin_cos();
    abc[0] + abc[1] * s + abc[2] * c
}

/// What the compass reports for a true heading: (magnetic reading, deviation field) in deg.
/// The reading is off by the residual, the unreported curve and the noise.
pub fn compass_reading(true_heading_deg: f64, e: &CompassErrors, rng: &mut Rng) -> (f64, f64) {
    let psi = true_heading_deg.to_radians();
    let deviation = e.deviation_amp_deg * (psi.sin() + 0.5 * (2.0 * psi).cos());
    let residual = e.residual_amp_deg * (psi + 1.0).sin();
    // Exactly zero by default, so the default trial's readings are unchanged.
    let unreported = deviation_curve_deg(&e.uncompensated_deg, true_heading_deg);
    let magnetic = true_heading_deg - e.variation_deg - deviation
        + residual
        + unreported
        + rng.normal() * e.noise_std_deg;
    (magnetic.rem_euclid(360.0), deviation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_rest_reads_minus_one_g() {
        let m = MotionState {
            att: Vector3::zeros(),
            att_rate: Vector3::zeros(),
            omega: Vector3::zeros(),
            course_rad: 0.0,
            course_rate_rps: 0.0,
            heave_accel_mps2: 0.0,
            heave_m: 0.0,
            heave_velocity_mps: 0.0,
            roll_integral: 0.0,
            pitch_integral: 0.0,
        };
        let f = specific_force(
            &m,
            &Vector3::zeros(),
            &Vector3::new(0.5, 0.0, -0.3),
            1.5,
            9.8,
        );
        assert!((f - Vector3::new(0.0, 0.0, -9.8)).norm() < 1e-12);
    }

    #[test]
    fn starboard_turn_pushes_to_starboard_and_lever_arm_adds_tangential() {
        let m = MotionState {
            att: Vector3::new(0.0, 0.0, 0.3),
            att_rate: Vector3::zeros(),
            omega: Vector3::zeros(),
            course_rad: 0.3,
            course_rate_rps: 0.1,
            heave_accel_mps2: 0.0,
            heave_m: 0.0,
            heave_velocity_mps: 0.0,
            roll_integral: 0.0,
            pitch_integral: 0.0,
        };
        let f = specific_force(&m, &Vector3::zeros(), &Vector3::zeros(), 2.0, 9.8);
        assert!((f.y - 0.2).abs() < 1e-12, "{f}");
        // Roll acceleration about x with the IMU 0.3 m above the axis: +y tangential.
        let still = MotionState {
            course_rate_rps: 0.0,
            ..m
        };
        let f = specific_force(
            &still,
            &Vector3::new(2.0, 0.0, 0.0),
            &Vector3::new(0.0, 0.0, -0.3),
            0.0,
            9.8,
        );
        assert!((f.y - 0.6).abs() < 1e-12, "{f}");
    }

    /// Linear wave theory's orbit: a raft riding the slope sees the apparent vertical tilted
    /// by what is left beyond first order (under a tenth of the slope at these 9-17°), and a
    /// hull following half of it sees half the roll.
    #[test]
    fn a_raft_riding_the_slope_sees_almost_no_tilt() {
        let g = 9.8;
        for (roll, pitch, yaw) in [(0.3, 0.0, 0.0), (0.0, -0.2, 1.0), (0.25, 0.15, -2.0)] {
            let m = MotionState {
                att: Vector3::new(roll, pitch, yaw),
                att_rate: Vector3::zeros(),
                omega: Vector3::zeros(),
                course_rad: yaw,
                course_rate_rps: 0.0,
                heave_accel_mps2: 0.0,
                heave_m: 0.0,
                heave_velocity_mps: 0.0,
                roll_integral: 0.0,
                pitch_integral: 0.0,
            };
            let f = specific_force(&m, &Vector3::zeros(), &Vector3::zeros(), 0.0, g)
                + wave_following_force(&m, 1.0, g);
            let (r, p) = crate::filter::init::tilt_from_accel(&f);
            assert!(
                r.abs() < 0.1 * roll.abs() + 1e-9 && p.abs() < 0.1 * pitch.abs() + 1e-9,
                "{roll} {pitch}: {r} {p}"
            );
            let half = specific_force(&m, &Vector3::zeros(), &Vector3::zeros(), 0.0, g)
                + wave_following_force(&m, 0.5, g);
            let (r, _) = crate::filter::init::tilt_from_accel(&half);
            assert!(
                (r - 0.5 * roll).abs() < 0.1 * roll.abs() + 1e-9,
                "{roll}: {r}"
            );
        }
    }

    #[test]
    fn compass_fields_restore_true_heading() {
        let e = CompassErrors {
            variation_deg: -7.1,
            deviation_amp_deg: 2.0,
            residual_amp_deg: 0.0,
            uncompensated_deg: [0.0; 3],
            noise_std_deg: 0.0,
        };
        let mut rng = Rng::new(1);
        for truth in [0.5, 90.0, 181.0, 359.0] {
            let (mag, dev) = compass_reading(truth, &e, &mut rng);
            let back = (mag + dev + e.variation_deg).rem_euclid(360.0);
            assert!((back - truth).abs() < 1e-9, "{truth} -> {back}");
        }
    }

    #[test]
    fn deviation_curve_is_a_plus_b_sin_plus_c_cos_and_offsets_the_reading() {
        let abc = [1.0, 2.0, -3.0];
        assert!((deviation_curve_deg(&abc, 0.0) - (1.0 - 3.0)).abs() < 1e-12);
        assert!((deviation_curve_deg(&abc, 90.0) - (1.0 + 2.0)).abs() < 1e-12);
        assert!((deviation_curve_deg(&abc, 180.0) - (1.0 + 3.0)).abs() < 1e-12);
        assert!((deviation_curve_deg(&abc, 270.0) - (1.0 - 2.0)).abs() < 1e-12);
        let plain = CompassErrors {
            variation_deg: -7.1,
            deviation_amp_deg: 2.0,
            residual_amp_deg: 0.2,
            uncompensated_deg: [0.0; 3],
            noise_std_deg: 0.0,
        };
        let curved = CompassErrors {
            uncompensated_deg: abc,
            ..plain
        };
        let mut rng = Rng::new(1);
        for truth in [10.0, 95.0, 200.0, 300.0] {
            let (a, da) = compass_reading(truth, &plain, &mut rng);
            let (b, db) = compass_reading(truth, &curved, &mut rng);
            // Not reported: the deviation field is unchanged, the reading moves by the curve.
            assert_eq!(da, db);
            let moved = (b - a + 540.0).rem_euclid(360.0) - 180.0;
            assert!(
                (moved - deviation_curve_deg(&abc, truth)).abs() < 1e-9,
                "{truth}"
            );
        }
    }
}
