//! Heave and the sea's periods (docs/model.md §15): the vertical motion of the reference point
//! (the roll/pitch centre, where the lever arm starts) and of up to four output points,
//! **positive up**, with its velocity; the dominant heave, roll and pitch periods; the roll's
//! heel and amplitudes to port and starboard; the significant heave.
//!
//! The vertical acceleration (the specific force at the reference point, turned to the level
//! frame by the filter's roll and pitch, plus gravity) goes through one of two filters. The
//! default is the wave model of `wave_kf.rs`, tuned once a second to the sea's period (of the
//! vertical velocity) and strength. The other integrates twice through a sixth-order
//! complementary high-pass: displacement out = (D(s) − a₂s² − a₁s − a₀)/D(s) × displacement in,
//! with D a Butterworth polynomial of corner ω_c. A constant accelerometer bias then leaves no
//! offset, and at a wave of ω ≫ ω_c the error is a gain of a₂ (ω_c/ω)⁴ (7.5 (ω_c/ω)⁴), not a
//! phase lead; its corner follows the heave's own period (`corner_factor` periods, within
//! [`corner_min_s`, `corner_max_s`]). Pure: no I/O, no clock.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::wave_kf::WaveKf;
use super::wave_smoother::FixedLagSmoother;

/// At most this many output points.
pub const MAX_POINTS: usize = 4;
/// Fewest whole cycles for a period.
const MIN_CYCLES: usize = 3;
/// The corner moves towards its target with this time constant, s.
const CORNER_TAU_S: f64 = 60.0;

/// Settings (`[estimator.heave]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeaveConfig {
    /// Compute heave and the periods at all (and publish them on `{prefix}/motion`). On by
    /// default: where it cannot vouch for its heave (settling, a sea it cannot follow) its
    /// status says so and no output carries it (docs/model.md §15.3).
    pub enabled: bool,
    /// The real-time filter: `wave_model` (a Kalman filter with a narrow-band sea,
    /// `wave_kf.rs`) or `complementary` (a double integrator with a sixth-order high-pass).
    pub filter: HeaveMethod,
    /// The accelerometer's white noise, µg/√Hz (the wave model's measurement noise).
    pub accel_noise_ug_rt_hz: f64,
    /// The complementary filter's corner period, in heave periods: larger is truer to long waves, noisier.
    pub corner_factor: f64,
    /// Bounds of the corner period, s (with no period yet: `corner_max_s`; each start begins at
    /// `corner_min_s`, which forgets the start's unknown velocity soonest).
    pub corner_min_s: f64,
    pub corner_max_s: f64,
    /// Window of the periods, the heel, the roll amplitudes and the significant heave, s.
    pub window_s: f64,
    /// Output points (e.g. the transducer head) from the reference point, body axes
    /// (x forward, y starboard, z down), m; at most four.
    pub points_m: Vec<[f64; 3]>,
    /// Delayed heave: the smoothed heave this long behind each frame, s (0: off; with the
    /// wave model only).
    pub delayed_s: f64,
}

impl Default for HeaveConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            filter: HeaveMethod::WaveModel,
            accel_noise_ug_rt_hz: 150.0,
            corner_factor: 4.5,
            corner_min_s: 10.0,
            corner_max_s: 100.0,
            window_s: 300.0,
            points_m: Vec::new(),
            delayed_s: 90.0,
        }
    }
}

/// Which real-time heave filter runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeaveMethod {
    #[default]
    WaveModel,
    Complementary,
}

/// Why a heave configuration cannot be used: the key and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("heave.{key} = {value}: {rule}")]
pub struct HeaveConfigError {
    pub key: &'static str,
    pub value: String,
    pub rule: &'static str,
}

impl HeaveConfig {
    /// `accel_noise_ug_rt_hz` in (m/s²)/√Hz.
    pub fn accel_noise_density(&self) -> f64 {
        self.accel_noise_ug_rt_hz * 1e-6 * crate::filter::model::STANDARD_GRAVITY
    }

