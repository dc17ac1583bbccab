//! Compass deviation and lag learnt in flight (docs/model.md §14): a small Kalman filter,
//! separate from the attitude EKF and fed by it, that compares the compass with a heading
//! integrated from the bias-corrected gyro alone.
//!
//! The compass reads `ψ_c(t) = ψ(t − L) + A + B sin ψ + C cos ψ + v`. The gyro heading ψ_g is
//! the true heading less an unknown constant, so `ψ_c − ψ_g(t − L)` is linear in
//! `x = (c0, c1, B, C, L, A, k)`: c0 the integration constant (it absorbs A), c1 its drift (a
//! residual gyro bias), L the lag, A the constant deviation (seen only against GNSS course over
//! ground), k the crab angle (leeway, current) that course over ground carries. B, C and L are
//! offered once their σ is below the configured thresholds; A once its σ is, which a course
//! over ground alone can bring no lower than the crab bound.
//!
//! Pure: no clock, no I/O, no allocation after `new`. `on_gyro` is a few flops per IMU frame;
//! the filter step runs once per compass line or used course over ground. It does not apply the
//! correction itself: the estimator subtracts `correction_rad` from the raw heading, adds
//! `extra_variance_rad2` to the compass variance and uses `lag_s` as the compass latency.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::filter::model::wrap_pi;

/// Number of states: c0, c1, B, C, L, A, k.
const N: usize = 7;
type Vec7 = SVector<f64, N>;
type Mat7 = SMatrix<f64, N, N>;

const I_C0: usize = 0;
const I_C1: usize = 1;
const I_B: usize = 2;
const I_C: usize = 3;
const I_L: usize = 4;
const I_A: usize = 5;
const I_K: usize = 6;

/// Spacing of the stored gyro heading, s: linear interpolation between samples this far apart
/// errs by ψ'' h²/8 ≈ 1e-4° for wave yaw accelerations of 8 deg/s² (the simulator's peaks).
const HISTORY_STEP_S: f64 = 0.01;
/// Stored gyro headings: 2.56 s at `HISTORY_STEP_S`, more than `MAX_LAG_S` and the course
/// window `COURSE_WINDOW_S`.
const HISTORY_LEN: usize = 256;
/// Largest compass lag looked up, s (a compass lag of 0.05-0.5 s is usual; 1 s is generous).
pub const MAX_LAG_S: f64 = 1.0;
/// Window over which the mean turn rate is taken before a course over ground is used, s.
const COURSE_WINDOW_S: f64 = 2.0;
/// A gyro step longer than this breaks the gyro heading (the motion inside it is unknown), s.
const MAX_GYRO_DT_S: f64 = 0.1;
/// χ²(1) 99.9 % gate on each compass and course innovation.
const GATE_CHI2: f64 = 10.83;
/// Consecutive compass rejections after which the gyro heading is taken as lost: c0 and c1
/// start again from the next line (a jump in the compass, or a reference broken unseen).
const REJECT_RUN_BREAK: u32 = 50;
/// σ given to c0 when it is set from the first compass line of a reference: the line's noise
/// and the curve's uncertainty are far below it, rad (10°).
const C0_PRIOR_STD_RAD: f64 = 0.175;
/// Forgetting raises an identified term's σ to at most this share of its threshold.
const IDENTIFIED_CAP: f64 = 0.9;
/// Least lag σ a seed is taken with when the lag is learnt, s (a σ of 0 would freeze it).
const LAG_SEED_STD_MIN_S: f64 = 1e-3;
/// The gyro heading is moved back by whole turns once it passes this size, rad, so a boat
/// circling for days keeps its precision.
const REBASE_RAD: f64 = 64.0 * std::f64::consts::PI;

/// Settings of the deviation learner (`[estimator.deviation]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeviationConfig {
    /// Time constant of the exponential forgetting of B, C, L and A, s: their information
    /// fades like exp(−t/τ), so a curve that changes (a new load, a new engine) is followed.
    pub forgetting_tau_s: f64,
    /// White noise of one compass line, deg (the sensor's own, not the filter's effective σ).
    pub compass_noise_std_deg: f64,
    /// B and C are offered once both their σ are at most this, deg.
    pub bc_std_max_deg: f64,
    /// The lag is offered once its σ is at most this, s.
    pub lag_std_max_s: f64,
    /// A is offered once its σ (crab bound included) is at most this, deg.
    pub a_std_max_deg: f64,
    /// Learn the lag (else it stays `lag_seed_s` and `lag_s()` offers nothing).
    pub learn_lag: bool,
    /// Lag the learner starts from (and keeps when `learn_lag` is off), s: the filter's
    /// `compass_latency_s`, which the estimator sets here (not a key of its own).
    #[serde(skip)]
    pub lag_seed_s: f64,
    /// σ of the lag before any data, s.
    pub lag_prior_std_s: f64,
    /// σ of B and C before any data, deg.
    pub bc_prior_std_deg: f64,
    /// σ of A before any data, deg.
    pub a_prior_std_deg: f64,
    /// σ of the residual gyro bias (c1) when a reference starts, deg/s.
    pub ramp_prior_std_dps: f64,
    /// Random walk of the gyro heading (the gyro's angle random walk), deg/√s.
    pub heading_rw_deg_rt_s: f64,
    /// Random walk of the residual bias (the bias's in-run drift), deg/s/√s.
    pub ramp_rw_dps_rt_s: f64,
    /// Course over ground is used only at or above this speed, m/s.
    pub course_min_speed_mps: f64,
    /// σ of one course over ground against the hull's heading, deg: the receiver's course
    /// noise and the wave yaw the course does not share.
    pub course_noise_std_deg: f64,
    /// Least time between two courses used, s: the wave yaw in their difference is then
    /// roughly independent from one to the next.
    pub course_interval_s: f64,
    /// Course over ground is used only while the mean turn rate over 2 s is at most this,
    /// deg/s (in a turn, the hull skids and the receiver's latency matters).
    pub course_max_turn_rate_dps: f64,
    /// Bound on the crab angle (leeway and current) between heading and course over ground,
    /// deg: the σ of a constant crab state, so A is never claimed better than this from
    /// course over ground.
    pub crab_bound_deg: f64,
}

impl Default for DeviationConfig {
    fn default() -> Self {
        Self {
            forgetting_tau_s: 900.0,
            compass_noise_std_deg: 0.5,
            bc_std_max_deg: 0.2,
            lag_std_max_s: 0.05,
            a_std_max_deg: 1.0,
            learn_lag: true,
            lag_seed_s: 0.05,
            lag_prior_std_s: 0.3,
            bc_prior_std_deg: 5.0,
            a_prior_std_deg: 10.0,
            ramp_prior_std_dps: 0.01,
            heading_rw_deg_rt_s: 1e-3,
            ramp_rw_dps_rt_s: 3e-5,
            course_min_speed_mps: 1.0,
            course_noise_std_deg: 2.0,
            course_interval_s: 2.0,
            course_max_turn_rate_dps: 1.0,
            crab_bound_deg: 2.0,
        }
    }
}

/// Why a deviation configuration cannot be used: the key and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("deviation.{key} = {value}: {rule}")]
pub struct DeviationConfigError {
    pub key: &'static str,
    pub value: String,
    pub rule: &'static str,
}

