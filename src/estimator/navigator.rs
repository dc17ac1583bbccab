//! The estimator's inertial-navigator path (`[estimator] filter = "ins"`, docs/model.md §16):
//! start-up, the sea's pseudo-measurements and their learnt noise, the compass and the GNSS
//! velocity, around the pure navigator (`crate::filter::ins`).
//!
//! The estimator keeps what both filters share: IMU time, units and mounting, plausibility,
//! the status policy and heave. This part owns only what the navigator adds.

use nalgebra::{Matrix3, Vector3};

use super::EstimatorConfig;
use super::bias_memory::{AccelBelief, BiasBelief};
use super::deviation::{DeviationCurve, DeviationStd};
use super::ins_config::InsConfig;
use super::probation::{AttitudeEstimate, BiasEstimate};
use super::yaw_history::YawHistory;
use crate::filter::earth::{EARTH_RATE_RPS, earth_rate_level};
use crate::filter::init::TiltInitializer;
use crate::filter::ins::measure::{antenna_heading, heading, sea, velocity, yaw_and_row};
use crate::filter::ins::state::{I_BA, I_BG, I_DEVIATION, I_LAG, I_THETA, Nominal, quaternion_of};
use crate::filter::ins::strapdown::ImuStep;
use crate::filter::ins::{Ins, InsNoise, Outcome};
use crate::filter::model::wrap_pi;
use crate::filter::model::{Trig, euler_rate_matrix};
use crate::protocol::gnss::{FixMode, GnssReport};

/// Two velocity reports closer than this in IMU time are one epoch's (RMC and VTG of one
/// burst say the same thing), s.
const SAME_EPOCH_S: f64 = 0.05;
/// χ² gate of the sea's joint pseudo-measurement (3 degrees of freedom, 99.9 %).
const SEA_GATE_CHI2: f64 = 16.27;
/// χ² gate of the displacement from the mean track (2 degrees of freedom, 99.9 %): beyond
/// it the track starts again where the hull is.
const TRACK_GATE_CHI2: f64 = 13.82;
/// A GNSS velocity this recent (IMU time, s) replaces the sea's horizontal
/// pseudo-measurements.
const GNSS_FRESH_S: f64 = 2.0;
/// χ² gate of a GNSS velocity (2 or 3 degrees of freedom; the 3-dof 99.9 % quantile).
const GNSS_GATE_CHI2: f64 = 16.27;
/// The velocity history a late GNSS velocity is compared with: one entry this often, s, and
/// this long, s.
const HISTORY_STEP_S: f64 = 0.01;
const HISTORY_S: f64 = 1.0;
/// The history's acceleration is its velocity's change over twice this, s.
const ACCEL_SPAN_S: f64 = 0.05;
/// σ of the yaw before the first heading is applied to it, rad: wide enough that the
/// heading's own σ and its deviation's prior decide what follows (docs/model.md §16.2).
const START_YAW_STD_RAD: f64 = 0.5;
/// A learnt wave σ takes an innovation of at most this many of its σ (a single wild one
/// cannot teach it a storm).
const LEARN_CLIP_SIGMA: f64 = 5.0;

/// Counters of the navigator's measurements.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct NavigatorStats {
    pub sea_updates: u64,
    pub sea_rejected: u64,
    pub gnss_velocity_updates: u64,
    pub gnss_velocity_rejected: u64,
    /// Times the mean track started again at the roll centre (after GNSS aiding, or when
    /// the hull was farther from it than the waves explain).
    pub track_resets: u64,
}

/// A running mean of squared innovations: the variance of what a pseudo-measurement does
/// not model.
#[derive(Clone, Copy, Debug)]
struct Learnt {
    mean_sq: f64,
    floor_sq: f64,
}

impl Learnt {
    fn new(start: f64, floor: f64) -> Self {
        Self {
            mean_sq: start * start,
            floor_sq: floor * floor,
        }
    }

    fn push(&mut self, innovation: f64, dt: f64, tau: f64) {
        let cap = LEARN_CLIP_SIGMA * LEARN_CLIP_SIGMA * self.mean_sq;
        let k = (dt / tau).min(1.0);
        self.mean_sq += (innovation.powi(2).min(cap) - self.mean_sq) * k;
        self.mean_sq = self.mean_sq.max(self.floor_sq);
    }

    fn variance(&self) -> f64 {
        self.mean_sq
    }
}