    pub fn validate(&self) -> Result<(), HeaveConfigError> {
        let err = |key, value: String, rule| Err(HeaveConfigError { key, value, rule });
        let ranged = [
            (
                "corner_factor",
                self.corner_factor,
                3.0,
                50.0,
                "must be in [3, 50]",
            ),
            (
                "corner_min_s",
                self.corner_min_s,
                5.0,
                1000.0,
                "must be in [5, 1000] s",
            ),
            (
                "corner_max_s",
                self.corner_max_s,
                5.0,
                1000.0,
                "must be in [5, 1000] s",
            ),
            (
                "window_s",
                self.window_s,
                30.0,
                7200.0,
                "must be in [30, 7200] s",
            ),
            (
                "accel_noise_ug_rt_hz",
                self.accel_noise_ug_rt_hz,
                0.1,
                100_000.0,
                "must be in [0.1, 100000] µg/√Hz",
            ),
        ];
        for (key, v, lo, hi, rule) in ranged {
            if !(lo..=hi).contains(&v) {
                return err(key, v.to_string(), rule);
            }
        }
        let min_delay = super::wave_smoother::BATCH_S * 2.0;
        if self.delayed_s != 0.0 && !(min_delay..=600.0).contains(&self.delayed_s) {
            return err(
                "delayed_s",
                self.delayed_s.to_string(),
                "must be 0 (off) or in [20, 600] s",
            );
        }
        if self.corner_max_s < self.corner_min_s {
            return err(
                "corner_max_s",
                self.corner_max_s.to_string(),
                "must be at least corner_min_s",
            );
        }
        if self.points_m.len() > MAX_POINTS {
            return err(
                "points_m",
                format!("{} points", self.points_m.len()),
                "at most 4 points",
            );
        }
        if self
            .points_m
            .iter()
            .any(|p| p.iter().any(|c| !c.is_finite() || c.abs() > 200.0))
        {
            return err(
                "points_m",
                format!("{:?}", self.points_m),
                "each coordinate finite, within ±200 m",
            );
        }
        Ok(())
    }
}

/// How far the heave can be trusted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionStatus {
    /// The filter is settling (just started, restarted, or the corner still moving in): the
    /// heave may carry the start's transient.
    Settling,
    /// Settled, on an attitude the filter vouches for.
    Valid,
    /// The attitude it rests on is not trusted (re-initialising, degraded): heave not vouched.
    Invalid,
}

impl MotionStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Settling => "settling",
            Self::Valid => "valid",
            Self::Invalid => "invalid",
        }
    }
}

/// The filter's order: the error at a wave of ω ≫ ω_c is a gain of a₂ (ω_c/ω)⁴ (7.5 (ω_c/ω)⁴).
const ORDER: usize = 6;
/// Butterworth D(s) = s⁶ + Σ BW[k] s^k for ω_c = 1, k = 0..5.
const BW: [f64; ORDER] = [
    1.0,
    3.863_703_305_156_273,
    7.464_101_615_137_754,
    9.141_620_172_685_64,
    7.464_101_615_137_754,
    3.863_703_305_156_273,
];

/// The heave filter: displacement = G(s) × acceleration, G = (D(s) − a₂s² − a₁s − a₀)/(s² D(s)),
/// in companion form (x₁ = A/D, x_{k+1} = s x_k).
#[derive(Clone, Copy, Debug, Default)]
struct HeaveFilter {
    x: [f64; ORDER],
}

impl HeaveFilter {
    /// a_k for corner ω_c: the ω_c = 1 coefficients times ω_c^(n−k).
    fn coefficients(wc: f64) -> [f64; ORDER] {
        std::array::from_fn(|k| BW[k] * wc.powi((ORDER - k) as i32))
    }

    /// One step of the vertical acceleration `a_up` (m/s²) over `dt`, with the corner's
    /// `coefficients`.
    #[inline]
    fn step(&mut self, a_up: f64, dt: f64, coef: &[f64; ORDER]) {
        let x = &mut self.x;
        let top = a_up - (0..ORDER).map(|k| coef[k] * x[k]).sum::<f64>();
        // Semi-implicit: the highest state first, each lower one from the updated next.
        x[ORDER - 1] += top * dt;
        for k in (0..ORDER - 1).rev() {
            x[k] += x[k + 1] * dt;
        }
    }

    /// N(s) = s^(n−2) + Σ_{k≥3} a_k ω_c^(n−k) s^(k−2): the displacement Σ N_k x_{k+1}.
    fn output(&self, coef: &[f64; ORDER], shift: usize) -> f64 {
        let x = &self.x;
        let mut z = x[ORDER - 2 + shift];
        for k in 3..ORDER {
            z += coef[k] * x[k - 2 + shift];
        }
        z
    }

    /// Displacement, m.
    fn z(&self, coef: &[f64; ORDER]) -> f64 {
        self.output(coef, 0)
    }

    /// Its rate, m/s.
    fn v(&self, coef: &[f64; ORDER]) -> f64 {
        self.output(coef, 1)
    }
}

/// Zero up-crossings with hysteresis: the mean and median period over a window, and each
/// cycle's extremes.
#[derive(Clone, Debug, Default)]
struct Crossings {
    /// Mean square of the signal (an exponential window), for the hysteresis.
    ms: f64,
    armed: bool,
    last_up_s: Option<f64>,
    /// (time of the crossing that ended it, period, max, min) of each whole cycle.
    cycles: VecDeque<(f64, f64, f64, f64)>,
    max: f64,
    min: f64,
}