impl DeviationConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), DeviationConfigError> {
        let ranged: [(&'static str, f64, f64, f64, &'static str); 17] = [
            (
                "forgetting_tau_s",
                self.forgetting_tau_s,
                10.0,
                1e7,
                "must be in [10, 1e7] s",
            ),
            (
                "compass_noise_std_deg",
                self.compass_noise_std_deg,
                0.01,
                10.0,
                "must be in [0.01, 10] deg",
            ),
            (
                "bc_std_max_deg",
                self.bc_std_max_deg,
                0.001,
                10.0,
                "must be in [0.001, 10] deg",
            ),
            (
                "lag_std_max_s",
                self.lag_std_max_s,
                1e-4,
                1.0,
                "must be in [1e-4, 1] s",
            ),
            (
                "a_std_max_deg",
                self.a_std_max_deg,
                0.001,
                10.0,
                "must be in [0.001, 10] deg",
            ),
            (
                "lag_seed_s",
                self.lag_seed_s,
                0.0,
                MAX_LAG_S,
                "must be in [0, 1] s",
            ),
            (
                "lag_prior_std_s",
                self.lag_prior_std_s,
                1e-3,
                1.0,
                "must be in [0.001, 1] s",
            ),
            (
                "bc_prior_std_deg",
                self.bc_prior_std_deg,
                0.01,
                30.0,
                "must be in [0.01, 30] deg",
            ),
            (
                "a_prior_std_deg",
                self.a_prior_std_deg,
                0.01,
                30.0,
                "must be in [0.01, 30] deg",
            ),
            (
                "ramp_prior_std_dps",
                self.ramp_prior_std_dps,
                1e-6,
                1.0,
                "must be in [1e-6, 1] deg/s",
            ),
            (
                "heading_rw_deg_rt_s",
                self.heading_rw_deg_rt_s,
                0.0,
                1.0,
                "must be in [0, 1] deg/√s",
            ),
            (
                "ramp_rw_dps_rt_s",
                self.ramp_rw_dps_rt_s,
                0.0,
                0.1,
                "must be in [0, 0.1] deg/s/√s",
            ),
            (
                "course_min_speed_mps",
                self.course_min_speed_mps,
                0.1,
                50.0,
                "must be in [0.1, 50] m/s",
            ),
            (
                "course_noise_std_deg",
                self.course_noise_std_deg,
                0.01,
                30.0,
                "must be in [0.01, 30] deg",
            ),
            (
                "course_interval_s",
                self.course_interval_s,
                0.0,
                3600.0,
                "must be in [0, 3600] s",
            ),
            (
                "course_max_turn_rate_dps",
                self.course_max_turn_rate_dps,
                0.01,
                90.0,
                "must be in [0.01, 90] deg/s",
            ),
            (
                "crab_bound_deg",
                self.crab_bound_deg,
                0.01,
                30.0,
                "must be in [0.01, 30] deg",
            ),
        ];
        for (key, value, lo, hi, rule) in ranged {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(DeviationConfigError {
                    key,
                    value: value.to_string(),
                    rule,
                });
            }
        }
        Ok(())
    }
}

/// σ of a deviation curve's terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviationStd {
    /// σ of A, deg; `None` when A is unknown.
    pub a_deg: Option<f64>,
    pub b_deg: f64,
    pub c_deg: f64,
    pub lag_s: f64,
}

/// A compass deviation curve A + B sin ψ + C cos ψ and lag, with σ: what the learner reports,
/// and what seeds it (configured, or from the warm-start file). ψ is the compass-implied
/// heading less an offered A (the learner's `heading_rad`, which the filter's yaw settles to);
/// without A known that is the true heading plus A, and B, C are the true curve's turned by A,
/// which the correction, evaluated at the same heading, does not notice.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviationCurve {
    /// Constant deviation, deg; `None` when unknown (no course over ground yet).
    pub a_deg: Option<f64>,
    pub b_deg: f64,
    pub c_deg: f64,
    /// Compass lag: delay from the heading's instant to the line's arrival, s.
    pub lag_s: f64,
    pub std: DeviationStd,
}

/// Largest deviation term a seed may hold, deg: a compass further off than this on any
/// term is not a compass to steer by, and a value beyond it is a slip, not a curve.
pub const MAX_SEED_TERM_DEG: f64 = 20.0;

impl DeviationCurve {
    /// Checks the curve against what a compass can have: every term finite and within
    /// ±`MAX_SEED_TERM_DEG`, the lag in [0, `MAX_LAG_S`], the σ of B and C (and of A) in
    /// (0, `MAX_SEED_TERM_DEG`], A and its σ given together, the lag's σ in [0, `MAX_LAG_S`]
    /// (0: a lag the learner does not learn). The error names the field.
    pub fn check(&self) -> Result<(), DeviationConfigError> {
        let term = "must be in [-20, 20] deg";
        let sigma = "must be in (0, 20] deg";
        let bad = |key, value: f64, rule| DeviationConfigError {
            key,
            value: value.to_string(),
            rule,
        };
        let in_range = |v: f64, lo: f64, hi: f64| v.is_finite() && lo <= v && v <= hi;
        let mut terms = vec![("b_deg", self.b_deg), ("c_deg", self.c_deg)];
        terms.extend(self.a_deg.map(|a| ("a_deg", a)));
        for (key, v) in terms {
            if !in_range(v, -MAX_SEED_TERM_DEG, MAX_SEED_TERM_DEG) {
                return Err(bad(key, v, term));
            }
        }
        if !in_range(self.lag_s, 0.0, MAX_LAG_S) {
            return Err(bad("lag_s", self.lag_s, "must be in [0, 1] s"));
        }
        let mut sigmas = vec![("std.b_deg", self.std.b_deg), ("std.c_deg", self.std.c_deg)];
        sigmas.extend(self.std.a_deg.map(|a| ("std.a_deg", a)));
        for (key, v) in sigmas {
            if !(in_range(v, 0.0, MAX_SEED_TERM_DEG) && v > 0.0) {
                return Err(bad(key, v, sigma));
            }
        }
        if self.a_deg.is_some() != self.std.a_deg.is_some() {
            return Err(DeviationConfigError {
                key: "std.a_deg",
                value: format!("{:?}", self.std.a_deg),
                rule: "must be given with a_deg, and only with it",
            });
        }
        if !in_range(self.std.lag_s, 0.0, MAX_LAG_S) {
            return Err(bad("std.lag_s", self.std.lag_s, "must be in [0, 1] s"));
        }
        Ok(())
    }

    /// Whether a learner can start from it (`check` passes).
    pub fn is_usable_seed(&self) -> bool {
        self.check().is_ok()
    }
}

/// What the learner saw and did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DeviationCounters {
    /// Headings that updated the curve.
    pub headings_used: u64,
    /// Headings gated out (χ²(1) 99.9 %).
    pub headings_rejected: u64,
    /// Headings before enough gyro history (just after a start or a break).
    pub headings_unreferenced: u64,
    /// Courses over ground that updated A.
    pub courses_used: u64,
    /// Courses gated out.
    pub courses_rejected: u64,
    /// Non-finite or impossible inputs, ignored.
    pub nonfinite_inputs: u64,
    /// Times the gyro heading was broken (asked, a gyro step too long, a run of rejections).
    pub reference_breaks: u64,
    /// Times the covariance stopped being valid and the learner went back to its seed.
    pub numerical_resets: u64,
    /// Seeds not used because a value or σ was not finite or not positive.
    pub seeds_rejected: u64,
}

/// The learner. See the module doc.
#[derive(Clone, Debug)]
pub struct DeviationLearner {
    cfg: DeviationConfig,
    x: Vec7,
    p: Mat7,
    /// State and covariance to go back to on a numerical failure.
    x_seed: Vec7,
    p_seed: Mat7,
    /// Forgetting stops raising a variance past this (the prior's, or the seed's if larger).
    p_cap: Vec7,
    /// Compass noise variance, rad².
    r_compass: f64,
    /// Course noise variance, rad².
    r_course: f64,
    /// Gyro clock (sum of the steps, s) and gyro heading (rad, unwrapped).
    t_g: f64,
    psi_g: f64,
    last_rate_rps: f64,
    /// Ring of (time, gyro heading), one per `HISTORY_STEP_S`.
    hist_t: [f64; HISTORY_LEN],
    hist_psi: [f64; HISTORY_LEN],
    hist_head: usize,
    hist_len: usize,
    /// Gyro time up to which the state has been propagated.
    t_state: f64,
    /// c0 is to be set from the next compass line.
    fresh: bool,
    last_course_t: f64,
    reject_run: u32,
    counters: DeviationCounters,
}