/// The navigator and what it learns around it.
#[derive(Clone, Debug)]
pub struct Navigator {
    cfg: InsConfig,
    noise: InsNoise,
    g: f64,
    /// The Earth's rate, NED, rad/s, where the latitude is configured.
    earth_n: Option<Vector3<f64>>,
    init: TiltInitializer,
    ins: Option<Ins>,
    /// The roll centre from the IMU, body axes, m (the lever arm, negated).
    centre_arm: Vector3<f64>,
    /// The GNSS antenna from the IMU as configured, or the roll centre, m.
    antenna_arm: Vector3<f64>,
    speed_mps: Option<f64>,
    /// The compass's lag before it is learnt, s.
    compass_latency_s: f64,
    /// The compass's noise variance, rad².
    compass_variance: f64,
    /// Forward, lateral, level, then the displacement from the mean track along and across.
    sea: [Learnt; 5],
    /// The same channels' rate of change (innovation differences over the interval), for
    /// the waves' period: T = 2π σ / σ'.
    sea_rate: [Learnt; 5],
    last_sea_innovation: Option<[f64; 5]>,
    /// Whether the displacement from the mean track was applied last time (if not, the
    /// track starts again before it is).
    track_live: bool,
    gnss_learnt: Learnt,
    since_sea_s: f64,
    last_gnss_velocity_t: f64,
    /// The latest raw body rate (bias not removed), rad/s.
    gyro: Vector3<f64>,
    /// (IMU time, NED velocity) every `HISTORY_STEP_S` over the last `HISTORY_S`.
    history: std::collections::VecDeque<(f64, Vector3<f64>)>,
    /// How far the propagation turned the yaw, for late dual-antenna headings.
    /// Kept once a dual antenna's heading has come (none before: no cost without one).
    yaw_history: Option<YawHistory>,
    stats: NavigatorStats,
    /// The compass deviation curve and lag the next start begins from: the state file's, else
    /// the configured `deviation_seed`, else none (the configured priors).
    deviation_prior: Option<DeviationCurve>,
}

/// A learnt state's σ below this share of its prior's says the data taught it.
const LEARNT_SHARE: f64 = 0.5;

impl Navigator {
    pub fn new(cfg: &EstimatorConfig) -> Self {
        let n = &cfg.noise;
        let ic = cfg.ins;
        let noise = InsNoise {
            gyro_arw: n.gyro_arw_deg_rt_h.to_radians() / 60.0,
            gyro_bias_rw: n.gyro_bias_rw_dps_rt_s.to_radians(),
            accel_vrw: ic.accel_vrw_mps_rt_s,
            accel_bias_rw: ic.accel_bias_rw_mps2_rt_s,
            speed_rw: ic.speed_rw_mps_rt_s,
            surge_std: ic.surge_std_mps2,
            surge_time: ic.surge_time_s,
            current_rw: ic.current_rw_mps_rt_s,
            deviation_rw: ic.deviation_rw_deg_rt_s.to_radians(),
            lag_rw: ic.lag_rw_s_rt_s,
            init_tilt: n.init_tilt_std_deg.to_radians(),
            init_yaw: START_YAW_STD_RAD,
            init_vel: ic.sea_velocity_std_mps.max(1.0),
            init_pos: ic.sea_level_std_m.max(1.0),
            init_bg: n.init_bias_std_dps.to_radians(),
            init_ba: ic.init_accel_bias_std_mps2,
            // A configured speed is where the speed starts, not a lasting measurement: a boat
            // changes speed, and the same number told again at every update would pin the
            // state and make a surge read as tilt.
            init_speed: if cfg.speed_mps.is_some() {
                ic.speed_std_mps
            } else {
                3.0
            },
            init_current: 1.0,
            init_deviation_a: ic.deviation_a_std_deg.to_radians(),
            init_deviation_bc: ic.deviation_bc_std_deg.to_radians(),
            init_lag: ic.lag_std_s,
            init_arm: match cfg.gnss_antenna_m {
                Some(_) => ic.antenna_told_std_m,
                None => ic.antenna_std_m,
            },
            init_delay: ic.gnss_latency_std_s,
            delay_rw: ic.gnss_latency_rw_s_rt_s,
            init_track: ic.sea_displacement_std_m,
            track_rw: ic.track_rw_m_rt_s,
            init_earth_north: if cfg.latitude_deg.is_some() {
                1e-9
            } else {
                0.5 * EARTH_RATE_RPS
            },
            attitude_floor: n.attitude_std_floor_deg.to_radians(),
            bias_floor: n.bias_std_floor_dps.to_radians(),
        };
        Self {
            cfg: ic,
            noise,
            g: cfg.gravity_mps2,
            earth_n: cfg.latitude_deg.map(earth_rate_level),
            init: TiltInitializer::new(cfg.init_window_s),
            ins: None,
            centre_arm: -cfg.lever_arm(),
            antenna_arm: Vector3::from(cfg.gnss_antenna_m.unwrap_or([0.0; 3])) - cfg.lever_arm(),
            speed_mps: cfg.speed_mps,
            compass_latency_s: cfg.compass_latency_s,
            compass_variance: n.compass_variance(),
            sea_rate: [
                Learnt::new(ic.sea_velocity_std_mps, 1e-3),
                Learnt::new(ic.sea_velocity_std_mps, 1e-3),
                Learnt::new(ic.sea_level_std_m, 1e-3),
                Learnt::new(ic.sea_displacement_std_m, 1e-3),
                Learnt::new(ic.sea_displacement_std_m, 1e-3),
            ],
            last_sea_innovation: None,
            track_live: false,
            sea: [
                Learnt::new(ic.sea_velocity_std_mps, ic.sea_velocity_floor_mps),
                Learnt::new(ic.sea_velocity_std_mps, ic.sea_velocity_floor_mps),
                Learnt::new(ic.sea_level_std_m, ic.sea_level_floor_m),
                Learnt::new(ic.sea_displacement_std_m, ic.sea_displacement_floor_m),
                Learnt::new(ic.sea_displacement_std_m, ic.sea_displacement_floor_m),
            ],
            gnss_learnt: Learnt::new(ic.gnss_velocity_std_mps, ic.gnss_velocity_std_mps),
            since_sea_s: 0.0,
            last_gnss_velocity_t: f64::NEG_INFINITY,
            gyro: Vector3::zeros(),
            history: std::collections::VecDeque::new(),
            yaw_history: None,
            stats: NavigatorStats::default(),
            deviation_prior: cfg.deviation_seed.filter(curve_is_usable),
        }
    }