impl Crossings {
    fn push(&mut self, t: f64, x: f64, dt: f64, window_s: f64) {
        let k = dt / (window_s / 4.0);
        self.ms += k * (x * x - self.ms);
        let h = 0.2 * self.ms.sqrt();
        self.max = self.max.max(x);
        self.min = self.min.min(x);
        if x < -h {
            self.armed = true;
        } else if self.armed && x > h {
            if let Some(t0) = self.last_up_s {
                self.cycles.push_back((t, t - t0, self.max, self.min));
            }
            self.last_up_s = Some(t);
            self.armed = false;
            self.max = x;
            self.min = x;
        }
        while self.cycles.front().is_some_and(|c| t - c.0 > window_s) {
            self.cycles.pop_front();
        }
    }

    fn whole(&self) -> Option<&VecDeque<(f64, f64, f64, f64)>> {
        (self.cycles.len() >= MIN_CYCLES).then_some(&self.cycles)
    }

    /// Mean zero up-crossing period, s.
    fn period_s(&self) -> Option<f64> {
        let c = self.whole()?;
        Some(c.iter().map(|c| c.1).sum::<f64>() / c.len() as f64)
    }

    /// Median zero up-crossing period, s: a cycle lost under the hysteresis (two counted as
    /// one) moves it less than the mean.
    fn median_period_s(&self) -> Option<f64> {
        let c = self.whole()?;
        let mut p: Vec<f64> = c.iter().map(|c| c.1).collect();
        p.sort_by(f64::total_cmp);
        let n = p.len();
        Some(if n % 2 == 1 {
            p[n / 2]
        } else {
            0.5 * (p[n / 2 - 1] + p[n / 2])
        })
    }

    /// Mean of each cycle's maximum and of each cycle's minimum.
    fn extremes(&self) -> Option<(f64, f64)> {
        let c = self.whole()?;
        let n = c.len() as f64;
        Some((
            c.iter().map(|c| c.2).sum::<f64>() / n,
            c.iter().map(|c| c.3).sum::<f64>() / n,
        ))
    }
}

/// The band of heave periods the output is claimed for, s: outside it the status is not
/// `valid` (docs/model.md §15.2).
pub const PERIOD_BAND_S: (f64, f64) = (2.0, 25.0);
/// The wave model starts at this frequency (an 8 s sea), rad/s.
const INITIAL_W0: f64 = std::f64::consts::TAU / 8.0;
/// Share of the way the model's frequency moves to the measured one each second.
const SEA_TRACK_GAIN: f64 = 1.0 / 30.0;

/// Time constant of the leaky integral that gives the sea's velocity, s.
const VELOCITY_TAU_S: f64 = 30.0;
/// The velocity is taken about its mean over this many model periods, s.
const VELOCITY_HP_PERIODS: f64 = 1.5;
/// Low-pass of that velocity before its crossings are counted (noise and roll residues), s.
const VELOCITY_LP_TAU_S: f64 = 0.3;
/// The velocity's zero crossings are counted from this long after a (re)start: before, the
/// leaky integral still carries the start's transient (the acceleration's mean not yet known),
/// a slow swing that hides the waves' crossings and, counted, gave a period 40 % long that the
/// filter then settled on, s (three time constants: 5 % of the transient left).
const VELOCITY_WARMUP_S: f64 = 3.0 * VELOCITY_TAU_S;
/// How long the model must have been on the sea's period before the heave is called valid,
/// in model periods, and at least, s: the resonance (ζ = 0.1) decays by e in 1.6 periods, so
/// five is three time constants.
const AGREE_HOLD_PERIODS: f64 = 5.0;
const AGREE_HOLD_MIN_S: f64 = 30.0;
/// The sea's vertical acceleration variance must be this many times what the tilt's σ leaves
/// in the vertical before its period is claimed.
const PERIOD_CLEARANCE: f64 = 4.0;
/// The band of the sea's variance, in model frequencies.
const SEA_BAND: f64 = 3.0;

/// The sea as the vertical acceleration shows it, at the wave filter's rate: the median period
/// of its vertical velocity (a leaky integral of the acceleration about its mean, which weights
/// the sea by 1/ω: the roll's and pitch's residues, at their shorter periods, count for less
/// than in the acceleration, and the noise integrated once for less than in the displacement),
/// and the acceleration's variance below a few model frequencies, the noise taken out.
#[derive(Clone, Debug, Default)]
struct SeaWatch {
    mean: f64,
    velocity: f64,
    velocity_mean: f64,
    velocity_lp: f64,
    crossings: Crossings,
    band: [f64; 2],
    var: f64,
    steps: u32,
}

