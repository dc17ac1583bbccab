//! True motion of the sea trial: a survey track (straight legs joined by 180° turns that
//! alternate starboard and port, a lawn-mower pattern) with wave roll, pitch, yaw and heave
//! made of random-phase sinusoids, scaled to the source report's Table 1 (docs/source-report.md §3.3).
//!
//! Everything here is an analytic function of time, so truth is exact at any instant.

use nalgebra::Vector3;

use super::rng::Rng;

/// One sinusoid: amplitude (rad, or m/s² for heave), angular frequency (rad/s), phase (rad).
#[derive(Clone, Copy, Debug)]
pub struct Component {
    pub amp: f64,
    pub omega: f64,
    pub phase: f64,
}

/// A sum of sinusoids and its first two derivatives.
#[derive(Clone, Debug, Default)]
pub struct Spectrum(pub Vec<Component>);

impl Spectrum {
    /// `n` components with periods uniform in `period_s` and equal amplitudes, scaled so the
    /// derivative's RMS is `rate_rms` (the rate, when the spectrum is an angle).
    pub fn random(rng: &mut Rng, n: usize, period_s: (f64, f64), rate_rms: f64) -> Self {
        let mut comps: Vec<Component> = (0..n)
            .map(|_| Component {
                amp: 1.0,
                omega: std::f64::consts::TAU / rng.range(period_s.0, period_s.1),
                phase: rng.range(0.0, std::f64::consts::TAU),
            })
            .collect();
        // RMS of Σ a ω cos(·) with independent phases is sqrt(Σ (a ω)² / 2).
        let unit_rms = (comps.iter().map(|c| c.omega * c.omega).sum::<f64>() / 2.0).sqrt();
        if unit_rms > 0.0 {
            for c in &mut comps {
                c.amp = rate_rms / unit_rms;
            }
        }
        Self(comps)
    }

    /// Like `random`, but scaled so the value itself has RMS `rms` (used for heave acceleration).
    pub fn random_value(rng: &mut Rng, n: usize, period_s: (f64, f64), rms: f64) -> Self {
        let mut s = Self::random(rng, n, period_s, 1.0);
        let unit = (s.0.iter().map(|c| c.amp * c.amp).sum::<f64>() / 2.0).sqrt();
        if unit > 0.0 {
            for c in &mut s.0 {
                c.amp *= rms / unit;
            }
        }
        s
    }

    /// Rescales the amplitudes so that over [0, `duration_s`] the value (`derivative` false)
    /// or its rate (`derivative` true) has RMS exactly `rms`: with few components of close
    /// periods, the beats do not average out over a short trial. Sampled at 20 points per
    /// shortest period.
    pub fn normalise_over(&mut self, duration_s: f64, rms: f64, derivative: bool) {
        let omega_max = self.0.iter().map(|c| c.omega).fold(0.0, f64::max);
        if omega_max <= 0.0 || duration_s <= 0.0 {
            return;
        }
        let dt = std::f64::consts::TAU / omega_max / 20.0;
        let n = ((duration_s / dt).ceil() as usize).max(1);
        let ms = (0..n)
            .map(|k| {
                let (x, v, _) = self.eval(k as f64 * duration_s / n as f64);
                if derivative { v * v } else { x * x }
            })
            .sum::<f64>()
            / n as f64;
        if ms > 0.0 {
            let scale = rms / ms.sqrt();
            for c in &mut self.0 {
                c.amp *= scale;
            }
        }
    }

    /// For a spectrum of down acceleration (m/s²): the zero-mean displacement up (m) and
    /// velocity up (m/s) whose second derivative it is.
    pub fn displacement_up(&self, t: f64) -> (f64, f64) {
        let (mut x, mut v) = (0.0, 0.0);
        for c in self.0.iter().filter(|c| c.omega > 0.0) {
            let (s, co) = (c.omega * t + c.phase).sin_cos();
            x += c.amp / (c.omega * c.omega) * s;
            v += c.amp / c.omega * co;
        }
        (x, v)
    }