    pub fn stats(&self) -> NavigatorStats {
        self.stats
    }

    /// The navigator, once started.
    pub fn ins(&self) -> Option<&Ins> {
        self.ins.as_ref()
    }

    /// Drops the navigator: the next frames start a new one.
    pub fn restart(&mut self) {
        self.ins = None;
        if let Some(h) = self.yaw_history.as_mut() {
            h.clear();
        }
        self.init.reset();
    }

    /// One sample before the start: the tilt window, then the first heading (rad, and its
    /// age in s, already carried to now). The gyro bias starts from `prior` and the
    /// accelerometer's from `accel_prior` (beliefs learnt before) where given, else at zero
    /// with the configured σ. True when the navigator started.
    pub fn start_up(
        &mut self,
        gyro: &Vector3<f64>,
        accel: Option<&Vector3<f64>>,
        dt: f64,
        heading: Option<f64>,
        prior: Option<&BiasBelief>,
        accel_prior: Option<&AccelBelief>,
    ) -> bool {
        self.gyro = *gyro;
        let Some((roll, pitch)) = self.init.push(gyro, accel, dt) else {
            return false;
        };
        let Some(yaw) = heading else {
            return false;
        };
        let mut x = Nominal::at_rest(quaternion_of(&Vector3::new(roll, pitch, yaw)));
        x.lag = self.compass_latency_s;
        x.arm = self.antenna_arm;
        x.gnss_delay = self.cfg.gnss_latency_s;
        // Without a latitude, the Earth's rate about north is learnt (a body-fixed bias
        // cannot hold it across a turn), from the middle of its range.
        x.earth_north = self.earth_n.map_or(EARTH_RATE_RPS * 0.5f64.sqrt(), |e| e.x);
        if let Some(s) = self.speed_mps {
            x.speed = s;
            x.vel = Vector3::new(s * yaw.cos(), s * yaw.sin(), 0.0);
        }
        let mut ins = Ins::new(
            x,
            self.noise,
            self.g,
            self.earth_n.map_or(0.0, |e| e.z),
            self.cfg.covariance_interval_s,
        );
        if let Some(b) = prior {
            ins.restart_bias(
                &Vector3::from(b.bias_dps).map(f64::to_radians),
                &Vector3::from(b.std_dps).map(f64::to_radians),
            );
        }
        if let Some(a) = accel_prior {
            ins.restart_accel_bias(&a.bias_mps2.into(), &a.std_mps2.into());
        }
        if let Some(c) = &self.deviation_prior {
            let (deviation, lag) = (ins.state().deviation, ins.state().lag);
            let a_std = c.std.a_deg.unwrap_or(self.cfg.deviation_a_std_deg);
            let priors = [
                (
                    I_DEVIATION,
                    c.a_deg.unwrap_or(0.0).to_radians() - deviation.x,
                    a_std.to_radians(),
                ),
                (
                    I_DEVIATION + 1,
                    c.b_deg.to_radians() - deviation.y,
                    c.std.b_deg.to_radians(),
                ),
                (
                    I_DEVIATION + 2,
                    c.c_deg.to_radians() - deviation.z,
                    c.std.c_deg.to_radians(),
                ),
                (I_LAG, c.lag_s - lag, c.std.lag_s),
            ];
            for (i, shift, std) in priors {
                ins.restart_component(i, shift, std);
            }
        }
        // The yaw is the heading's reading: its error is that reading's deviation and noise,
        // so the first heading is applied to a wide yaw (it leaves the yaw where it is and
        // correlates its error with the deviation's). Later headings then average the
        // noise, and do not split their innovation between yaw and deviation.
        if let Some(s) = heading::scalar(ins.state(), yaw, 0.0, self.compass_variance) {
            ins.update(&[s], f64::INFINITY);
        }
        ins.reset_track(&self.centre_arm, self.sea[3].variance());
        self.track_live = true;
        self.ins = Some(ins);
        self.since_sea_s = 0.0;
        true
    }