impl SeaWatch {
    /// One step `since` s after the start; once a second, the sea's frequency (rad/s) and
    /// acceleration variance ((m/s²)²) for a model at `w0` and an accelerometer of noise
    /// density² `density2`, once the period is known.
    fn step(
        &mut self,
        since: f64,
        a: f64,
        window_s: f64,
        w0: f64,
        density2: f64,
    ) -> Option<(f64, f64)> {
        let dt = 1.0 / super::wave_kf::RATE_HZ;
        let k = (dt / window_s.min(since + dt)).min(1.0);
        self.mean += k * (a - self.mean);
        let d = a - self.mean;
        self.velocity += (d - self.velocity / VELOCITY_TAU_S) * dt;
        // About its recent mean, over a couple of model periods (at most the integral's own
        // time constant): what wanders slower than the sea (a residue of the accelerometer's
        // bias, integrated) shifts the velocity off zero and hides crossings of a moderate sea.
        let hp_tau = (VELOCITY_HP_PERIODS * std::f64::consts::TAU / w0).min(VELOCITY_TAU_S);
        let kv = (dt / hp_tau.min(since + dt)).min(1.0);
        self.velocity_mean += kv * (self.velocity - self.velocity_mean);
        let kl = (dt / VELOCITY_LP_TAU_S).min(1.0);
        self.velocity_lp += kl * (self.velocity - self.velocity_mean - self.velocity_lp);
        if since >= VELOCITY_WARMUP_S {
            self.crossings.push(since, self.velocity_lp, dt, window_s);
        }
        let kb = (dt * SEA_BAND * w0).min(1.0);
        self.band[0] += kb * (d - self.band[0]);
        self.band[1] += kb * (self.band[0] - self.band[1]);
        self.var += k * (self.band[1] * self.band[1] - self.var);
        self.steps += 1;
        if self.steps % super::wave_kf::RATE_HZ as u32 != 0 {
            return None;
        }
        let p = self.crossings.median_period_s()?;
        // Two first-order stages at ω_b pass white noise of density N as N² ω_b / 8, and the
        // sea at ω₀ as 1/(1 + (ω₀/ω_b)²)².
        let wb = SEA_BAND * w0;
        let noise = density2 * wb / 8.0;
        let pass = (1.0 + 1.0 / (SEA_BAND * SEA_BAND)).powi(2);
        Some((std::f64::consts::TAU / p, (self.var - noise) * pass))
    }

    fn period_s(&self) -> Option<f64> {
        self.crossings.median_period_s()
    }
}

/// The motion output of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionEstimate {
    /// Heave of the reference point, m, positive up, and its velocity, m/s.
    pub heave_m: f64,
    pub heave_velocity_mps: f64,
    /// Heave of each configured output point, m, positive up.
    pub points_heave_m: Vec<f64>,
    /// The smoothed heave `delayed_s` behind this frame, m, positive up (None: delayed heave
    /// off, not yet ready, or the real-time heave was not valid then).
    pub delayed_heave_m: Option<f64>,
    /// How far behind it is, s (0: delayed heave off, or not with this filter).
    pub delay_s: f64,
    /// Zero up-crossing periods over the window, s (None: fewer than three cycles). The heave
    /// period is the median one of the sea's vertical velocity (None too for a sea too faint to
    /// claim one); the roll and pitch periods are the mean ones of those angles.
    pub heave_period_s: Option<f64>,
    pub roll_period_s: Option<f64>,
    pub pitch_period_s: Option<f64>,
    /// 4 × the heave's standard deviation over the window, m.
    pub significant_heave_m: f64,
    /// Mean roll over the window, deg (starboard down positive).
    pub heel_deg: f64,
    /// Mean of each roll cycle's greatest roll to port / to starboard, from upright, deg (as
    /// IEC 61162-1 HRM carries them; positive numbers).
    pub roll_amplitude_port_deg: Option<f64>,
    pub roll_amplitude_starboard_deg: Option<f64>,
    /// The period the filter is tuned to, s: the complementary filter's corner, or the wave
    /// model's resonance.
    pub filter_period_s: f64,
    pub status: MotionStatus,
}

/// Heave, periods and amplitudes, fed once per IMU frame.
#[derive(Clone, Debug)]
pub struct HeaveTracker {
    cfg: HeaveConfig,
    filter: HeaveFilter,
    /// The wave-model filter and what tunes it (`filter = "wave_model"`).
    kf: WaveKf,
    /// Its delayed heave (`delayed_s` > 0).
    smoother: Option<FixedLagSmoother>,
    sea: SeaWatch,
    /// The corner now, rad/s.
    wc: f64,
    /// Time of the last (re)start, s.
    started_s: Option<f64>,
    heave: Crossings,
    roll: Crossings,
    pitch: Crossings,
    heave_ms: f64,
    /// When the filter first settled since the last (re)start, s.
    settled_s: Option<f64>,
    /// Since when the wave model has been on the sea's period, s (None: it is not).
    agree_since_s: Option<f64>,
    /// The sea's vertical acceleration variance in its band, as last measured, (m/s²)² (NaN
    /// before), and the σ of the tilt under it, rad: what the period is judged by.
    sea_var: f64,
    tilt_std_rad: f64,
    heel_rad: f64,
    pitch_mean_rad: f64,
    last: Option<MotionEstimate>,
}