    /// The zero-mean antiderivative at `t` (the integral whose derivative is the value).
    pub fn integral(&self, t: f64) -> f64 {
        self.0
            .iter()
            .filter(|c| c.omega > 0.0)
            .map(|c| -c.amp / c.omega * (c.omega * t + c.phase).cos())
            .sum()
    }

    /// Value, first and second derivative at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (mut x, mut v, mut a) = (0.0, 0.0, 0.0);
        for c in &self.0 {
            let (s, co) = (c.omega * t + c.phase).sin_cos();
            x += c.amp * s;
            v += c.amp * c.omega * co;
            a -= c.amp * c.omega * c.omega * s;
        }
        (x, v, a)
    }
}

/// The survey pattern: straight legs of `leg_s` joined by 180° turns of `turn_s`, with a
/// raised-cosine yaw rate so the yaw acceleration stays finite.
#[derive(Clone, Copy, Debug)]
pub struct SurveyTrack {
    pub initial_course_rad: f64,
    pub leg_s: f64,
    pub turn_s: f64,
}

impl SurveyTrack {
    /// Course (rad, unwrapped), its rate and acceleration at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        use std::f64::consts::{PI, TAU};
        let cycle = self.leg_s + self.turn_s;
        if cycle <= 0.0 || self.turn_s <= 0.0 {
            return (self.initial_course_rad, 0.0, 0.0);
        }
        let n = (t / cycle).floor();
        let tau = t - n * cycle;
        // Turns alternate +π, −π: after an odd number of whole cycles the boat has turned π.
        let completed = if (n as i64) % 2 == 1 { PI } else { 0.0 };
        let dir = if (n as i64) % 2 == 0 { 1.0 } else { -1.0 };
        if tau < self.leg_s {
            return (self.initial_course_rad + completed, 0.0, 0.0);
        }
        let u = (tau - self.leg_s) / self.turn_s;
        let angle = dir * PI * (u - (TAU * u).sin() / TAU);
        let rate = dir * PI / self.turn_s * (1.0 - (TAU * u).cos());
        let accel = dir * PI / (self.turn_s * self.turn_s) * TAU * (TAU * u).sin();
        (self.initial_course_rad + completed + angle, rate, accel)
    }
}

/// The complete true motion at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionState {
    /// Roll, pitch, yaw (rad), yaw unwrapped.
    pub att: Vector3<f64>,
    /// Euler angle rates (rad/s).
    pub att_rate: Vector3<f64>,
    /// Body angular rate ω (rad/s).
    pub omega: Vector3<f64>,
    /// Course over ground (rad) and its rate, for the centripetal acceleration.
    pub course_rad: f64,
    pub course_rate_rps: f64,
    /// Vertical (down) acceleration of the roll centre, m/s².
    pub heave_accel_mps2: f64,
    /// Heave of the roll centre (the reference point), m, **positive up**, and its rate, m/s:
    /// the double integral of `heave_accel_mps2` with zero mean.
    pub heave_m: f64,
    pub heave_velocity_mps: f64,
    /// The zero-mean antiderivatives of the wave roll and pitch, rad·s: a hull that follows
    /// the slope has an orbital velocity in proportion (`sensors::orbital_velocity`).
    pub roll_integral: f64,
    pub pitch_integral: f64,
}

/// The motion model: track plus waves.
#[derive(Clone, Debug)]
pub struct Motion {
    pub track: SurveyTrack,
    pub roll: Spectrum,
    pub pitch: Spectrum,
    pub yaw: Spectrum,
    pub heave: Spectrum,
}