    /// Integrates one sample (raw body rate with the Earth's, rad/s; specific force, m/s²),
    /// then applies the sea's pseudo-measurements when they are due at IMU time `t`. Returns
    /// whether the sea's update was applied (None: not due).
    pub fn step(
        &mut self,
        gyro: &Vector3<f64>,
        accel: &Vector3<f64>,
        dt: f64,
        t: f64,
    ) -> Option<bool> {
        self.gyro = *gyro;
        let ins = self.ins.as_mut()?;
        let yaw_before = self
            .yaw_history
            .is_some()
            .then(|| yaw_and_row(ins.state()).map(|(y, _)| y))
            .flatten();
        ins.propagate(&ImuStep {
            gyro: *gyro,
            accel: *accel,
            dt,
        });
        let v = ins.state().vel;
        if self
            .history
            .back()
            .is_none_or(|(ht, _)| t - ht >= HISTORY_STEP_S - 1e-9)
        {
            if self.history.len() >= (HISTORY_S / HISTORY_STEP_S) as usize {
                self.history.pop_front();
            }
            self.history.push_back((t, v));
        }
        // The yaw's motion alone (the propagation's), not the updates' corrections.
        if let (Some(h), Some(a)) = (self.yaw_history.as_mut(), yaw_before) {
            if let Some((b, _)) = yaw_and_row(ins.state()) {
                h.push(t, wrap_pi(b - a));
            }
        }
        self.since_sea_s += dt;
        if self.since_sea_s + 0.5 * dt < self.cfg.sea_interval_s {
            return None;
        }
        let interval = self.since_sea_s;
        self.since_sea_s = 0.0;
        // Only when the update is due (not at every frame): the channels' correlation times.
        let corr: [f64; 5] = std::array::from_fn(|i| self.correlation_s(i));
        let var: [f64; 5] = std::array::from_fn(|i| self.sea[i].variance() * corr[i] / interval);
        // With a fresh GNSS velocity only the level holds: the ground velocity is measured,
        // and what the hull does through the water (sway, leeway, a current that turns)
        // would only pull the yaw towards the course. The mean track starts again after.
        let aided = t - self.last_gnss_velocity_t <= GNSS_FRESH_S;
        if !aided && !self.track_live {
            self.restart_track();
        }
        let ins = self.ins.as_mut()?;
        let scalars = sea::scalars(
            ins.state(),
            gyro,
            &self.centre_arm,
            [var[0], var[1], var[2]],
        )?;
        let displacement = sea::displacement(ins.state(), &self.centre_arm, [var[3], var[4]])?;
        let tau = self.cfg.sea_learn_tau_s;
        let now: [f64; 5] = std::array::from_fn(|i| match i {
            0..3 => scalars[i].innovation,
            _ => displacement[i - 3].innovation,
        });
        let learn = if aided { 3 } else { 5 };
        for (l, v) in self.sea.iter_mut().zip(&now).take(learn) {
            l.push(*v, interval, tau);
        }
        if let Some(before) = self.last_sea_innovation {
            for ((l, v), b) in self.sea_rate.iter_mut().zip(&now).zip(&before).take(learn) {
                l.push((v - b) / interval, interval, tau);
            }
        }
        self.last_sea_innovation = Some(now);
        let used = if aided {
            vec![scalars[2]]
        } else {
            scalars.to_vec()
        };
        let applied = matches!(
            ins.update_sparing_heading(&used, SEA_GATE_CHI2),
            Outcome::Applied { .. }
        );
        if applied {
            self.stats.sea_updates += 1;
        } else {
            self.stats.sea_rejected += 1;
        }
        self.track_live = false;
        if !aided {
            let ins = self.ins.as_mut()?;
            // Linearised again after the update above.
            if let Some(d) = sea::displacement(ins.state(), &self.centre_arm, [var[3], var[4]]) {
                self.track_live = matches!(
                    ins.update_sparing_heading(&d, TRACK_GATE_CHI2),
                    Outcome::Applied { .. }
                );
            }
        }
        Some(applied)
    }

