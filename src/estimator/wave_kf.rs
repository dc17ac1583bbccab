//! A Kalman filter of heave with a wave model (docs/model.md §15.2): heave is the output of a
//! narrow-band shaping filter driven by white noise, a resonance at the sea's frequency ω₀ and a
//! first-order roll-off, so that its second derivative, the vertical acceleration, is a linear
//! function of the state; the accelerometer's bias is a random walk. The filter then lets the
//! accelerometer's noise through only near the sea's band, where a double integrator with a
//! high-pass lets all of it through down to its corner. Runs on the vertical acceleration
//! averaged to `RATE_HZ`. Pure: no I/O, no clock.
//!
//! States s = (x, r₁, r₂, b): x' = −λx + r₁, r₁' = r₂, r₂' = −ω₀²r₁ − 2ζω₀r₂ + w, b' = w_b;
//! measured acceleration a = x'' + b + n = λ²x − λr₁ + r₂ + b + n, with λ = ω₀.

use nalgebra::{Matrix4, RowVector4, Vector4};

/// The rate the filter runs at, Hz.
pub const RATE_HZ: f64 = 50.0;
/// Damping of the model's resonance: its bandwidth, about ±ζ ω₀.
const ZETA: f64 = 0.1;
/// The model's sea is taken this many times stronger than measured: the filter then follows
/// the measured acceleration closer within the band, for more of the noise near it
/// (docs/model.md §15.2: 100 did better on the sweep than 10⁴).
const TRUST: f64 = 100.0;
/// The state's variances before any measurement.
const INITIAL_STD2: Vector4<f64> = Vector4::new(1.0, 1.0, 1.0, 1e-4);
/// The sea's acceleration variance assumed before the first is measured, (m/s²)².
const INITIAL_ACCEL_VAR: f64 = 1e-3;
/// Random walk of the accelerometer's vertical bias, (m/s²)²/s.
const BIAS_RW: f64 = 1e-6;
/// The model's acceleration variance per unit of noise intensity at ω₀ = 1 (∫|s²T|² dω/2π for
/// T = 1/((s + 1)(s² + 2ζs + 1))), computed at start-up.
fn unit_accel_variance() -> f64 {
    let mut total = 0.0;
    let mut w: f64 = 1e-3;
    while w < 1e3 {
        let dw = w * 1e-3;
        let s = nalgebra::Complex::new(0.0, w);
        let t = (s + 1.0) * (s * s + s * (2.0 * ZETA) + 1.0);
        total += ((s * s) / t).norm_sqr() * dw;
        w += dw;
    }
    total / std::f64::consts::TAU
}

#[derive(Clone, Debug)]
pub struct WaveKf {
    s: Vector4<f64>,
    p: Matrix4<f64>,
    phi: Matrix4<f64>,
    qd: Matrix4<f64>,
    h: RowVector4<f64>,
    /// The model's frequency now, rad/s.
    w0: f64,
    /// Measurement noise variance of one averaged acceleration, (m/s²)².
    r: f64,
    unit_var: f64,
    /// The latest step's prediction and the transition it used (for the delayed heave's
    /// smoother).
    prior_s: Vector4<f64>,
    prior_p: Matrix4<f64>,
    prior_phi: Matrix4<f64>,
    /// The averaging of the frames' accelerations to `RATE_HZ`.
    sum: f64,
    n: u32,
    elapsed: f64,
}

impl WaveKf {
    /// A filter at `w0` (rad/s) for an accelerometer of white noise `density` ((m/s²)/√Hz,
    /// one-sided).
    pub fn new(w0: f64, density: f64) -> Self {
        let mut k = Self {
            s: Vector4::zeros(),
            p: Matrix4::from_diagonal(&INITIAL_STD2),
            phi: Matrix4::identity(),
            qd: Matrix4::zeros(),
            h: RowVector4::zeros(),
            w0,
            // Averaged over 1/RATE_HZ: variance N² × RATE_HZ / 2.
            r: density * density * RATE_HZ / 2.0,
            unit_var: unit_accel_variance(),
            prior_s: Vector4::zeros(),
            prior_p: Matrix4::identity(),
            prior_phi: Matrix4::identity(),
            sum: 0.0,
            n: 0,
            elapsed: 0.0,
        };
        k.set_model(w0, INITIAL_ACCEL_VAR);
        k
    }

    /// Back to the state `new` starts from, at the model's present frequency (the noise
    /// figures kept).
    pub fn restart(&mut self) {
        self.s = Vector4::zeros();
        self.p = Matrix4::from_diagonal(&INITIAL_STD2);
        (self.sum, self.n, self.elapsed) = (0.0, 0, 0.0);
        self.set_model(self.w0, INITIAL_ACCEL_VAR);
    }

    /// Sets the model's frequency and the sea's acceleration variance (m/s²)²: the noise
    /// intensity that gives the model that variance.
    pub fn set_model(&mut self, w0: f64, accel_var: f64) {
        self.w0 = w0;
        let lambda = w0;
        let q = accel_var.max(1e-10) * w0 / self.unit_var * TRUST;
        let a = Matrix4::new(
            -lambda,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            -w0 * w0,
            -2.0 * ZETA * w0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        );
        let dt = 1.0 / RATE_HZ;
        // exp(A dt) by its series (‖A dt‖ < 0.2 for periods above 1 s).
        let ad = a * dt;
        let mut term = Matrix4::identity();
        let mut phi = Matrix4::identity();
        for k in 1..12 {
            term = term * ad / k as f64;
            phi += term;
        }
        self.phi = phi;
        let qc = Matrix4::from_diagonal(&Vector4::new(0.0, 0.0, q, BIAS_RW));
        self.qd = (qc + phi * qc * phi.transpose()) * (dt / 2.0);
        self.h = RowVector4::new(lambda * lambda, -lambda, 1.0, 1.0);
    }

    pub fn w0(&self) -> f64 {
        self.w0
    }

    /// The measured vertical acceleration's variance the model allows for noise, (m/s²)².
    pub fn noise_variance(&self) -> f64 {
        self.r
    }

    /// One frame's vertical acceleration `a_up` over `dt`; true when a filter step ran.
    pub fn push(&mut self, a_up: f64, dt: f64) -> bool {
        self.sum += a_up;
        self.n += 1;
        self.elapsed += dt;
        if self.elapsed < 1.0 / RATE_HZ {
            return false;
        }
        let a = self.sum / f64::from(self.n);
        self.sum = 0.0;
        self.n = 0;
        self.elapsed -= 1.0 / RATE_HZ;
        self.s = self.phi * self.s;
        self.p = self.phi * self.p * self.phi.transpose() + self.qd;
        (self.prior_s, self.prior_p, self.prior_phi) = (self.s, self.p, self.phi);
        let ph = self.p * self.h.transpose();
        let innovation_var = (self.h * ph)[0] + self.r;
        let k = ph / innovation_var;
        let y = a - (self.h * self.s)[0];
        self.s += k * y;
        self.p -= k * ph.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        true
    }

    /// The latest step's transition, predicted state and covariance.
    pub fn prior(&self) -> (&Matrix4<f64>, &Vector4<f64>, &Matrix4<f64>) {
        (&self.prior_phi, &self.prior_s, &self.prior_p)
    }

    /// The state (x, r₁, r₂, b) and its covariance after the latest step.
    pub fn posterior(&self) -> (&Vector4<f64>, &Matrix4<f64>) {
        (&self.s, &self.p)
    }

    /// Heave, m (positive up), and its velocity, m/s.
    pub fn heave(&self) -> (f64, f64) {
        (self.s[0], -self.w0 * self.s[0] + self.s[1])
    }
}
