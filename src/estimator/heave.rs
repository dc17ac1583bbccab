//! Heave and the sea's periods (docs/model.md §15): the vertical motion of the reference point
//! (the roll/pitch centre, where the lever arm starts) and of up to four output points,
//! **positive up**, with its velocity; the dominant heave, roll and pitch periods; the roll's
//! heel and amplitudes to port and starboard; the significant heave.
//!
//! The vertical acceleration (the specific force at the reference point, turned to the level
//! frame by the filter's roll and pitch, plus gravity) is integrated twice through a
//! sixth-order complementary high-pass: displacement out = (D(s) − a₂s² − a₁s − a₀)/D(s) ×
//! displacement in, with D a Butterworth polynomial of corner ω_c. A constant accelerometer
//! bias or tilt error then leaves no offset, and at a wave of ω ≫ ω_c the error is a gain of
//! a₂ (ω_c/ω)⁴ (7.5 (ω_c/ω)⁴), not a phase lead. The corner follows the heave's own period (`corner_factor`
//! periods), within [`corner_min_s`, `corner_max_s`]. Pure: no I/O, no clock.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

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
    /// Compute heave and the periods at all. Off by default: not yet published, and not yet
    /// within its targets in every sea (docs/model.md §15).
    pub enabled: bool,
    /// The filter's corner period, in heave periods: larger is truer to long waves, noisier.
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
}

impl Default for HeaveConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            corner_factor: 4.5,
            corner_min_s: 10.0,
            corner_max_s: 100.0,
            window_s: 300.0,
            points_m: Vec::new(),
        }
    }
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
        ];
        for (key, v, lo, hi, rule) in ranged {
            if !(lo..=hi).contains(&v) {
                return err(key, v.to_string(), rule);
            }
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
    /// One step of the vertical acceleration `a_up` (m/s²) over `dt`, corner `wc` (rad/s).
    #[inline]
    fn step(&mut self, a_up: f64, dt: f64, wc: f64) {
        // a_k for corner ω_c: the ω_c = 1 coefficients times ω_c^(n−k).
        let mut coef = [0.0; ORDER];
        for (k, c) in coef.iter_mut().enumerate() {
            *c = BW[k] * wc.powi((ORDER - k) as i32);
        }
        let x = &mut self.x;
        let top = a_up - (0..ORDER).map(|k| coef[k] * x[k]).sum::<f64>();
        // Semi-implicit: the highest state first, each lower one from the updated next.
        x[ORDER - 1] += top * dt;
        for k in (0..ORDER - 1).rev() {
            x[k] += x[k + 1] * dt;
        }
    }

    /// N(s) = s^(n−2) + Σ_{k≥3} a_k ω_c^(n−k) s^(k−2): the displacement Σ N_k x_{k+1}.
    fn output(&self, wc: f64, shift: usize) -> f64 {
        let x = &self.x;
        let mut z = x[ORDER - 2 + shift];
        for k in 3..ORDER {
            z += BW[k] * wc.powi((ORDER - k) as i32) * x[k - 2 + shift];
        }
        z
    }

    /// Displacement, m.
    fn z(&self, wc: f64) -> f64 {
        self.output(wc, 0)
    }

    /// Its rate, m/s.
    fn v(&self, wc: f64) -> f64 {
        self.output(wc, 1)
    }
}

/// Zero up-crossings with hysteresis: the mean period over a window, and each cycle's extremes.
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

/// The motion output of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionEstimate {
    /// Heave of the reference point, m, positive up, and its velocity, m/s.
    pub heave_m: f64,
    pub heave_velocity_mps: f64,
    /// Heave of each configured output point, m, positive up.
    pub points_heave_m: Vec<f64>,
    /// Mean zero up-crossing periods over the window, s (None: fewer than three cycles).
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
    /// The corner period the filter runs at, s.
    pub corner_period_s: f64,
    pub status: MotionStatus,
}

/// Heave, periods and amplitudes, fed once per IMU frame.
#[derive(Clone, Debug)]
pub struct HeaveTracker {
    cfg: HeaveConfig,
    filter: HeaveFilter,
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
            cfg,
            filter: HeaveFilter::default(),
            wc,
            started_s: None,
            heave: Crossings::default(),
            roll: Crossings::default(),
            pitch: Crossings::default(),
            heave_ms: 0.0,
            settled_s: None,
            heel_rad: 0.0,
            pitch_mean_rad: 0.0,
            last: None,
        }
    }

    /// Starts again from rest (the attitude was re-initialised, or time jumped): the periods
    /// and the corner found so far are kept.
    pub fn restart(&mut self) {
        self.filter = HeaveFilter::default();
        self.wc = std::f64::consts::TAU / self.cfg.corner_min_s;
        self.started_s = None;
        self.settled_s = None;
        self.heave_ms = 0.0;
        self.last = None;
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
        self.filter.step(a_up, dt, self.wc);
        let w = self.cfg.window_s;
        let z = self.filter.z(self.wc);
        // A running mean until the window is full, then an exponential one.
        let k = (dt / w.min(t - started + dt)).min(1.0);
        self.heel_rad += k * (roll - self.heel_rad);
        self.pitch_mean_rad += k * (pitch - self.pitch_mean_rad);
        self.heave.push(t, z, dt, w);
        self.roll.push(t, roll - self.heel_rad, dt, w);
        self.pitch.push(t, pitch - self.pitch_mean_rad, dt, w);
        let period = self.heave.period_s();
        let target = period.map_or(self.cfg.corner_max_s, |p| {
            (self.cfg.corner_factor * p).clamp(self.cfg.corner_min_s, self.cfg.corner_max_s)
        });
        let target_wc = std::f64::consts::TAU / target;
        self.wc += (target_wc - self.wc) * (dt / CORNER_TAU_S).min(1.0);
        let corner_s = std::f64::consts::TAU / self.wc;
        // A sixth-order Butterworth settles in about 1.5 corner periods.
        let settled = t - started >= 1.5 * corner_s && (self.wc / target_wc - 1.0).abs() < 0.1;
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
            heave_velocity_mps: self.filter.v(self.wc),
            points_heave_m,
            heave_period_s: period,
            roll_period_s: self.roll.period_s(),
            pitch_period_s: self.pitch.period_s(),
            significant_heave_m: 4.0 * self.heave_ms.sqrt(),
            heel_deg: heel.to_degrees(),
            roll_amplitude_port_deg: roll_ext.map(|(_, min)| (-(min + heel)).to_degrees()),
            roll_amplitude_starboard_deg: roll_ext.map(|(max, _)| (max + heel).to_degrees()),
            corner_period_s: corner_s,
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
            corner_min_s: 60.0,
            corner_max_s: 60.0,
            ..HeaveConfig::default()
        };
        let rms = run(cfg, 1200.0, 100.0, |_| (0.0, 0.02));
        assert!(rms < 1e-3, "{rms}");
    }

    #[test]
    fn the_periods_and_amplitudes_are_those_of_the_motion() {
        let mut h = HeaveTracker::new(HeaveConfig::default());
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
        assert!((m.corner_period_s - 36.0).abs() < 1.0, "{m:?}");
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