    /// Starts the mean track again at the roll centre, its distance from it as uncertain as
    /// the learnt orbit.
    fn restart_track(&mut self) {
        let var = self.sea[3].variance().max(self.sea[4].variance());
        if let Some(ins) = self.ins.as_mut() {
            ins.reset_track(&self.centre_arm, var);
            self.stats.track_resets += 1;
            self.track_live = true;
            self.last_sea_innovation = None;
        }
    }

    /// How long the waves' motion in sea channel `i` stays correlated, s: half the period its
    /// innovations show (2π σ / σ'), at least `sea_correlation_s`.
    fn correlation_s(&self, i: usize) -> f64 {
        let period =
            std::f64::consts::TAU * (self.sea[i].variance() / self.sea_rate[i].variance()).sqrt();
        (0.5 * period).max(self.cfg.sea_correlation_s)
    }

    /// Widens the attitude σ by `var` (rad²) on every axis, and breaks the strapdown's chain
    /// when `gap`: motion that is not known.
    pub fn unknown_motion(&mut self, var: f64, gap: bool) {
        if let Some(ins) = self.ins.as_mut() {
            ins.inflate_attitude(var);
            if gap {
                ins.break_chain();
            }
        }
    }

    /// Widens the attitude σ by `var` (body axes, rad²): a rotation a gyro fault taken as
    /// motion may have made (`GyroGuard::take_doubt`).
    pub fn doubted_motion(&mut self, var: &Matrix3<f64>) {
        if let Some(ins) = self.ins.as_mut() {
            ins.inflate_attitude_by(var);
        }
    }

    /// Widens the yaw's σ by `var` (rad²).
    pub fn inflate_yaw(&mut self, var: f64) {
        if let Some(ins) = self.ins.as_mut() {
            ins.inflate(I_THETA + 2, var);
        }
    }

    /// Widens the compass's constant error (its deviation's A) by `var` (rad²): for a step
    /// in what the compass reads that the gyro did not turn.
    pub fn inflate_compass_offset(&mut self, var: f64) {
        if let Some(ins) = self.ins.as_mut() {
            ins.inflate(I_DEVIATION, var);
        }
    }

    /// The heading rate, rad/s: the yaw's change per unit body rotation times the rate.
    pub fn yaw_rate(&self) -> f64 {
        self.ins.as_ref().map_or(self.gyro.z, |ins| {
            yaw_and_row(ins.state()).map_or(0.0, |(_, row)| {
                row.fixed_rows::<3>(I_THETA).dot(&ins.rate())
            })
        })
    }

    /// A compass heading's innovation (true, as configured corrections make it; its
    /// deviation and lag are the navigator's states) without applying it; None before the
    /// start or with the heading undefined.
    pub fn heading_innovation(&self, heading_rad: f64) -> Option<f64> {
        let ins = self.ins.as_ref()?;
        heading::scalar(ins.state(), heading_rad, self.yaw_rate(), 0.0).map(|s| s.innovation)
    }

    /// A compass heading's innovation and its predicted σ without the reading's noise
    /// (sqrt(H P Hᵀ), rad), without applying it; None before the start.
    pub fn heading_innovation_and_std(&self, heading_rad: f64) -> Option<(f64, f64)> {
        let ins = self.ins.as_ref()?;
        let s = heading::scalar(ins.state(), heading_rad, self.yaw_rate(), 0.0)?;
        let p = ins.covariance_lagged();
        let hph = (s.row.transpose() * p * s.row)[(0, 0)];
        Some((s.innovation, hph.max(0.0).sqrt()))
    }