impl DeviationLearner {
    /// A learner with the configuration's priors, or a seed's curve and σ. A seed that fails
    /// `DeviationCurve::check` is not used (counted in `seeds_rejected`); a lag σ of 0 (a
    /// curve saved with lag learning off) is taken as 1 ms.
    pub fn new(cfg: DeviationConfig, seed: Option<DeviationCurve>) -> Self {
        let rad = f64::to_radians;
        let mut x = Vec7::zeros();
        let mut var = Vec7::zeros();
        var[I_C0] = C0_PRIOR_STD_RAD.powi(2);
        var[I_C1] = rad(cfg.ramp_prior_std_dps).powi(2);
        var[I_B] = rad(cfg.bc_prior_std_deg).powi(2);
        var[I_C] = var[I_B];
        x[I_L] = cfg.lag_seed_s;
        var[I_L] = if cfg.learn_lag {
            cfg.lag_prior_std_s.powi(2)
        } else {
            0.0
        };
        var[I_A] = rad(cfg.a_prior_std_deg).powi(2);
        var[I_K] = rad(cfg.crab_bound_deg).powi(2);
        let mut cap = var;
        let mut counters = DeviationCounters::default();
        match seed {
            Some(s) if s.is_usable_seed() => {
                x[I_B] = rad(s.b_deg);
                x[I_C] = rad(s.c_deg);
                var[I_B] = rad(s.std.b_deg).powi(2);
                var[I_C] = rad(s.std.c_deg).powi(2);
                if cfg.learn_lag {
                    x[I_L] = s.lag_s.clamp(0.0, MAX_LAG_S);
                    var[I_L] = s.std.lag_s.max(LAG_SEED_STD_MIN_S).powi(2);
                }
                if let (Some(a), Some(a_std)) = (s.a_deg, s.std.a_deg) {
                    x[I_A] = rad(a);
                    var[I_A] = rad(a_std).powi(2);
                }
            }
            Some(_) => counters.seeds_rejected += 1,
            None => {}
        }
        for i in 0..N {
            cap[i] = cap[i].max(var[i]);
        }
        let p = Mat7::from_diagonal(&var);
        Self {
            r_compass: rad(cfg.compass_noise_std_deg).powi(2),
            r_course: rad(cfg.course_noise_std_deg).powi(2),
            cfg,
            x,
            p,
            x_seed: x,
            p_seed: p,
            p_cap: cap,
            t_g: 0.0,
            psi_g: 0.0,
            last_rate_rps: 0.0,
            hist_t: [0.0; HISTORY_LEN],
            hist_psi: [0.0; HISTORY_LEN],
            hist_head: 0,
            hist_len: 0,
            t_state: 0.0,
            fresh: true,
            last_course_t: f64::NEG_INFINITY,
            reject_run: 0,
            counters,
        }
    }