impl HeaveTracker {
    pub fn new(cfg: HeaveConfig) -> Self {
        // The start's unknown velocity is a ramp to the double integrator: the shortest corner
        // forgets it soonest, and the corner then moves out to the one the period asks for.
        let wc = std::f64::consts::TAU / cfg.corner_min_s;
        Self {
            kf: WaveKf::new(INITIAL_W0, cfg.accel_noise_density()),
            smoother: (cfg.delayed_s > 0.0 && cfg.filter == HeaveMethod::WaveModel)
                .then(|| FixedLagSmoother::new(cfg.delayed_s)),
            sea: SeaWatch::default(),
            cfg,
            filter: HeaveFilter::default(),
            wc,
            started_s: None,
            heave: Crossings::default(),
            roll: Crossings::default(),
            pitch: Crossings::default(),
            heave_ms: 0.0,
            settled_s: None,
            agree_since_s: None,
            sea_var: f64::NAN,
            tilt_std_rad: 0.0,
            heel_rad: 0.0,
            pitch_mean_rad: 0.0,
            last: None,
        }
    }

    /// Starts again from rest (the attitude was re-initialised, or time jumped): the periods
    /// and the corner found so far are kept.
    pub fn restart(&mut self) {
        self.filter = HeaveFilter::default();
        self.kf.restart();
        if let Some(sm) = self.smoother.as_mut() {
            sm.clear();
        }
        self.sea = SeaWatch::default();
        self.wc = std::f64::consts::TAU / self.cfg.corner_min_s;
        self.started_s = None;
        self.settled_s = None;
        self.agree_since_s = None;
        self.sea_var = f64::NAN;
        self.heave_ms = 0.0;
        self.last = None;
    }

    /// The σ of the filter's roll and pitch (root sum square), rad, for the frames that follow:
    /// g × this is the vertical acceleration a tilt error leaves, at the roll's and pitch's
    /// periods, which a sea must stand well clear of for its period to be claimed.
    pub fn set_tilt_std(&mut self, rad: f64) {
        self.tilt_std_rad = if rad.is_finite() {
            rad.max(0.0)
        } else {
            f64::INFINITY
        };
    }