    /// A compass heading with noise `variance` (rad²), gated at `gate_chi2`.
    pub fn heading(&mut self, heading_rad: f64, variance: f64, gate_chi2: f64) -> Option<Outcome> {
        let rate = self.yaw_rate();
        let ins = self.ins.as_mut()?;
        let s = heading::scalar(ins.state(), heading_rad, rate, variance)?;
        Some(ins.update(&[s], gate_chi2))
    }

    /// How far the yaw turned over the last `latency_s`, rad: from the yaw history, else
    /// the heading rate times it.
    fn yaw_change_over(&self, latency_s: f64) -> f64 {
        self.yaw_history
            .as_ref()
            .and_then(|h| h.change_over(latency_s))
            .unwrap_or_else(|| self.yaw_rate() * latency_s)
    }

    /// A dual-antenna heading's innovation (true, its baseline's offset added; `latency_s`
    /// old) without applying it; None before the start or with the heading undefined.
    pub fn antenna_heading_innovation(&self, heading_rad: f64, latency_s: f64) -> Option<f64> {
        let ins = self.ins.as_ref()?;
        let change = self.yaw_change_over(latency_s);
        antenna_heading::scalar(ins.state(), heading_rad, change, 0.0).map(|s| s.innovation)
    }

    /// A dual-antenna heading `latency_s` old with noise `variance` (rad²), gated at
    /// `gate_chi2`: no deviation or lag states in it.
    pub fn antenna_heading(
        &mut self,
        heading_rad: f64,
        latency_s: f64,
        variance: f64,
        gate_chi2: f64,
    ) -> Option<Outcome> {
        let change = self.yaw_change_over(latency_s);
        self.yaw_history.get_or_insert_with(YawHistory::default);
        let ins = self.ins.as_mut()?;
        let s = antenna_heading::scalar(ins.state(), heading_rad, change, variance)?;
        Some(ins.update_yaw_only(&[s], gate_chi2))
    }

    /// One GNSS report at IMU time `t`: a valid fix's speed and course (and climb) as the
    /// roll centre's velocity.
    pub fn gnss(&mut self, r: &GnssReport, t: f64) -> Option<Outcome> {
        if matches!(r.mode, Some(FixMode::None)) {
            return None;
        }
        let (speed, track) = (r.speed_mps?, r.track_deg?);
        if t - self.last_gnss_velocity_t < SAME_EPOCH_S {
            return None;
        }
        let corr: [f64; 3] = std::array::from_fn(|i| self.correlation_s(i));
        let ins = self.ins.as_mut()?;
        let (s, c) = track.to_radians().sin_cos();
        let rx = r.speed_err_mps.map_or(0.0, |e| (e / 2.0).powi(2));
        let interval = (t - self.last_gnss_velocity_t).clamp(SAME_EPOCH_S, 10.0);
        let weight = (corr[0].max(corr[1]) / interval).max(1.0);
        let var = (self.gnss_learnt.variance() + rx) * weight;
        // The fix is as old as the navigator's GNSS delay says (within the history): what the
        // velocity did since is added to it, and the acceleration then says how a longer or
        // shorter age would change it.
        let delay0 = ins
            .state()
            .gnss_delay
            .clamp(0.0, HISTORY_S - 2.0 * ACCEL_SPAN_S);
        let (then, accel) =
            history_at(&self.history, t - delay0).unwrap_or((ins.state().vel, Vector3::zeros()));
        let since = ins.state().vel - then;
        let age = velocity::Age { accel, delay0 };
        let measured = [
            Some(speed * c + since.x),
            Some(speed * s + since.y),
            r.climb_mps.map(|v| -v + since.z),
        ];
        let scalars = velocity::scalars(ins.state(), &self.gyro, &age, measured, [var; 3]);
        self.last_gnss_velocity_t = t;
        for s in &scalars[..2] {
            self.gnss_learnt
                .push(s.innovation, interval, self.cfg.sea_learn_tau_s);
        }
        // The heading is spared, as by the sea's updates: a velocity sees the yaw only through
        // the horizontal accelerations (mm/s a degree on a straight leg), and the receiver's
        // errors, its age and the antenna's learnt position there pulled the yaw off the
        // compass's curve (0.6° RMS through an outage where the compass alone left 0.09°).
        let out = ins.update_sparing_heading(&scalars, GNSS_GATE_CHI2);
        match out {
            Outcome::Applied { .. } => self.stats.gnss_velocity_updates += 1,
            Outcome::Rejected { .. } => self.stats.gnss_velocity_rejected += 1,
        }
        Some(out)
    }