impl Motion {
    pub fn state(&self, t: f64) -> MotionState {
        let (r, rd, _) = self.roll.eval(t);
        let (p, pd, _) = self.pitch.eval(t);
        let (yw, ywd, _) = self.yaw.eval(t);
        let (c, cd, _) = self.track.eval(t);
        let (h, _, _) = self.heave.eval(t);
        let (heave_m, heave_velocity_mps) = self.heave.displacement_up(t);
        let att = Vector3::new(r, p, c + yw);
        let att_rate = Vector3::new(rd, pd, cd + ywd);
        MotionState {
            att,
            att_rate,
            omega: body_rate(&att, &att_rate),
            course_rad: c,
            course_rate_rps: cd,
            heave_accel_mps2: h,
            heave_m,
            heave_velocity_mps,
            roll_integral: self.roll.integral(t),
            pitch_integral: self.pitch.integral(t),
        }
    }

    /// Body angular acceleration dω/dt by a central difference (exact to ~1e-8 rad/s²).
    pub fn angular_accel(&self, t: f64) -> Vector3<f64> {
        const H: f64 = 1e-4;
        (self.state(t + H).omega - self.state(t - H).omega) / (2.0 * H)
    }
}

/// ω = E⁻¹(φ, θ) (φ', θ', ψ')ᵀ, the inverse of the Euler-rate matrix (docs/model.md §3.1).
pub fn body_rate(att: &Vector3<f64>, rate: &Vector3<f64>) -> Vector3<f64> {
    let (sr, cr) = att.x.sin_cos();
    let (sp, cp) = att.y.sin_cos();
    Vector3::new(
        rate.x - sp * rate.z,
        cr * rate.y + sr * cp * rate.z,
        -sr * rate.y + cr * cp * rate.z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::model::{Trig, euler_rate_matrix};

    #[test]
    fn body_rate_inverts_euler_rate_matrix() {
        let att = Vector3::new(0.2, -0.15, 1.0);
        let w = Vector3::new(0.3, -0.4, 0.5);
        let rates = euler_rate_matrix(&Trig::new(att.x, att.y)) * w;
        assert!((body_rate(&att, &rates) - w).norm() < 1e-14);
    }

    #[test]
    fn track_turns_by_pi_alternately_and_rate_integrates_to_angle() {
        let track = SurveyTrack {
            initial_course_rad: 0.0,
            leg_s: 60.0,
            turn_s: 30.0,
        };
        use std::f64::consts::PI;
        assert!((track.eval(89.999).0 - PI).abs() < 1e-3);
        assert!((track.eval(150.0).0 - PI).abs() < 1e-12);
        assert!(track.eval(180.0).0.abs() < 1e-9);
        // Integrate the rate across a turn.
        let mut angle = 0.0;
        let dt = 1e-3;
        let mut t = 60.0;
        while t < 90.0 {
            angle += track.eval(t + dt / 2.0).1 * dt;
            t += dt;
        }
        assert!((angle - PI).abs() < 1e-5);
    }

    #[test]
    fn heave_up_is_the_double_integral_of_the_down_acceleration() {
        let mut rng = Rng::new(5);
        let s = Spectrum::random_value(&mut rng, 5, (4.0, 9.0), 0.3);
        let (t, h) = (37.0, 1e-3);
        let (x0, v0) = s.displacement_up(t);
        let (xp, vp) = s.displacement_up(t + h);
        let (xm, _) = s.displacement_up(t - h);
        // Up is minus down: d²(up)/dt² = −(down acceleration).
        let accel_down = s.eval(t).0;
        assert!(((xp - 2.0 * x0 + xm) / (h * h) + accel_down).abs() < 1e-5);
        assert!(((xp - xm) / (2.0 * h) - v0).abs() < 1e-7);
        assert!(((vp - v0) / h + accel_down).abs() < 1e-3);
    }

    #[test]
    fn spectrum_rate_rms_is_as_asked() {
        let mut rng = Rng::new(3);
        let s = Spectrum::random(&mut rng, 6, (0.8, 1.4), 0.3);
        let n = 200_000;
        let dt = 0.005;
        let ms: f64 = (0..n).map(|k| s.eval(k as f64 * dt).1.powi(2)).sum::<f64>() / n as f64;
        assert!((ms.sqrt() - 0.3).abs() < 0.03, "{}", ms.sqrt());
    }
}