    /// One frame at IMU time `t` (s) over `dt`: the specific force at the reference point in
    /// body axes `f` (m/s²), the filter's roll and pitch (rad), gravity `g`, and whether the
    /// attitude is trusted.
    pub fn push(
        &mut self,
        t: f64,
        dt: f64,
        f: &[f64; 3],
        [roll, pitch]: [f64; 2],
        g: f64,
        trusted: bool,
    ) {
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        // Down component of the specific force in the level frame; a_down = f_down + g.
        let f_down = -sp * f[0] + sr * cp * f[1] + cr * cp * f[2];
        let a_up = -(f_down + g);
        if !a_up.is_finite() || dt.is_nan() || dt <= 0.0 {
            return;
        }
        let started = *self.started_s.get_or_insert(t);
        let w = self.cfg.window_s;
        // Whether the wave model ran a step this frame.
        let mut stepped = false;
        let (z, v, filter_period_s, settled, period) = match self.cfg.filter {
            HeaveMethod::Complementary => {
                let coef = HeaveFilter::coefficients(self.wc);
                self.filter.step(a_up, dt, &coef);
                let z = self.filter.z(&coef);
                self.heave.push(t, z, dt, w);
                let period = self.heave.period_s();
                let target = period.map_or(self.cfg.corner_max_s, |p| {
                    (self.cfg.corner_factor * p).clamp(self.cfg.corner_min_s, self.cfg.corner_max_s)
                });
                let target_wc = std::f64::consts::TAU / target;
                self.wc += (target_wc - self.wc) * (dt / CORNER_TAU_S).min(1.0);
                let corner_s = std::f64::consts::TAU / self.wc;
                // A sixth-order Butterworth settles in about 1.5 corner periods.
                let settled =
                    t - started >= 1.5 * corner_s && (self.wc / target_wc - 1.0).abs() < 0.1;
                (z, self.filter.v(&coef), corner_s, settled, period)
            }
            HeaveMethod::WaveModel => {
                stepped = self.kf.push(a_up, dt);
                if stepped {
                    let density2 = self.kf.noise_variance() * 2.0 / super::wave_kf::RATE_HZ;
                    let sea = self.sea.step(t - started, a_up, w, self.kf.w0(), density2);
                    if let Some((w0, var)) = sea {
                        self.sea_var = var;
                        // The model stays in the band heave is claimed for.
                        let tau = std::f64::consts::TAU;
                        let w0 = w0.clamp(tau / PERIOD_BAND_S.1, tau / PERIOD_BAND_S.0);
                        let w0 = self.kf.w0() + (w0 - self.kf.w0()) * SEA_TRACK_GAIN;
                        self.kf.set_model(w0, var);
                    }
                }
                let (z, v) = self.kf.heave();
                let model_s = std::f64::consts::TAU / self.kf.w0();
                // Settled once the sea's period is in the band and the model on it.
                let in_band = |p: f64| (PERIOD_BAND_S.0..=PERIOD_BAND_S.1).contains(&p);
                let agrees = self
                    .sea
                    .period_s()
                    .is_some_and(|p| in_band(p) && (p / model_s - 1.0).abs() < 0.1);
                if !agrees {
                    self.agree_since_s = None;
                }
                let since = *self.agree_since_s.get_or_insert(t);
                // The first time since the start, held there while the model's own transient
                // dies out: after the model reached the sea, the heave was still 0.1-0.2 m off
                // for a minute. Later, the model moves only slowly, and a moment off the sea's
                // period (which wobbles in a faint sea) does not start the hold again.
                let hold = if self.settled_s.is_some() {
                    0.0
                } else {
                    (AGREE_HOLD_PERIODS * model_s).max(AGREE_HOLD_MIN_S)
                };
                let settled =
                    agrees && t - since >= hold && t - started >= (6.0 * model_s).max(60.0);
                // The period published is the velocity's: the output's own crossings follow the
                // model where the sea is faint. It is claimed only for a sea well clear of what
                // a tilt error leaves in the vertical (g σ_tilt, at the roll's periods), which
                // otherwise moved it 12-43 % (docs/model.md §15.2).
                let residue = (g * self.tilt_std_rad).powi(2);
                let claimable = self.sea_var >= PERIOD_CLEARANCE * residue;
                (
                    z,
                    v,
                    model_s,
                    settled,
                    self.sea.period_s().filter(|_| claimable),
                )
            }
        };
        // A running mean until the window is full, then an exponential one.
        let k = (dt / w.min(t - started + dt)).min(1.0);
        self.heel_rad += k * (roll - self.heel_rad);
        self.pitch_mean_rad += k * (pitch - self.pitch_mean_rad);
        self.roll.push(t, roll - self.heel_rad, dt, w);
        self.pitch.push(t, pitch - self.pitch_mean_rad, dt, w);
        // The significant heave counts from the settling's end: the start's transient is not sea.
        if settled && self.settled_s.is_none() {
            self.settled_s = Some(t);
        }
        if let Some(since) = self.settled_s {
            let k = (dt / w.min(t - since + dt)).min(1.0);
            self.heave_ms += k * (z * z - self.heave_ms);
        }
        let status = if !trusted {
            MotionStatus::Invalid
        } else if settled {
            MotionStatus::Valid
        } else {
            MotionStatus::Settling
        };
        let delayed_heave_m = match self.smoother.as_mut() {
            Some(sm) => {
                if stepped {
                    let (phi, x_prior, p_prior) = self.kf.prior();
                    sm.predicted(phi, x_prior, p_prior);
                    let (x, p) = self.kf.posterior();
                    sm.updated(t, x, p, status == MotionStatus::Valid);
                }
                sm.at(t - sm.delay_s())
            }
            None => None,
        };
        // A point p below the reference point: heave(p) = heave − ((R p)_down − p_down).
        let points_heave_m = self
            .cfg
            .points_m
            .iter()
            .map(|p| {
                let down = -sp * p[0] + sr * cp * p[1] + cr * cp * p[2];
                z - (down - p[2])
            })
            .collect();
        let roll_ext = self.roll.extremes();
        let heel = self.heel_rad;
        self.last = Some(MotionEstimate {
            heave_m: z,
            heave_velocity_mps: v,
            points_heave_m,
            delayed_heave_m,
            delay_s: self
                .smoother
                .as_ref()
                .map_or(0.0, FixedLagSmoother::delay_s),
            heave_period_s: period,
            roll_period_s: self.roll.period_s(),
            pitch_period_s: self.pitch.period_s(),
            significant_heave_m: 4.0 * self.heave_ms.sqrt(),
            heel_deg: heel.to_degrees(),
            roll_amplitude_port_deg: roll_ext.map(|(_, min)| (-(min + heel)).to_degrees()),
            roll_amplitude_starboard_deg: roll_ext.map(|(max, _)| (max + heel).to_degrees()),
            filter_period_s,
            status,
        });
    }