    /// Adds `var` ((rad/s)², per axis) to the gyro bias's variance: a kept warm bias known
    /// only as well as its probation could check it.
    pub fn inflate_gyro_bias(&mut self, var: &Vector3<f64>) {
        if let Some(ins) = self.ins.as_mut() {
            for (k, v) in var.iter().enumerate() {
                ins.inflate(I_BG + k, *v);
            }
        }
    }

    /// Starts the gyro and accelerometer biases again from zero with the configured σ: the
    /// cold shadow of a navigator started warm.
    pub fn forget_bias(&mut self) {
        if let Some(ins) = self.ins.as_mut() {
            ins.restart_bias(&Vector3::zeros(), &Vector3::repeat(self.noise.init_bg));
            ins.restart_accel_bias(&Vector3::zeros(), &Vector3::repeat(self.noise.init_ba));
        }
    }

    /// The accelerometer bias and its σ (m/s²) once the data have taught it (every axis's
    /// σ under half its prior's), while the navigator runs and is healthy.
    pub fn accel_belief(&self) -> Option<AccelBelief> {
        let ins = self.ins.as_ref().filter(|i| i.is_healthy())?;
        let std = ins.std3(I_BA);
        std.iter()
            .all(|s| *s < LEARNT_SHARE * self.noise.init_ba)
            .then(|| AccelBelief {
                bias_mps2: ins.state().ba.into(),
                std_mps2: std.into(),
            })
    }

    /// The gyro bias and its σ in deg/s, while the navigator runs and is healthy.
    pub fn belief(&self) -> Option<BiasBelief> {
        let ins = self.ins.as_ref().filter(|i| i.is_healthy())?;
        Some(BiasBelief {
            bias_dps: ins.state().bg.map(f64::to_degrees).into(),
            std_dps: ins.std3(I_BG).map(f64::to_degrees).into(),
        })
    }

    /// Starts the next navigator's compass deviation and lag from `curve` (a curve learnt
    /// before a restart) instead of the configured seed; an unusable one is ignored.
    pub fn set_deviation_prior(&mut self, curve: DeviationCurve) {
        if curve_is_usable(&curve) {
            self.deviation_prior = Some(curve);
        }
    }

    /// The compass deviation (A, B, C) and lag as the navigator knows them, with their σ,
    /// once the data have taught B, C or the lag (its σ under half its prior's); None before.
    pub fn deviation_curve(&self) -> Option<DeviationCurve> {
        let ins = self.ins.as_ref().filter(|i| i.is_healthy())?;
        let p = ins.covariance_lagged();
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let bc = self.cfg.deviation_bc_std_deg.to_radians();
        let taught = sd(I_DEVIATION + 1) < LEARNT_SHARE * bc
            || sd(I_DEVIATION + 2) < LEARNT_SHARE * bc
            || sd(I_LAG) < LEARNT_SHARE * self.cfg.lag_std_s;
        if !taught {
            return None;
        }
        let d = ins.state().deviation.map(f64::to_degrees);
        Some(DeviationCurve {
            a_deg: Some(d.x),
            b_deg: d.y,
            c_deg: d.z,
            lag_s: ins.state().lag,
            std: DeviationStd {
                a_deg: Some(sd(I_DEVIATION).to_degrees()),
                b_deg: sd(I_DEVIATION + 1).to_degrees(),
                c_deg: sd(I_DEVIATION + 2).to_degrees(),
                lag_s: sd(I_LAG),
            },
        })
    }

    /// The gyro bias and its covariance, for a probation (None before the start).
    pub fn bias_estimate(&self) -> Option<BiasEstimate> {
        let ins = self.ins.as_ref()?;
        Some(BiasEstimate {
            bias: ins.state().bg,
            covariance: ins
                .covariance_lagged()
                .fixed_view::<3, 3>(I_BG, I_BG)
                .into_owned(),
        })
    }