    /// One IMU frame: the bias-corrected Euler yaw rate (rad/s) over `dt_s`. A non-finite rate
    /// is counted and the last good one used; a step that is not finite and > 0 is counted and
    /// ignored; a step over 0.1 s breaks the reference (the motion inside it is unknown).
    pub fn on_gyro(&mut self, yaw_rate_rps: f64, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            self.counters.nonfinite_inputs += 1;
            return;
        }
        if dt_s > MAX_GYRO_DT_S {
            self.break_reference();
        }
        let rate = if yaw_rate_rps.is_finite() {
            self.last_rate_rps = yaw_rate_rps;
            yaw_rate_rps
        } else {
            self.counters.nonfinite_inputs += 1;
            self.last_rate_rps
        };
        self.t_g += dt_s;
        self.psi_g += rate * dt_s;
        if self.psi_g.abs() > REBASE_RAD {
            self.rebase();
        }
        let newest = self.newest();
        if newest.is_none_or(|(t, _)| self.t_g - t >= HISTORY_STEP_S) {
            self.push(self.t_g, self.psi_g);
        }
    }

    /// Starts the gyro heading again (an IMU gap, a re-initialised filter): c0 and c1 become
    /// unknown; B, C, L and A are kept.
    pub fn break_reference(&mut self) {
        self.counters.reference_breaks += 1;
        self.hist_len = 0;
        self.fresh = true;
        self.reject_run = 0;
        for i in [I_C0, I_C1] {
            for j in 0..N {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
            self.p[(i, i)] = self.p_seed[(i, i)];
        }
        self.x[I_C1] = 0.0;
        self.t_state = self.t_g;
    }

    /// One compass line, at the IMU frame of its arrival: the raw heading (rad, uncorrected,
    /// true north).
    pub fn on_heading(&mut self, compass_rad: f64) {
        if !compass_rad.is_finite() {
            self.counters.nonfinite_inputs += 1;
            return;
        }
        let lag = self.x[I_L].clamp(0.0, MAX_LAG_S);
        let Some((psi_d, rate_d)) = self.history_at(self.t_g - lag) else {
            self.counters.headings_unreferenced += 1;
            return;
        };
        self.predict();
        // The curve is a function of the learner's own heading at the instant the line
        // describes: the gyro heading plus c0, less A once offered. That is the heading the
        // filter settles to on the corrected compass, and the filter's transients do not move
        // it. The line's own offset is c0 less the curve's value there: a fixed point, found by
        // iterating (the curve's slope is below 0.1, so three steps leave < 1e-3 of the first
        // guess's error).
        let a_offered = self.a_identified();
        let a_used = if a_offered { self.x[I_A] } else { 0.0 };
        let curve_at = |x: &Vec7, psi: f64| {
            let (s, c) = psi.sin_cos();
            x[I_B] * s + x[I_C] * c
        };
        if self.fresh {
            let mut c0 = wrap_pi(compass_rad - psi_d);
            for _ in 0..3 {
                c0 = wrap_pi(compass_rad - psi_d - curve_at(&self.x, psi_d + c0 - a_used));
            }
            self.x[I_C0] = c0;
            self.fresh = false;
        }
        let psi_arg = psi_d + self.x[I_C0] - a_used;
        let (s, c) = psi_arg.sin_cos();
        let curve = self.x[I_B] * s + self.x[I_C] * c;
        // ∂curve/∂ψ_arg, through which c0 (and an offered A) also enter.
        let slope = self.x[I_B] * c - self.x[I_C] * s;
        // The prediction at the state's lag, extrapolated from the looked-up instant when the
        // state has wandered outside [0, MAX_LAG_S].
        let predicted = psi_d - rate_d * (self.x[I_L] - lag) + self.x[I_C0] + curve;
        let nu = wrap_pi(compass_rad - predicted);
        let mut h = Vec7::zeros();
        h[I_C0] = 1.0 + slope;
        if a_offered {
            h[I_A] = -slope;
        }
        h[I_B] = s;
        h[I_C] = c;
        h[I_L] = -rate_d;
        if self.update(&h, nu, self.r_compass) {
            self.counters.headings_used += 1;
            self.reject_run = 0;
        } else {
            self.counters.headings_rejected += 1;
            self.reject_run += 1;
            if self.reject_run >= REJECT_RUN_BREAK {
                self.break_reference();
            }
        }
    }

    /// One GNSS course over ground (rad, true) at `speed_mps`, at the IMU frame it arrived.
    /// Used at or above `course_min_speed_mps`, at most every `course_interval_s`, while the
    /// boat holds its course (mean turn rate over 2 s at most `course_max_turn_rate_dps`).
    pub fn on_course(&mut self, cog_rad: f64, speed_mps: f64) {
        if !(cog_rad.is_finite() && speed_mps.is_finite()) {
            self.counters.nonfinite_inputs += 1;
            return;
        }
        if self.fresh
            || speed_mps < self.cfg.course_min_speed_mps
            || self.t_g - self.last_course_t < self.cfg.course_interval_s
        {
            return;
        }
        let Some((psi_w, _)) = self.history_at(self.t_g - COURSE_WINDOW_S) else {
            return;
        };
        let mean_rate = (self.psi_g - psi_w) / COURSE_WINDOW_S;
        if mean_rate.abs() > self.cfg.course_max_turn_rate_dps.to_radians() {
            return;
        }
        self.predict();
        self.last_course_t = self.t_g;
        // course = ψ + k = ψ_g + c0 − A + k.
        let nu = wrap_pi(cog_rad - (self.psi_g + self.x[I_C0] - self.x[I_A] + self.x[I_K]));
        let mut h = Vec7::zeros();
        h[I_C0] = 1.0;
        h[I_A] = -1.0;
        h[I_K] = 1.0;
        if self.update(&h, nu, self.r_course) {
            self.counters.courses_used += 1;
        } else {
            self.counters.courses_rejected += 1;
        }
    }

    fn bc_identified(&self) -> bool {
        let max = self.cfg.bc_std_max_deg.to_radians().powi(2);
        self.p[(I_B, I_B)] <= max && self.p[(I_C, I_C)] <= max
    }

    fn a_identified(&self) -> bool {
        self.p[(I_A, I_A)] <= self.cfg.a_std_max_deg.to_radians().powi(2)
    }

    fn lag_identified(&self) -> bool {
        self.cfg.learn_lag && self.p[(I_L, I_L)] <= self.cfg.lag_std_max_s.powi(2)
    }

    /// The gradient of the offered correction at `heading_rad` (zeros for what is not offered).
    fn correction_gradient(&self, heading_rad: f64) -> Vec7 {
        let mut g = Vec7::zeros();
        if self.bc_identified() {
            let (s, c) = heading_rad.sin_cos();
            g[I_B] = s;
            g[I_C] = c;
        }
        if self.a_identified() {
            g[I_A] = 1.0;
        }
        g
    }

    /// What to subtract from a raw compass heading, rad: the identified part of the curve at
    /// `heading_rad`, the heading at the reading's instant (the filter's yaw carried back by
    /// the lag; `heading_rad()` is the same heading to within the filter's yaw error, and a
    /// 0.3° difference moves a 3.6° curve by 0.02°); 0 until identifiable.
    pub fn correction_rad(&self, heading_rad: f64) -> f64 {
        if !heading_rad.is_finite() {
            return 0.0;
        }
        self.correction_gradient(heading_rad).dot(&self.x)
    }

    /// The variance of `correction_rad(heading_rad)`, rad²: to add to the compass variance.
    pub fn extra_variance_rad2(&self, heading_rad: f64) -> f64 {
        if !heading_rad.is_finite() {
            return 0.0;
        }
        let g = self.correction_gradient(heading_rad);
        (g.transpose() * self.p * g)[(0, 0)].max(0.0)
    }

    /// The learner's heading now, rad in (−π, π]: the gyro heading plus c0, less A once
    /// offered (the heading its curve is a function of); `None` until a compass line has set c0
    /// after a start or a break.
    pub fn heading_rad(&self) -> Option<f64> {
        let a = if self.a_identified() {
            self.x[I_A]
        } else {
            0.0
        };
        (!self.fresh).then(|| wrap_pi(self.psi_g + self.x[I_C0] - a))
    }

    /// The learnt compass lag, s, once identified (the compass latency to use instead of the
    /// configured one).
    pub fn lag_s(&self) -> Option<f64> {
        self.lag_identified()
            .then(|| self.x[I_L].clamp(0.0, MAX_LAG_S))
    }

    /// The curve, once any part of it is offered (B and C, or A): what `status` and the
    /// warm-start file carry. A is `None` while not offered.
    pub fn curve(&self) -> Option<DeviationCurve> {
        let a = self.a_identified();
        if !(self.bc_identified() || a) {
            return None;
        }
        let deg = f64::to_degrees;
        let sd = |i: usize| self.p[(i, i)].max(0.0).sqrt();
        Some(DeviationCurve {
            a_deg: a.then(|| deg(self.x[I_A])),
            b_deg: deg(self.x[I_B]),
            c_deg: deg(self.x[I_C]),
            lag_s: self.x[I_L],
            std: DeviationStd {
                a_deg: a.then(|| deg(sd(I_A))),
                b_deg: deg(sd(I_B)),
                c_deg: deg(sd(I_C)),
                lag_s: sd(I_L),
            },
        })
    }

    /// What the learner saw and did.
    pub fn counters(&self) -> DeviationCounters {
        self.counters
    }

    /// Moves the state to the gyro clock: c0 drifts by c1, the heading and ramp random walks
    /// grow c0 and c1, and B, C, L, A forget (P_ii ← P_ii e^{dt/τ}, up to their cap).
    fn predict(&mut self) {
        let dt = self.t_g - self.t_state;
        self.t_state = self.t_g;
        if dt <= 0.0 {
            return;
        }
        // P ← F P Fᵀ with F = I + dt e_c0 e_c1ᵀ: row c0 += dt row c1, then column likewise.
        self.x[I_C0] += self.x[I_C1] * dt;
        for j in 0..N {
            let v = self.p[(I_C1, j)];
            self.p[(I_C0, j)] += dt * v;
        }
        for i in 0..N {
            let v = self.p[(i, I_C1)];
            self.p[(i, I_C0)] += dt * v;
        }
        self.p[(I_C0, I_C0)] += self.cfg.heading_rw_deg_rt_s.to_radians().powi(2) * dt;
        self.p[(I_C1, I_C1)] += self.cfg.ramp_rw_dps_rt_s.to_radians().powi(2) * dt;
        // Forgetting as process noise: each P_ii grows by P_ii (e^{dt/τ} − 1), a diagonal
        // added to P, so P stays positive semi-definite. (Scaling whole rows, P ← D P D, would
        // also keep it so, but leaks information into the crab state through A's correlation
        // with it: only A − k is ever seen.)
        // An identified term forgets only up to 0.9 of its threshold: forgetting keeps the
        // learner able to follow a changed curve, but does not by itself withdraw a curve on a
        // long straight course, where no new data could restore it.
        let grow = (dt / self.cfg.forgetting_tau_s).exp_m1();
        let thresholds = [
            (I_B, self.cfg.bc_std_max_deg.to_radians()),
            (I_C, self.cfg.bc_std_max_deg.to_radians()),
            (I_L, self.cfg.lag_std_max_s),
            (I_A, self.cfg.a_std_max_deg.to_radians()),
        ];
        for (i, thr) in thresholds {
            let v = self.p[(i, i)];
            let cap = if v <= thr * thr {
                self.p_cap[i].min((IDENTIFIED_CAP * thr).powi(2))
            } else {
                self.p_cap[i]
            };
            if v > 0.0 && v < cap {
                self.p[(i, i)] = (v * (1.0 + grow)).min(cap);
            }
        }
    }

    /// A scalar update with row `h`, innovation `nu` and noise `r`; false when gated out. A
    /// covariance that stops being valid sends the learner back to its seed.
    fn update(&mut self, h: &Vec7, nu: f64, r: f64) -> bool {
        if !self.valid() {
            self.reset_to_seed();
            return false;
        }
        let ph = self.p * h;
        let s = h.dot(&ph) + r;
        if !(s.is_finite() && s > 0.0) {
            self.reset_to_seed();
            return false;
        }
        if nu * nu / s > GATE_CHI2 {
            return false;
        }
        let k = ph / s;
        self.x += k * nu;
        self.p -= k * ph.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        if !self.valid() {
            self.reset_to_seed();
        }
        true
    }

    fn valid(&self) -> bool {
        let lag_var_ok = |v: f64| {
            if self.cfg.learn_lag {
                v > 0.0
            } else {
                v >= 0.0
            }
        };
        self.x.iter().all(|v| v.is_finite())
            && self.p.iter().all(|v| v.is_finite())
            && (0..N).all(|i| {
                let v = self.p[(i, i)];
                if i == I_L { lag_var_ok(v) } else { v > 0.0 }
            })
    }

    fn reset_to_seed(&mut self) {
        self.counters.numerical_resets += 1;
        self.x = self.x_seed;
        self.p = self.p_seed;
        self.break_reference();
    }

    fn newest(&self) -> Option<(f64, f64)> {
        (self.hist_len > 0).then(|| {
            let i = (self.hist_head + HISTORY_LEN - 1) % HISTORY_LEN;
            (self.hist_t[i], self.hist_psi[i])
        })
    }

    fn push(&mut self, t: f64, psi: f64) {
        self.hist_t[self.hist_head] = t;
        self.hist_psi[self.hist_head] = psi;
        self.hist_head = (self.hist_head + 1) % HISTORY_LEN;
        self.hist_len = (self.hist_len + 1).min(HISTORY_LEN);
    }

    fn rebase(&mut self) {
        let turns = (self.psi_g / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        self.psi_g -= turns;
        for v in &mut self.hist_psi {
            *v -= turns;
        }
    }

    /// The gyro heading at gyro time `t` and the mean rate around it (linear interpolation
    /// between stored samples, the newest point being the current heading); `None` when `t` is
    /// older than the history.
    fn history_at(&self, t: f64) -> Option<(f64, f64)> {
        let (t_new, _) = self.newest()?;
        // Points from the newest to the oldest: now (when newer than the last stored), then
        // the stored samples.
        let now_first = self.t_g > t_new;
        let point = |k: usize| -> Option<(f64, f64)> {
            match (now_first, k) {
                (true, 0) => Some((self.t_g, self.psi_g)),
                (true, k) => self.sample(k - 1),
                (false, k) => self.sample(k),
            }
        };
        let mut hi = point(0)?;
        let mut k = 1;
        loop {
            let lo = point(k)?;
            if t >= lo.0 {
                let span = hi.0 - lo.0;
                if span <= 0.0 {
                    return None;
                }
                let rate = (hi.1 - lo.1) / span;
                let t = t.min(hi.0);
                return Some((lo.1 + rate * (t - lo.0), rate));
            }
            hi = lo;
            k += 1;
        }
    }

    /// The stored sample `back` places before the newest (0: the newest).
    fn sample(&self, back: usize) -> Option<(f64, f64)> {
        (back < self.hist_len).then(|| {
            let i = (self.hist_head + 2 * HISTORY_LEN - 1 - back) % HISTORY_LEN;
            (self.hist_t[i], self.hist_psi[i])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::sim::motion::Motion;
    use crate::tools::sim::rng::Rng;
    use crate::tools::sim::{SimConfig, Simulator};

    /// Gyro rate of the synthetic runs, Hz (the daemon's is 1000; the learner does not care).
    const GYRO_HZ: f64 = 500.0;
    const COMPASS_HZ: f64 = 10.0;
    /// The compass's white noise in the runs, deg (the simulator's default).
    const COMPASS_NOISE_DEG: f64 = 0.3;
    /// The latency the filter assumes today (its default `compass_latency_s`), s.
    const FILTER_LATENCY_S: f64 = 0.05;

    /// One synthetic run: the simulator's true motion (survey legs and 180° turns, wave yaw),
    /// a FOG yaw rate with a residual bias error and angle random walk, a compass with an
    /// unreported curve, a lag and white noise, and a stand-in for the filter's yaw (the gyro
    /// pulled to the corrected compass with a 20 s time constant).
    #[derive(Clone, Copy)]
    struct Run {
        dev_deg: [f64; 3],
        lag_s: f64,
        seed: u64,
        duration_s: f64,
        straight: bool,
        bias_err_dps: f64,
        /// GNSS course over ground at 1 Hz with this speed, m/s.
        course_speed_mps: Option<f64>,
        /// A 5 s IMU and compass gap starting here, s.
        gap_at_s: Option<f64>,
        /// Every n-th gyro, heading and course input is replaced by a non-finite one.
        nonfinite_every: Option<u64>,
        /// From this time on the compass reads this much more (time s, step deg).
        compass_step: Option<(f64, f64)>,
    }

    impl Default for Run {
        fn default() -> Self {
            Self {
                dev_deg: [0.0; 3],
                lag_s: 0.05,
                seed: 1,
                duration_s: 600.0,
                straight: false,
                bias_err_dps: 0.001,
                course_speed_mps: None,
                gap_at_s: None,
                nonfinite_every: None,
                compass_step: None,
            }
        }
    }

    struct Outcome {
        learner: DeviationLearner,
        /// Mean of (learner's heading − true yaw) over the second half, rad: the heading the
        /// curve is expressed against is the truth turned by this.
        delta_rad: f64,
        /// Heading now from the compass vs truth, RMS over the run, deg: raw (with the
        /// filter's 0.05 s latency) and corrected (with the learnt curve and lag).
        raw_rms_deg: f64,
        corrected_rms_deg: f64,
        /// The same over the second half of the run, deg.
        raw_rms_late_deg: f64,
        corrected_rms_late_deg: f64,
        /// When B and C were first offered, s.
        first_offered_s: Option<f64>,
    }

    fn motion(run: &Run) -> Motion {
        let mut cfg = SimConfig {
            seed: run.seed,
            duration_s: run.duration_s,
            ..SimConfig::default()
        };
        if run.straight {
            cfg.leg_s = 1e7;
        }
        Simulator::new(cfg).motion().clone()
    }

    fn curve_rad(dev_deg: &[f64; 3], psi: f64) -> f64 {
        let (s, c) = psi.sin_cos();
        (dev_deg[0] + dev_deg[1] * s + dev_deg[2] * c).to_radians()
    }

    fn simulate(run: &Run, cfg: DeviationConfig, seed: Option<DeviationCurve>) -> Outcome {
        let motion = motion(run);
        let mut rng = Rng::new(run.seed ^ 0xDE71);
        let mut learner = DeviationLearner::new(cfg, seed);
        let dt = 1.0 / GYRO_HZ;
        let bias = run.bias_err_dps.to_radians();
        // The simulator's default gyro: 0.05 deg/√h.
        let arw_std = (0.05f64 / 60.0).to_radians() / dt.sqrt();
        let n = (run.duration_s * GYRO_HZ) as u64;
        let mut yaw_est = motion.state(0.0).att.z + 3f64.to_radians();
        // From 1 s: the track is defined for t ≥ 0 only, and a line describes t − lag.
        let mut next_line = 1.0123;
        let mut next_course = 0.5;
        let (mut raw_sq, mut cor_sq, mut count) = (0.0, 0.0, 0u64);
        let (mut raw_late, mut cor_late, mut count_late) = (0.0, 0.0, 0u64);
        let (mut delta_sum, mut delta_n) = (0.0, 0u64);
        let mut first_offered_s = None;
        let mut inputs = 0u64;
        let mut poison = |v: f64| {
            inputs += 1;
            match run.nonfinite_every {
                Some(k) if inputs % k == 0 => [f64::NAN, f64::INFINITY][(inputs / k % 2) as usize],
                _ => v,
            }
        };
        let mut in_gap = false;
        for k in 1..=n {
            let t = k as f64 * dt;
            let truth = motion.state(t);
            if let Some(g) = run.gap_at_s {
                if (g..g + 5.0).contains(&t) {
                    in_gap = true;
                    continue;
                }
                if in_gap {
                    in_gap = false;
                    learner.break_reference();
                    // The filter comes out of the gap with its yaw off by a degree.
                    yaw_est = truth.att.z + 1f64.to_radians();
                    next_line = t;
                }
            }
            let rate = truth.att_rate.z + bias + rng.normal() * arw_std;
            learner.on_gyro(poison(rate), dt);
            yaw_est += rate * dt;
            if t >= next_line {
                next_line += 1.0 / COMPASS_HZ;
                let psi_then = motion.state(t - run.lag_s).att.z;
                let step = run
                    .compass_step
                    .filter(|(from, _)| t >= *from)
                    .map_or(0.0, |(_, deg)| deg.to_radians());
                let raw = wrap_pi(
                    psi_then
                        + step
                        + curve_rad(&run.dev_deg, psi_then)
                        + rng.normal() * COMPASS_NOISE_DEG.to_radians(),
                );
                learner.on_heading(poison(raw));
                let lag = learner.lag_s().unwrap_or(FILTER_LATENCY_S);
                let corrected = raw - learner.correction_rad(yaw_est - rate * lag);
                let raw_now = raw + FILTER_LATENCY_S * rate;
                let corrected_now = corrected + lag * rate;
                raw_sq += wrap_pi(raw_now - truth.att.z).powi(2);
                cor_sq += wrap_pi(corrected_now - truth.att.z).powi(2);
                count += 1;
                yaw_est += wrap_pi(corrected_now - yaw_est) / 200.0;
                if t > run.duration_s / 2.0 {
                    raw_late += wrap_pi(raw_now - truth.att.z).powi(2);
                    cor_late += wrap_pi(corrected_now - truth.att.z).powi(2);
                    count_late += 1;
                    if let Some(h) = learner.heading_rad() {
                        delta_sum += wrap_pi(h - truth.att.z);
                        delta_n += 1;
                    }
                }
                if first_offered_s.is_none() && learner.bc_identified() {
                    first_offered_s = Some(t);
                }
            }
            if let Some(speed) = run.course_speed_mps {
                if t >= next_course {
                    next_course += 1.0;
                    let cog = wrap_pi(truth.course_rad + rng.normal() * 0.2f64.to_radians());
                    learner.on_course(poison(cog), speed);
                }
            }
        }
        Outcome {
            learner,
            delta_rad: delta_sum / delta_n.max(1) as f64,
            raw_rms_deg: (raw_sq / count.max(1) as f64).sqrt().to_degrees(),
            corrected_rms_deg: (cor_sq / count.max(1) as f64).sqrt().to_degrees(),
            raw_rms_late_deg: (raw_late / count_late.max(1) as f64).sqrt().to_degrees(),
            corrected_rms_late_deg: (cor_late / count_late.max(1) as f64).sqrt().to_degrees(),
            first_offered_s,
        }
    }

    /// The true (B, C) expressed against the filter's heading ψ + δ, deg.
    fn turned_bc(dev_deg: &[f64; 3], delta_rad: f64) -> (f64, f64) {
        let (sd, cd) = delta_rad.sin_cos();
        (
            dev_deg[1] * cd + dev_deg[2] * sd,
            dev_deg[2] * cd - dev_deg[1] * sd,
        )
    }

    fn test_cfg() -> DeviationConfig {
        DeviationConfig {
            compass_noise_std_deg: COMPASS_NOISE_DEG,
            ..DeviationConfig::default()
        }
    }

    /// Errors (learnt − true) of B, C (deg) and lag (s), with their σ.
    fn errors(o: &Outcome, run: &Run) -> Option<[(f64, f64); 3]> {
        let c = o.learner.curve()?;
        let (b, cc) = turned_bc(&run.dev_deg, o.delta_rad);
        Some([
            (c.b_deg - b, c.std.b_deg),
            (c.c_deg - cc, c.std.c_deg),
            (c.lag_s - run.lag_s, c.std.lag_s),
        ])
    }

    #[test]
    fn learns_b_c_and_lag_on_survey_legs_within_tolerance_and_3_sigma() {
        let cases = [
            ([0.5, 0.8, -0.6], 0.05, "±1°, 0.05 s"),
            ([0.5, 0.8, -0.6], 0.5, "±1°, 0.5 s"),
            ([1.0, 3.0, -2.0], 0.05, "±3.6°, 0.05 s"),
            ([1.0, 3.0, -2.0], 0.5, "±3.6°, 0.5 s"),
        ];
        let seeds = 1..=8u64;
        for (dev, lag, name) in cases {
            let mut outside_3sigma = [0usize; 3];
            let (mut raw, mut cor, mut raw_late, mut cor_late) = (0.0, 0.0, 0.0, 0.0);
            let mut worst = [0.0f64; 3];
            for seed in seeds.clone() {
                let run = Run {
                    dev_deg: dev,
                    lag_s: lag,
                    seed,
                    ..Run::default()
                };
                let o = simulate(&run, test_cfg(), None);
                let e = errors(&o, &run).unwrap_or_else(|| panic!("{name} seed {seed}: no curve"));
                assert!(
                    o.learner.lag_s().is_some(),
                    "{name} seed {seed}: lag not offered"
                );
                for (i, (err, sd)) in e.iter().enumerate() {
                    worst[i] = worst[i].max(err.abs());
                    if err.abs() > 3.0 * sd {
                        outside_3sigma[i] += 1;
                    }
                }
                assert!(
                    e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2,
                    "{name} seed {seed}: {e:?}"
                );
                assert!(e[2].0.abs() <= 0.05, "{name} seed {seed}: {e:?}");
                raw += o.raw_rms_deg.powi(2);
                cor += o.corrected_rms_deg.powi(2);
                raw_late += o.raw_rms_late_deg.powi(2);
                cor_late += o.corrected_rms_late_deg.powi(2);
                assert!(o.corrected_rms_deg < o.raw_rms_deg, "{name} seed {seed}");
                if seed == 1 {
                    println!(
                        "{name} seed 1: B {:+.3}±{:.3}°, C {:+.3}±{:.3}°, lag {:+.4}±{:.4} s (errors), \
                         B and C offered from {:?} s",
                        e[0].0, e[0].1, e[1].0, e[1].1, e[2].0, e[2].1, o.first_offered_s
                    );
                }
            }
            let k = seeds.clone().count() as f64;
            println!(
                "{name}: over {k} seeds of 600 s, worst |error| B {:.3}°, C {:.3}°, lag {:.4} s; \
                 outside 3σ: {outside_3sigma:?}; compass heading yaw RMS raw {:.2}°, corrected {:.2}° \
                 (second half: raw {:.2}°, corrected {:.2}°; A = {}° not corrected without GNSS)",
                worst[0],
                worst[1],
                worst[2],
                (raw / k).sqrt(),
                (cor / k).sqrt(),
                (raw_late / k).sqrt(),
                (cor_late / k).sqrt(),
                dev[0]
            );
            for (i, out) in outside_3sigma.iter().enumerate() {
                assert!(*out <= 1, "{name}: term {i} outside 3σ on {out} seeds");
            }
        }
    }

    #[test]
    fn a_straight_course_offers_no_curve_and_the_compass_passes_through() {
        for seed in 1..=4 {
            let run = Run {
                dev_deg: [1.0, 3.0, -2.0],
                lag_s: 0.5,
                seed,
                straight: true,
                ..Run::default()
            };
            let o = simulate(&run, test_cfg(), None);
            assert_eq!(o.first_offered_s, None, "seed {seed}");
            assert!(o.learner.curve().is_none(), "seed {seed}");
            for deg in (0..360).step_by(15) {
                let h = f64::from(deg).to_radians();
                assert_eq!(o.learner.correction_rad(h), 0.0);
                assert_eq!(o.learner.extra_variance_rad2(h), 0.0);
            }
            // The wave yaw alone shows the lag (the compass trails the gyro's wiggles); that is
            // no deviation, and it is right.
            if let Some(lag) = o.learner.lag_s() {
                assert!((lag - 0.5).abs() < 0.05, "seed {seed}: lag {lag}");
            }
        }
    }

    #[test]
    fn zero_deviation_learns_about_zero_and_does_not_worsen_the_compass() {
        for seed in 1..=4 {
            let run = Run {
                seed,
                ..Run::default()
            };
            let o = simulate(&run, test_cfg(), None);
            let c = o.learner.curve().expect("a curve after 600 s of survey");
            assert!(
                c.b_deg.abs() < 0.1 && c.c_deg.abs() < 0.1,
                "seed {seed}: {c:?}"
            );
            assert!(
                o.corrected_rms_deg <= o.raw_rms_deg * 1.02,
                "seed {seed}: raw {:.3}°, corrected {:.3}°",
                o.raw_rms_deg,
                o.corrected_rms_deg
            );
            if seed == 1 {
                println!(
                    "zero deviation, seed 1: B {:+.3}°, C {:+.3}°; compass yaw RMS raw {:.3}°, \
                     corrected {:.3}°",
                    c.b_deg, c.c_deg, o.raw_rms_deg, o.corrected_rms_deg
                );
            }
        }
    }

    #[test]
    fn a_gap_breaks_the_gyro_heading_but_keeps_the_curve() {
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            lag_s: 0.5,
            gap_at_s: Some(300.0),
            ..Run::default()
        };
        let o = simulate(&run, test_cfg(), None);
        let counters = o.learner.counters();
        assert!(counters.reference_breaks >= 1, "{counters:?}");
        assert_eq!(counters.numerical_resets, 0);
        let e = errors(&o, &run).expect("curve kept across the gap");
        assert!(e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2, "{e:?}");
        assert!(e[2].0.abs() <= 0.05, "{e:?}");
        // The break itself: c0 and c1 unknown again, B and C as they were.
        let mut l = o.learner.clone();
        let before = l.p;
        l.break_reference();
        assert_eq!(l.p[(I_C0, I_C0)], l.p_seed[(I_C0, I_C0)]);
        assert_eq!(l.p[(I_C0, I_B)], 0.0);
        assert_eq!(l.p[(I_B, I_B)], before[(I_B, I_B)]);
        assert_eq!(l.p[(I_L, I_C)], before[(I_L, I_C)]);
        assert_eq!(l.curve(), o.learner.curve());
        // No heading is used until there is gyro history to look the lag up in.
        let unreferenced = l.counters().headings_unreferenced;
        l.on_heading(0.1);
        assert_eq!(l.counters().headings_unreferenced, unreferenced + 1);
    }

    #[test]
    fn a_wrong_seed_is_corrected_and_a_confident_one_is_used_at_once() {
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            lag_s: 0.5,
            ..Run::default()
        };
        let wrong = DeviationCurve {
            a_deg: None,
            b_deg: 1.0,
            c_deg: 0.0,
            lag_s: 0.1,
            std: DeviationStd {
                a_deg: None,
                b_deg: 1.0,
                c_deg: 1.0,
                lag_s: 0.1,
            },
        };
        let o = simulate(&run, test_cfg(), Some(wrong));
        let e = errors(&o, &run).expect("curve");
        assert!(e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2, "{e:?}");
        assert!(e[2].0.abs() <= 0.05, "{e:?}");

        // A confident seed is offered before any turn, and kept on a straight course.
        let right = DeviationCurve {
            b_deg: 3.0,
            c_deg: -2.0,
            lag_s: 0.5,
            std: DeviationStd {
                a_deg: None,
                b_deg: 0.1,
                c_deg: 0.1,
                lag_s: 0.02,
            },
            ..wrong
        };
        let fresh = DeviationLearner::new(test_cfg(), Some(right));
        assert!(fresh.curve().is_some_and(|c| (c.b_deg - 3.0).abs() < 1e-9));
        assert_eq!(fresh.lag_s(), Some(0.5));
        let h = 1.0f64;
        let want = (3.0 * h.sin() - 2.0 * h.cos()).to_radians();
        assert!((fresh.correction_rad(h) - want).abs() < 1e-12);
        // An hour on a straight course: forgetting alone does not withdraw it.
        let straight = Run {
            straight: true,
            duration_s: 3600.0,
            ..run
        };
        let o = simulate(&straight, test_cfg(), Some(right));
        assert!(
            o.first_offered_s.is_some_and(|t| t < 1.1),
            "offered from the first line: {:?}",
            o.first_offered_s
        );
        let c = o.learner.curve().expect("seed kept");
        assert!(
            (c.b_deg - 3.0).abs() < 0.1 && (c.c_deg + 2.0).abs() < 0.1,
            "{c:?}"
        );
    }

    #[test]
    fn a_seed_with_a_bad_value_is_not_used() {
        let bad = DeviationCurve {
            a_deg: Some(f64::NAN),
            b_deg: 1.0,
            c_deg: 1.0,
            lag_s: 0.1,
            std: DeviationStd {
                a_deg: Some(1.0),
                b_deg: 0.1,
                c_deg: 0.1,
                lag_s: 0.0,
            },
        };
        let l = DeviationLearner::new(test_cfg(), Some(bad));
        assert_eq!(l.counters().seeds_rejected, 1);
        assert!(l.curve().is_none());
        assert_eq!(l.correction_rad(0.3), 0.0);
        // Values no compass has (a state file edited by hand, or from another boat): not
        // used either, each for its own field.
        let fine = DeviationCurve {
            a_deg: Some(2.0),
            ..bad
        };
        let absurd: [(DeviationCurve, &str); 4] = [
            (
                DeviationCurve {
                    b_deg: 400.0,
                    ..fine
                },
                "b_deg",
            ),
            (
                DeviationCurve {
                    a_deg: Some(-21.0),
                    ..fine
                },
                "a_deg",
            ),
            (DeviationCurve { lag_s: 1e6, ..fine }, "lag_s"),
            (
                DeviationCurve {
                    a_deg: None,
                    ..fine
                },
                "std.a_deg",
            ),
        ];
        assert_eq!(fine.check(), Ok(()));
        for (curve, key) in absurd {
            assert_eq!(curve.check().map_err(|e| e.key), Err(key));
            let l = DeviationLearner::new(test_cfg(), Some(curve));
            assert_eq!(l.counters().seeds_rejected, 1, "{key}");
        }
        // A lag σ of 0 (saved with lag learning off) is fine: taken as 1 ms.
        let saved = DeviationCurve {
            a_deg: None,
            std: DeviationStd {
                a_deg: None,
                ..bad.std
            },
            ..bad
        };
        let l = DeviationLearner::new(test_cfg(), Some(saved));
        assert_eq!(l.counters().seeds_rejected, 0);
        assert_eq!(l.p[(I_L, I_L)], 1e-6);
        assert_eq!(l.lag_s(), Some(0.1));
    }

    #[test]
    fn non_finite_inputs_are_counted_and_do_not_poison_the_curve() {
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            lag_s: 0.5,
            nonfinite_every: Some(997),
            ..Run::default()
        };
        let o = simulate(&run, test_cfg(), None);
        let counters = o.learner.counters();
        assert!(counters.nonfinite_inputs > 300, "{counters:?}");
        assert_eq!(counters.numerical_resets, 0);
        assert!(o.learner.x.iter().all(|v| v.is_finite()));
        let e = errors(&o, &run).expect("curve");
        assert!(e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2, "{e:?}");
        assert!(e[2].0.abs() <= 0.05, "{e:?}");
        let mut l = o.learner.clone();
        let x = l.x;
        l.on_gyro(0.1, f64::NAN);
        l.on_gyro(0.1, -1.0);
        l.on_heading(f64::INFINITY);
        l.on_course(0.0, f64::NAN);
        assert_eq!(l.x, x);
        assert_eq!(l.counters().nonfinite_inputs, counters.nonfinite_inputs + 4);
        assert_eq!(l.correction_rad(f64::NAN), 0.0);
    }

    #[test]
    fn a_covariance_gone_non_positive_resets_to_the_seed() {
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            duration_s: 200.0,
            ..Run::default()
        };
        let seed = DeviationCurve {
            a_deg: None,
            b_deg: 2.0,
            c_deg: -1.0,
            lag_s: 0.2,
            std: DeviationStd {
                a_deg: None,
                b_deg: 2.0,
                c_deg: 2.0,
                lag_s: 0.2,
            },
        };
        let mut l = simulate(&run, test_cfg(), Some(seed)).learner;
        assert!(l.curve().is_some());
        l.p[(I_B, I_B)] = -1e-6;
        // Feed gyro so there is history, then one heading: the update finds P invalid.
        for _ in 0..100 {
            l.on_gyro(0.01, 0.002);
        }
        l.on_heading(0.5);
        assert_eq!(l.counters().numerical_resets, 1);
        assert_eq!(l.x[I_B], 2f64.to_radians());
        assert_eq!(l.p[(I_B, I_B)], 2f64.to_radians().powi(2));
        assert!(l.fresh, "the gyro heading starts again");
        assert!(
            l.curve().is_none(),
            "the seed's σ is not small enough to offer"
        );
    }

    #[test]
    fn course_over_ground_gives_a_within_the_crab_bound() {
        let run = Run {
            dev_deg: [2.5, 3.0, -2.0],
            lag_s: 0.2,
            course_speed_mps: Some(2.0),
            ..Run::default()
        };
        // Default: a 2° crab bound; A is learnt but its σ never falls below 2°, so not offered.
        let o = simulate(&run, test_cfg(), None);
        let sd_a = o.learner.p[(I_A, I_A)].sqrt().to_degrees();
        assert!(o.learner.counters().courses_used > 100);
        assert!((1.9..2.1).contains(&sd_a), "σ(A) {sd_a}");
        assert_eq!(o.learner.curve().and_then(|c| c.a_deg), None);
        // A crab bound of 0.3° (no current, no leeway, as on the simulator): A is offered.
        let cfg = DeviationConfig {
            crab_bound_deg: 0.3,
            ..test_cfg()
        };
        for seed in 1..=4 {
            let o = simulate(&Run { seed, ..run }, cfg.clone(), None);
            let c = o.learner.curve().expect("curve");
            let (a, sd) = (c.a_deg.expect("A offered"), c.std.a_deg.unwrap_or(0.0));
            assert!((a - 2.5).abs() <= 3.0 * sd, "seed {seed}: A {a} ± {sd}");
            assert!((a - 2.5).abs() <= 0.5, "seed {seed}: A {a} ± {sd}");
            let e = errors(&o, &run).expect("curve");
            assert!(e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2, "{e:?}");
            if seed == 1 {
                println!(
                    "A from course over ground, crab bound 0.3°, seed 1: A {a:.3} ± {sd:.3}° \
                     (true 2.5); compass yaw RMS raw {:.2}°, corrected {:.2}° (second half \
                     {:.2}° → {:.2}°)",
                    o.raw_rms_deg,
                    o.corrected_rms_deg,
                    o.raw_rms_late_deg,
                    o.corrected_rms_late_deg
                );
            }
        }
        // Too slow for course over ground to mean anything: nothing used.
        let slow = simulate(
            &Run {
                course_speed_mps: Some(0.5),
                ..run
            },
            cfg,
            None,
        );
        assert_eq!(slow.learner.counters().courses_used, 0);
    }

    #[test]
    fn extra_variance_is_the_offered_terms_variance() {
        let seed = DeviationCurve {
            a_deg: Some(1.0),
            b_deg: 2.0,
            c_deg: -1.0,
            lag_s: 0.2,
            std: DeviationStd {
                a_deg: Some(0.5),
                b_deg: 0.1,
                c_deg: 0.2,
                lag_s: 0.01,
            },
        };
        let l = DeviationLearner::new(test_cfg(), Some(seed));
        let h = 0.7f64;
        let want = (0.5f64.powi(2) + (0.1 * h.sin()).powi(2) + (0.2 * h.cos()).powi(2))
            .to_radians()
            .to_radians();
        assert!((l.extra_variance_rad2(h) - want).abs() < 1e-15);
        let want_corr = (1.0 + 2.0 * h.sin() - h.cos()).to_radians();
        assert!((l.correction_rad(h) - want_corr).abs() < 1e-12);
    }

    #[test]
    fn config_validation_names_the_bad_key_and_curve_round_trips() {
        assert_eq!(DeviationConfig::default().validate(), Ok(()));
        type Edit = fn(&mut DeviationConfig);
        let cases: [(Edit, &str); 4] = [
            (|c| c.forgetting_tau_s = 0.0, "forgetting_tau_s"),
            (
                |c| c.compass_noise_std_deg = f64::NAN,
                "compass_noise_std_deg",
            ),
            (|c| c.lag_seed_s = 2.0, "lag_seed_s"),
            (|c| c.crab_bound_deg = -1.0, "crab_bound_deg"),
        ];
        for (edit, key) in cases {
            let mut c = DeviationConfig::default();
            edit(&mut c);
            let err = c.validate().expect_err(key);
            assert_eq!(err.key, key);
            assert!(err.to_string().starts_with(&format!("deviation.{key} = ")));
        }
        let curve = DeviationCurve {
            a_deg: None,
            b_deg: 1.5,
            c_deg: -0.5,
            lag_s: 0.3,
            std: DeviationStd {
                a_deg: None,
                b_deg: 0.05,
                c_deg: 0.06,
                lag_s: 0.002,
            },
        };
        let text = serde_json::to_string(&curve).expect("serialise");
        let back: DeviationCurve = serde_json::from_str(&text).expect("deserialise");
        assert_eq!(back, curve);
    }

    #[test]
    fn a_compass_that_steps_is_gated_then_taken_as_a_new_reference() {
        // A 3° step at 400 s (a ferrous object put down near the compass, say).
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            lag_s: 0.2,
            compass_step: Some((400.0, 3.0)),
            ..Run::default()
        };
        let o = simulate(&run, test_cfg(), None);
        let counters = o.learner.counters();
        assert_eq!(counters.reference_breaks, 1, "{counters:?}");
        assert!(
            (50..80).contains(&counters.headings_rejected),
            "{counters:?}"
        );
        // c0 takes the step. The curve's argument (the compass-implied heading) moved by 3°
        // too, which turns the curve by 3° (0.19° here): B and C follow it.
        let e = errors(&o, &run).expect("curve");
        assert!(e[0].0.abs() <= 0.25 && e[1].0.abs() <= 0.25, "{e:?}");
        assert!(e[2].0.abs() <= 0.05, "{e:?}");
    }

    #[test]
    fn with_lag_learning_off_the_lag_stays_put_and_is_not_offered() {
        let cfg = DeviationConfig {
            learn_lag: false,
            lag_seed_s: 0.05,
            ..test_cfg()
        };
        let run = Run {
            dev_deg: [1.0, 3.0, -2.0],
            lag_s: 0.05,
            ..Run::default()
        };
        let o = simulate(&run, cfg, None);
        assert_eq!(o.learner.lag_s(), None);
        assert_eq!(o.learner.x[I_L], 0.05);
        assert_eq!(o.learner.counters().numerical_resets, 0);
        let e = errors(&o, &run).expect("curve");
        assert!(e[0].0.abs() <= 0.2 && e[1].0.abs() <= 0.2, "{e:?}");
        assert_eq!(e[2].1, 0.0, "the lag's σ is zero: not a state");
    }
}