    /// The latest frame's output (None before the first frame or after a restart).
    pub fn estimate(&self) -> Option<&MotionEstimate> {
        self.last.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    const G: f64 = 9.80665;

    /// A 10 s oscillation whose every fourth cycle is too small to clear the hysteresis (one
    /// lost crossing: a cycle of 20 s in the place of two): the mean period is long by a
    /// third, the median one is the oscillation's.
    #[test]
    fn a_lost_crossing_moves_the_median_period_not_at_all() {
        let mut c = Crossings::default();
        let dt = 0.02;
        for i in 0..(400.0 / dt) as usize {
            let t = i as f64 * dt;
            let cycle = (t / 10.0) as usize;
            let amp = if cycle % 4 == 3 { 0.05 } else { 1.0 };
            c.push(t, amp * (TAU * t / 10.0).sin(), dt, 300.0);
        }
        let mean = c.period_s().unwrap();
        let median = c.median_period_s().unwrap();
        assert!((median - 10.0).abs() < 0.05, "median {median}");
        assert!(mean > 12.0, "mean {mean}: no crossing was lost");
    }

    /// A faint 8 s sea (0.05 m): its period is claimed when the tilt is known well, not
    /// when the filter's roll and pitch σ (0.07° together) leave as much in the vertical as
    /// the sea itself.
    #[test]
    fn a_sea_that_stands_no_clear_of_the_tilts_residue_has_no_period() {
        let w = TAU / 8.0;
        let period = |tilt_std_rad: f64| {
            let mut h = HeaveTracker::new(HeaveConfig {
                enabled: true,
                ..HeaveConfig::default()
            });
            h.set_tilt_std(tilt_std_rad);
            let dt = 1e-3;
            for i in 0..400_000 {
                let t = i as f64 * dt;
                let a_up = -0.025 * w * w * (w * t).sin();
                h.push(t, dt, &[0.0, 0.0, -a_up - G], [0.0, 0.0], G, true);
            }
            h.estimate().and_then(|m| m.heave_period_s)
        };
        let clear = period(0.0);
        assert!(
            clear.is_some_and(|p| (p / 8.0 - 1.0).abs() < 0.05),
            "{clear:?}"
        );
        assert_eq!(period(0.07f64.to_radians()), None);
        // A tilt σ that is not a number claims nothing.
        assert_eq!(period(f64::NAN), None);
    }

    /// Feeds a level boat heaving as `heave(t)` (m up) for `secs` at 1 kHz; returns the RMS
    /// error over the last `tail` seconds.
    fn run(cfg: HeaveConfig, secs: f64, tail: f64, heave: impl Fn(f64) -> (f64, f64)) -> f64 {
        let mut h = HeaveTracker::new(cfg);
        let dt = 1e-3;
        let (mut se, mut n) = (0.0, 0);
        for k in 0..(secs / dt) as usize {
            let t = k as f64 * dt;
            let (_, a_up) = heave(t);
            // Level: the down specific force is −g − a_up... f_down = a_down − g.
            h.push(t, dt, &[0.0, 0.0, -a_up - G], [0.0, 0.0], G, true);
            if t > secs - tail {
                let e = h.estimate().unwrap().heave_m - heave(t).0;
                se += e * e;
                n += 1;
            }
        }
        (se / n as f64).sqrt()
    }

    #[test]
    fn a_sinusoid_of_a_quarter_of_the_corner_is_followed_to_the_designed_gain() {
        // Corner fixed at 40 s, wave 10 s: gain error 7.46 (ω_c/ω)⁴ = 2.9 %.
        let cfg = HeaveConfig {
            filter: HeaveMethod::Complementary,
            corner_min_s: 40.0,
            corner_max_s: 40.0,
            ..HeaveConfig::default()
        };
        let w = TAU / 10.0;
        let rms = run(cfg, 900.0, 100.0, |t| {
            ((w * t).sin(), -w * w * (w * t).sin())
        });
        let expected = 7.464 * 0.25f64.powi(4) / 2f64.sqrt();
        assert!((rms - expected).abs() < 0.003, "{rms} vs {expected}");
    }

    #[test]
    fn a_constant_accelerometer_bias_leaves_no_offset() {
        let cfg = HeaveConfig {
            filter: HeaveMethod::Complementary,
            corner_min_s: 60.0,
            corner_max_s: 60.0,
            ..HeaveConfig::default()
        };
        let rms = run(cfg, 1200.0, 100.0, |_| (0.0, 0.02));
        assert!(rms < 1e-3, "{rms}");
    }

    #[test]
    fn the_periods_and_amplitudes_are_those_of_the_motion() {
        for (filter, tuned_to_s) in [
            (HeaveMethod::WaveModel, 8.0),
            (HeaveMethod::Complementary, 36.0),
        ] {
            periods_and_amplitudes(filter, tuned_to_s);
        }
    }

    fn periods_and_amplitudes(filter: HeaveMethod, tuned_to_s: f64) {
        let mut h = HeaveTracker::new(HeaveConfig {
            filter,
            ..HeaveConfig::default()
        });
        let dt = 1e-3;
        let (wh, wr) = (TAU / 8.0, TAU / 5.0);
        for k in 0..600_000 {
            let t = k as f64 * dt;
            let a_up = -0.5 * wh * wh * (wh * t).sin();
            // Roll 3° heel plus 10° amplitude.
            let roll = (3.0 + 10.0 * (wr * t).sin()).to_radians();
            let (sr, cr) = roll.sin_cos();
            // Specific force in body axes of a rolled boat: gravity and the heave, turned.
            let f_level_down = -a_up - G;
            h.push(
                t,
                dt,
                &[0.0, sr * f_level_down, cr * f_level_down],
                [roll, 0.0],
                G,
                true,
            );
        }
        let m = h.estimate().unwrap();
        assert!((m.heave_period_s.unwrap() - 8.0).abs() < 0.1, "{m:?}");
        assert!((m.roll_period_s.unwrap() - 5.0).abs() < 0.05, "{m:?}");
        assert!((m.heel_deg - 3.0).abs() < 0.2, "{m:?}");
        assert!(
            (m.roll_amplitude_starboard_deg.unwrap() - 13.0).abs() < 0.3,
            "{m:?}"
        );
        assert!(
            (m.roll_amplitude_port_deg.unwrap() - 7.0).abs() < 0.3,
            "{m:?}"
        );
        // Significant heave of a sinusoid of amplitude 0.5: 4 × 0.5/√2.
        assert!(
            (m.significant_heave_m - 4.0 * 0.5 / 2f64.sqrt()).abs() < 0.1,
            "{m:?}"
        );
        assert_eq!(m.status, MotionStatus::Valid);
        assert!((m.filter_period_s - tuned_to_s).abs() < 1.0, "{m:?}");
    }

    #[test]
    fn an_untrusted_attitude_makes_the_heave_invalid_and_a_point_follows_the_roll() {
        let cfg = HeaveConfig {
            points_m: vec![[0.0, 2.0, 1.0]],
            ..HeaveConfig::default()
        };
        let mut h = HeaveTracker::new(cfg);
        let roll = 10f64.to_radians();
        let (sr, cr) = roll.sin_cos();
        h.push(0.0, 1e-3, &[0.0, -sr * G, -cr * G], [roll, 0.0], G, false);
        let m = h.estimate().unwrap();
        assert_eq!(m.status, MotionStatus::Invalid);
        // Starboard 2 m, 1 m below: rolled 10° to starboard it goes down.
        let expected = -((sr * 2.0 + cr * 1.0) - 1.0);
        assert!((m.points_heave_m[0] - (m.heave_m + expected)).abs() < 1e-12);
    }

    #[test]
    fn a_bad_key_is_named() {
        let cfg = HeaveConfig {
            corner_factor: 1.0,
            ..HeaveConfig::default()
        };
        assert_eq!(cfg.validate().unwrap_err().key, "corner_factor");
        let cfg = HeaveConfig {
            points_m: vec![[0.0; 3]; 5],
            ..HeaveConfig::default()
        };
        assert_eq!(cfg.validate().unwrap_err().key, "points_m");
    }
}

#[cfg(test)]
mod wave_model_tests {
    use super::*;
    use std::f64::consts::TAU;