    /// The attitude and both biases with their joint covariance, for a probation (None
    /// before the start).
    pub fn attitude_estimate(&self) -> Option<AttitudeEstimate> {
        let ins = self.ins.as_ref()?;
        let p = ins.covariance_lagged();
        let at = |k: usize| match k {
            0..3 => I_THETA + k,
            3..6 => I_BG + k - 3,
            _ => I_BA + k - 6,
        };
        Some(AttitudeEstimate {
            rotation: ins.state().rotation(),
            bias: ins.state().bg,
            accel_bias: ins.state().ba,
            covariance: super::probation::Matrix9::from_fn(|r, c| p[(at(r), at(c))]),
        })
    }

    /// Roll, pitch, yaw (rad), their σ (rad), the gyro bias and its σ (rad/s), and the
    /// bias-corrected rate (rad/s); None before the start.
    pub fn estimate(&self) -> Option<NavEstimate> {
        let ins = self.ins.as_ref()?;
        let x = ins.state();
        let att = x.euler();
        let p = ins.covariance_lagged();
        let e = euler_rate_matrix(&Trig::new(att.x, att.y));
        let p_theta = p.fixed_view::<3, 3>(I_THETA, I_THETA).into_owned();
        let cov = e * p_theta * e.transpose();
        Some(NavEstimate {
            attitude: att,
            attitude_std: Vector3::from_fn(|i, _| cov[(i, i)].max(0.0).sqrt()),
            bias: x.bg,
            bias_std: ins.std3(I_BG),
            rate: ins.rate(),
        })
    }
}

/// Whether the navigator can start from `c`: a usable seed whose lag σ is positive (a
/// state's variance must be).
fn curve_is_usable(c: &DeviationCurve) -> bool {
    c.is_usable_seed() && c.std.lag_s > 0.0
}

/// The history's velocity at IMU time `then` (linear between its entries) and its
/// acceleration there (over ±`ACCEL_SPAN_S`); None without two entries about it.
fn history_at(
    history: &std::collections::VecDeque<(f64, Vector3<f64>)>,
    then: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let at = |t: f64| -> Option<Vector3<f64>> {
        let k = history.iter().position(|(ht, _)| *ht >= t)?;
        let (t1, v1) = history[k];
        if k == 0 {
            return (t1 - t < HISTORY_STEP_S).then_some(v1);
        }
        let (t0, v0) = history[k - 1];
        let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        Some(v0 + (v1 - v0) * u)
    };
    let v = at(then)?;
    let (a, b) = (at(then - ACCEL_SPAN_S)?, at(then + ACCEL_SPAN_S)?);
    Some((v, (b - a) / (2.0 * ACCEL_SPAN_S)))
}

/// What the navigator estimates, in the estimator's units (rad, rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavEstimate {
    pub attitude: Vector3<f64>,
    pub attitude_std: Vector3<f64>,
    pub bias: Vector3<f64>,
    pub bias_std: Vector3<f64>,
    pub rate: Vector3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A boat holding its heading, its compass's first line 1° off and the next ones
    /// scattered about the truth: the yaw follows the lines' mean, and its σ still holds the
    /// deviation no turn has taught yet.
    #[test]
    fn the_first_heading_leaves_no_share_of_its_error_to_the_deviation() {
        let cfg = EstimatorConfig {
            latitude_deg: Some(45.0),
            ..EstimatorConfig::default()
        };
        let mut nav = Navigator::new(&cfg);
        let (dt, g, yaw) = (0.005, cfg.gravity_mps2, 0.3);
        // Still on the Earth: the gyro reads its rate in body axes.
        let body = quaternion_of(&Vector3::new(0.0, 0.0, yaw));
        let gyro = body.inverse() * earth_rate_level(45.0);
        let accel = Vector3::new(0.0, 0.0, -g);
        let first = yaw + 1f64.to_radians();
        let mut k = 0;
        while !nav.start_up(&gyro, Some(&accel), dt, Some(first), None, None) {
            k += 1;
            assert!(k < 10_000, "the navigator did not start");
        }
        let mut lcg: u64 = 7;
        for i in 0..12_000 {
            let t = i as f64 * dt;
            nav.step(&gyro, &accel, dt, t);
            if i % 20 == 0 {
                // Uniform in ±0.5° (a fixed linear congruential sequence).
                lcg = lcg.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                let scatter = ((lcg >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.0;
                nav.heading(yaw + f64::to_radians(scatter), 1e-4, f64::INFINITY);
            }
        }
        let e = nav.estimate().unwrap();
        let err = (e.attitude.z - yaw).to_degrees();
        assert!(err.abs() < 0.1, "yaw off by {err:.3}°");
        assert!(e.attitude_std.z.to_degrees() > 2.0, "{:?}", e.attitude_std);
    }
}