    const G: f64 = 9.80665;

    /// RMS error over the last 600 s of a level boat heaving as a pure sine of `period_s`
    /// and amplitude `amp_m`, against the sine's RMS.
    fn sine(period_s: f64, amp_m: f64) -> (f64, f64) {
        let mut h = HeaveTracker::new(HeaveConfig::default());
        let (dt, w) = (1e-3, TAU / period_s);
        let (mut se, mut st, mut n) = (0.0, 0.0, 0);
        for k in 0..900_000 {
            let t = k as f64 * dt;
            let x = amp_m * (w * t).sin();
            h.push(t, dt, &[0.0, 0.0, w * w * x - G], [0.0, 0.0], G, true);
            if t > 300.0 {
                se += (h.estimate().unwrap().heave_m - x).powi(2);
                st += x * x;
                n += 1;
            }
        }
        ((se / n as f64).sqrt(), (st / n as f64).sqrt())
    }

    #[test]
    fn a_pure_sine_is_followed_within_a_tenth_of_its_rms() {
        for period in [3.0, 8.0, 15.0] {
            let (err, rms) = sine(period, 0.5);
            eprintln!("sine {period} s: error {:.1} % RMS", 100.0 * err / rms);
            assert!(err < 0.10 * rms, "{period} s: {err} of {rms}");
        }
    }
}
