//! The estimator: decoded IMU frames and compass headings in, attitude and bias out.
//!
//! It is the one piece of logic the daemon, the offline replay and the tests all run. It owns
//! the policy around the pure EKF (`crate::filter`): IMU time from the sequence counter
//! (`clock`), units and mounting, Earth-rate removal, lever-arm and turn compensation
//! (`compensation`), adaptive accelerometer noise, χ² gating, start-up, the pitch guard and
//! the published status. It reads no clock: every call carries the host arrival time.

pub mod accel_noise;
pub mod aiding;
pub mod bias_memory;
pub mod clock;
pub mod compensation;
pub mod config;
pub mod consistency;
pub mod declination;
pub mod deviation;
mod gyro_doubt;
pub mod heading;
pub mod heave;
pub mod ins_config;
mod ins_path;
pub mod navigator;
pub mod plausibility;
pub mod probation;
pub mod wave_kf;
pub mod wave_smoother;
pub mod yaw_history;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::filter::earth::earth_rate_body;
use crate::filter::init::TiltInitializer;
use crate::filter::model::STANDARD_GRAVITY;
use crate::filter::status::{self, ConvergenceTracker};
use crate::filter::{Ekf, FilterStatus, UpdateOutcome};
use crate::protocol::ImuSample;
use accel_noise::AccelNoise;
pub use aiding::{Aiding, AidingStats};
use aiding::{GnssAiding, surge_accel};
pub use bias_memory::BiasBelief;
use bias_memory::BiasMemory;
use clock::ImuClock;
use compensation::{LowPass, lever_arm_accel, turn_accel};
pub use config::EstimatorConfig;
use consistency::{InnovationMean, contradicted};
use deviation::DeviationLearner;
pub use heading::{AntennaHeading, HeadingFix, HeadingOrigin};
pub use ins_config::{FilterKind, InsConfig};
use navigator::Navigator;
use plausibility::{GyroGuard, GyroVerdict, accel_plausible};
use probation::{BiasEstimate, Probation, Verdict};
use yaw_history::YawHistory;

/// Earth rate in body axes is refreshed every this many IMU frames (it changes with attitude
/// slowly next to its 7e-5 rad/s size).
const EARTH_REFRESH_FRAMES: u32 = 10;
/// Time constant of the course-rate low-pass for the turn term, s: it takes the sensor noise
/// off the yaw rate; longer lags the turn (3 s left 0.005 deg/s of roll bias error on the sim).
const COURSE_RATE_TAU_S: f64 = 0.1;
/// An IMU gap longer than this is an outage: the motion inside it is unknown, s.
const OUTAGE_S: f64 = 0.01;
/// Angular rate assumed unknown during an outage for the attitude σ it adds (the source report's
/// peak roll rate, Table 1: 60 deg/s, docs/source-report.md §3.3), rad/s.
const OUTAGE_RATE_RPS: f64 = 1.05;
/// An IMU gap longer than this is coasted over (`Ekf::coast`): the tilt held, the yaw moved
/// at the mean yaw rate before it, the attitude σ widened for what is unknown, and the status
/// `degraded` until the accelerometer and compass bring σ back. Shorter gaps are integrated
/// with the sample after them, s.
const LONG_GAP_S: f64 = 0.1;
/// Low-pass time constant of the angular acceleration in the heave's lever-arm term, s.
const HEAVE_ALPHA_TAU_S: f64 = 0.005;
/// Largest σ a long gap adds to roll and pitch: the hull stays within its wave motion, and
/// the accelerometer brings the tilt back from anywhere in it, rad (30°).
const GAP_TILT_STD_MAX_RAD: f64 = 0.52;
/// Yaw rate assumed unknown on top of the rate at the gap's edge (a turn starting or ending
/// inside the gap, the waves' yaw), rad/s (5 deg/s).
const GAP_YAW_RATE_RPS: f64 = 0.087;
/// Time constant of the yaw-rate mean a long gap is coasted with, s.
const YAW_RATE_TAU_S: f64 = 1.0;
/// After a long gap the status is `degraded` for at least this long, and until every
/// attitude σ is back within this factor of its value before the gap (or `GAP_RECOVERED_DEG`).
const GAP_SUSPECT_S: f64 = 1.0;
const GAP_RECOVERED_FACTOR: f64 = 2.0;
const GAP_RECOVERED_DEG: f64 = 0.5;
/// A heading older than this (IMU time) is not used to start the filter, s.
const INIT_HEADING_MAX_AGE_S: f64 = 1.0;
/// Consecutive compass rejections after which the next heading is forced in (a filter that
/// has lost yaw must not gate itself out forever).
const COMPASS_FORCE_AFTER: u32 = 50;
/// Consecutive compass rejections after which the filter's yaw counts as contradicted: its σ
/// is widened to cover the disagreement and the status is `degraded` for a second. Either
/// sensor may be the wrong one; what is certain is that the yaw is not known to the σ claimed.
const COMPASS_CONTRADICTION_RUN: u32 = 3;
/// How long after a contradiction or a held-back gyro step the status stays `degraded`, s.
const SUSPECT_S: f64 = 1.0;
/// How long after a held-back gyro sample the status stays `degraded`, s: what came through
/// around the held samples (a fault's ramp the guard let pass) is judged only by the
/// one-second means of the compass and the accelerometer (`consistency`), which need their
/// whole window after the fault, and a compass line more, to speak.
const GYRO_SUSPECT_S: f64 = 2.0 * consistency::MEAN_TAU_S;
/// The angular acceleration `alpha` low-passed over `HEAVE_ALPHA_TAU_S` into `smoothed`, for
/// the heave's lever-arm term (either filter): differenced at the frame rate it carries the
/// gyro's noise times the rate, which the heave filter would integrate twice.
fn heave_alpha(smoothed: &mut Vector3<f64>, alpha: &Vector3<f64>, dt: f64) -> Vector3<f64> {
    let k = (dt / HEAVE_ALPHA_TAU_S).min(1.0);
    *smoothed += (alpha - *smoothed) * k;
    *smoothed
}

/// The attitude σ the estimate states, rad: the filter's, widened by the doubt a
/// contradiction left (root sum square).
fn published_std_rad(ekf: &Ekf, doubt: &[f64; 3]) -> Vector3<f64> {
    let p = ekf.attitude_std();
    Vector3::from_fn(|i, _| p[i].hypot(doubt[i]))
}

/// Time constant of the fading of a contradiction's doubt, s.
const DOUBT_TAU_S: f64 = 10.0;

/// Counters of what the estimator saw and did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EstimatorStats {
    pub imu_frames: u64,
    pub seq_gaps: u64,
    pub frames_lost: u64,
    pub duplicate_frames: u64,
    pub gyro_invalid_frames: u64,
    pub accel_invalid_frames: u64,
    pub accel_updates: u64,
    pub accel_rejected: u64,
    pub compass_updates: u64,
    pub compass_rejected: u64,
    pub compass_forced: u64,
    /// Gyro axis samples beyond the unit's range (never used).
    pub gyro_out_of_range: u64,
    /// Gyro axis samples held back as a step no hull makes.
    pub gyro_step_rejected: u64,
    /// Steps that persisted and were then taken as real.
    pub gyro_step_accepted: u64,
    /// Accelerometer axis samples beyond the unit's range.
    pub accel_out_of_range: u64,
    /// Times the compass contradicted the filter's yaw: rejected three times running (yaw σ
    /// widened to take the heading), or its one-second mean beyond what σ allows (see
    /// `consistency`). Status `degraded` for a second each.
    pub compass_contradictions: u64,
    /// Times the accelerometer's one-second tilt innovation mean contradicted roll or pitch
    /// (see `consistency`). Status `degraded` for a second each.
    pub accel_contradictions: u64,
    /// IMU gaps longer than the counter's period, found from the host clock (see `clock`).
    pub wrap_gaps: u64,
    /// Times the host clock and the counter did not settle the IMU time after a stall: it may
    /// be off by up to a counter period; the attitude σ was widened for it and the status is
    /// `degraded` until the aiding sensors bring it back.
    pub time_unresolved: u64,
    /// Long IMU gaps coasted over (`LONG_GAP_S`): σ widened, status `degraded` until back.
    pub long_gaps: u64,
    /// Headings not used because their time was not known: the older ones of a read holding
    /// several (a backlog), and those that came while IMU time was unsettled.
    pub compass_untimed: u64,
    pub reinitializations: u64,
    /// Re-initialisations because the filter's state or covariance stopped being a valid
    /// one (non-finite, or a variance ≤ 0): never expected; each is a defect to report.
    pub numerical_reinitializations: u64,
    /// Filters started from a bias carried across a re-initialisation.
    pub carried_bias_starts: u64,
    /// Filters started from a bias handed in by `warm_start` (the daemon's state file).
    pub warm_starts: u64,
    /// Warm or carried biases that the data then contradicted: the filter started cold.
    pub warm_start_rejected: u64,
}

/// Why the filter was last re-initialised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReinitCause {
    /// |pitch| passed `max_pitch_deg` (the Euler singularity guard).
    PitchGuard,
    /// A non-finite state or a covariance diagonal ≤ 0 / non-finite.
    Numerical,
    /// A gyro fault taken as motion tilted the filter, as gravity then said, beyond what it
    /// brings back (`gyro_doubt`).
    GyroFault,
}

/// What the filter looked like when it was re-initialised (for the log).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ReinitRecord {
    pub imu_time_s: f64,
    pub cause: ReinitCause,
    pub attitude_deg: [f64; 3],
    pub bias_dps: [f64; 3],
    /// The covariance diagonal of the attitude (the report's Euler angles, the navigator's
    /// body-frame error) and the gyro bias (rad², (rad/s)²).
    pub covariance_diagonal: [f64; 6],
}

/// The estimate at one IMU frame, in the published units (docs/interface.md §2.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub imu_time_s: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// True heading, [0, 360).
    pub yaw_deg: f64,
    /// Bias-corrected body rates, deg/s.
    pub rate_dps: [f64; 3],
    pub std_deg: [f64; 3],
    pub bias_dps: [f64; 3],
    pub bias_std_dps: [f64; 3],
    pub status: FilterStatus,
    pub converged: bool,
}

/// The estimator state machine.
pub struct Estimator {
    cfg: EstimatorConfig,
    mount: Matrix3<f64>,
    mount_is_identity: bool,
    gyro_scale: f64,
    lever_arm: Option<Vector3<f64>>,
    clock: ImuClock,
    ekf: Option<Ekf>,
    init: TiltInitializer,
    convergence: ConvergenceTracker,
    stats: EstimatorStats,
    imu_time_s: f64,
    /// Last gyro sample (rad/s, body axes, Earth rate removed) and per-axis hold for invalid axes.
    gyro: Vector3<f64>,
    prev_rate: Option<Vector3<f64>>,
    earth_body: Vector3<f64>,
    earth_countdown: u32,
    course_rate: LowPass,
    /// The GNSS receiver's speed and surge for the turn term (see `aiding`).
    gnss: GnssAiding,
    /// What the latest frame's turn term came from.
    aiding: Aiding,
    /// The compass's deviation curve and lag, learnt while the filter is converged
    /// (`learn_deviation`).
    deviation: Option<DeviationLearner>,
    /// Heave, periods and amplitudes (`heave.enabled`).
    heave: Option<heave::HeaveTracker>,
    /// The angular acceleration low-passed for the heave's lever-arm term, rad/s².
    heave_alpha: Vector3<f64>,
    /// Whether the learner was fed at the last frame (it starts a new reference when feeding
    /// resumes).
    deviation_fed: bool,
    /// Whether the learner offered a correction at the last heading: when it starts to, the
    /// yaw and its bias, learnt against the uncorrected compass, are widened (see `on_heading`).
    deviation_offered: bool,
    /// Mean Euler yaw rate (bias-corrected), for coasting over a long gap, rad/s.
    yaw_rate: LowPass,
    /// IMU time may lack whole wraps (the clock's episode is open).
    unsettled: bool,
    /// Recovering from a long gap: since (IMU s) and the σ (rad) each axis must be back to.
    recovery: Option<(f64, Vector3<f64>)>,
    /// The accelerometer's effective noise, learnt from the innovations.
    accel_noise: AccelNoise,
    last_heading: Option<(f64, f64)>,
    last_compass_applied_s: f64,
    compass_reject_run: u32,
    gyro_guard: GyroGuard,
    last_contradiction_s: f64,
    /// IMU time of the last gyro sample out of range or stepping (held back or accepted).
    last_gyro_anomaly_s: f64,
    /// Status `degraded` until this IMU time after a step taken as real.
    step_suspect_until_s: f64,
    /// Running means of the accelerometer's roll and pitch innovation (see `consistency`).
    tilt_mean: [InnovationMean; 2],
    /// Running mean of the compass innovation, and the IMU time of the last heading.
    heading_mean: InnovationMean,
    /// After the navigator took a compass step for a move of the compass's own error: until
    /// when that error keeps walking, and its variance's rate, rad²/s (`ins_path`).
    compass_disturbed: Option<(f64, f64)>,
    last_heading_t: f64,
    /// How far the report filter's propagation turned the yaw, kept once a dual antenna's
    /// heading has come (for the next ones, which are late by their latency).
    yaw_history: Option<YawHistory>,
    /// What a contradicting sensor says the attitude may be off by, per axis, rad: added to
    /// the published σ (not to the filter's P, which would make it follow the contradicting
    /// sensor's error), fading with `DOUBT_TAU_S`.
    doubt: [f64; 3],
    last_accel_applied_s: f64,
    last_gyro_invalid_s: f64,
    /// Snapshots of the healthy filter's bias, carried into the filter after a
    /// re-initialisation.
    memory: BiasMemory,
    /// A belief handed in by `warm_start`, used by the next start.
    warm: Option<BiasBelief>,
    /// An accelerometer bias handed in by `warm_start_accel`, for the navigator's next start.
    warm_accel: Option<bias_memory::AccelBelief>,
    /// The cold shadow that checks a warm or carried bias (see `probation`).
    probation: Option<Probation<Ekf>>,
    last_reinit: Option<ReinitRecord>,
    /// The inertial navigator, in place of `ekf` (`filter = "ins"`).
    nav: Option<Navigator>,
    /// The navigator's cold shadow while its warm or carried bias is on probation.
    nav_probation: Option<Probation<Box<Navigator>>>,
    /// A large gyro doubt, and the check of the attitude against gravity after it.
    fault_watch: Option<gyro_doubt::FaultWatch>,
}

impl Estimator {
    /// A new estimator. The configuration must have passed `validate`.
    pub fn new(cfg: EstimatorConfig) -> Self {
        let mount = cfg.mount();
        let lever = cfg.lever_arm();
        Self {
            mount_is_identity: (mount - Matrix3::identity()).amax() < 1e-15,
            mount,
            gyro_scale: cfg.gyro_scale(),
            lever_arm: (lever.norm() > 0.0).then_some(lever),
            clock: ImuClock::new(cfg.imu_rate_hz),
            ekf: None,
            init: TiltInitializer::new(cfg.init_window_s),
            convergence: ConvergenceTracker::new(cfg.converged_bias_std_dps),
            stats: EstimatorStats::default(),
            imu_time_s: 0.0,
            gyro: Vector3::zeros(),
            prev_rate: None,
            earth_body: Vector3::zeros(),
            earth_countdown: 0,
            course_rate: LowPass::default(),
            gnss: GnssAiding::default(),
            aiding: Aiding::None,
            heave_alpha: Vector3::zeros(),
            heave: cfg
                .heave
                .enabled
                .then(|| heave::HeaveTracker::new(cfg.heave.clone())),
            // The navigator learns the deviation as states of its own.
            deviation: (cfg.learn_deviation && cfg.filter == FilterKind::Report)
                .then(|| deviation_learner(&cfg, cfg.deviation_seed)),
            deviation_fed: false,
            deviation_offered: false,
            yaw_rate: LowPass::default(),
            unsettled: false,
            recovery: None,
            accel_noise: AccelNoise::new(
                accel_noise_floor(&cfg),
                cfg.noise.accel_noise_std_mps2,
                cfg.noise.accel_noise_max_mps2,
            ),
            last_heading: None,
            last_compass_applied_s: 0.0,
            compass_reject_run: 0,
            gyro_guard: GyroGuard::default(),
            last_contradiction_s: f64::NEG_INFINITY,
            last_gyro_anomaly_s: f64::NEG_INFINITY,
            step_suspect_until_s: f64::NEG_INFINITY,
            tilt_mean: [InnovationMean::default(); 2],
            heading_mean: InnovationMean::default(),
            compass_disturbed: None,
            last_heading_t: f64::NEG_INFINITY,
            yaw_history: None,
            doubt: [0.0; 3],
            last_accel_applied_s: 0.0,
            last_gyro_invalid_s: f64::NEG_INFINITY,
            memory: BiasMemory::default(),
            warm: None,
            warm_accel: None,
            probation: None,
            last_reinit: None,
            nav: (cfg.filter == FilterKind::Ins).then(|| Navigator::new(&cfg)),
            nav_probation: None,
            fault_watch: None,
            cfg,
        }
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    pub fn stats(&self) -> EstimatorStats {
        EstimatorStats {
            seq_gaps: self.clock.gaps,
            frames_lost: self.clock.lost_frames,
            duplicate_frames: self.clock.duplicates,
            wrap_gaps: self.clock.wrap_gaps,
            time_unresolved: self.clock.unresolved,
            ..self.stats
        }
    }

    /// IMU time of the latest frame, s since the first.
    pub fn imu_time_s(&self) -> f64 {
        self.imu_time_s
    }

    /// Host arrival minus IMU time of the stream, the least of the last second or so
    /// (`clock::ImuClock::baseline_offset_s`); None before the first frame.
    pub fn host_offset_s(&self) -> Option<f64> {
        self.clock.baseline_offset_s()
    }

    /// Starts the next filter (the first, or the next after a re-initialisation) from
    /// `belief` instead of a zero bias with the prior σ: a bias learnt before a restart.
    /// An unusable belief (non-finite, σ ≤ 0) is ignored.
    pub fn warm_start(&mut self, belief: BiasBelief) {
        if belief.is_usable() {
            self.warm = Some(belief);
        }
    }

    /// Starts the next navigator's accelerometer bias from `belief` (the state file's)
    /// instead of zero with the prior σ. Ignored by the report's filter, which has none, and
    /// when unusable.
    pub fn warm_start_accel(&mut self, belief: bias_memory::AccelBelief) {
        if self.nav.is_some() && belief.is_usable() {
            self.warm_accel = Some(belief);
        }
    }

    /// The navigator's accelerometer bias and σ once the data have taught it (None with the
    /// report's filter).
    pub fn accel_belief(&self) -> Option<bias_memory::AccelBelief> {
        self.nav.as_ref()?.accel_belief()
    }

    /// The current bias and its σ, while the filter runs and is healthy.
    pub fn bias_belief(&self) -> Option<BiasBelief> {
        if let Some(nav) = &self.nav {
            return nav.belief();
        }
        let ekf = self.ekf.as_ref().filter(|e| e.is_healthy())?;
        Some(belief_of(ekf))
    }

    /// Re-initialisations so far (cheap: the filter thread asks every frame).
    pub fn reinitializations(&self) -> u64 {
        self.stats.reinitializations
    }

    /// The state at the latest re-initialisation, if any.
    pub fn last_reinit(&self) -> Option<&ReinitRecord> {
        self.last_reinit.as_ref()
    }

    /// The report's filter, once started (None with `filter = "ins"`).
    pub fn ekf(&self) -> Option<&Ekf> {
        self.ekf.as_ref()
    }

    /// Whether a filter (either kind) has started and runs.
    pub fn running(&self) -> bool {
        self.ekf.is_some() || self.nav.as_ref().is_some_and(|n| n.ins().is_some())
    }

    /// The filter behind the estimate.
    pub fn filter_kind(&self) -> FilterKind {
        self.cfg.filter
    }

    /// The navigator's measurement counters (None with the report's filter).
    pub fn navigator_stats(&self) -> Option<navigator::NavigatorStats> {
        self.nav.as_ref().map(Navigator::stats)
    }

    /// Feeds one decoded IMU sample that arrived at host time `arrival_s` (monotonic).
    /// Returns the sample's IMU time, or None for a duplicate.
    pub fn on_imu(&mut self, frame: &ImuSample, arrival_s: f64) -> Option<f64> {
        self.on_imu_stamped(frame, arrival_s, true)
    }

    /// `on_imu` for a frame whose host time may be untrustworthy for outage detection
    /// (`trust_host` false: it came in a backlog read).
    pub fn on_imu_stamped(
        &mut self,
        frame: &ImuSample,
        arrival_s: f64,
        trust_host: bool,
    ) -> Option<f64> {
        let step = self
            .clock
            .on_counter(frame.counter, arrival_s, trust_host)?;
        self.stats.imu_frames += 1;
        self.imu_time_s = step.imu_time_s;
        self.unsettled = step.unsettled;
        let period = 1.0 / self.cfg.imu_rate_hz;
        let dt = step.ticks.max(1) as f64 * period;

        // Units, mounting; an invalid gyro axis holds its last value, never the bad one.
        let raw_g = Vector3::new(
            frame.gyro[0] as f64,
            frame.gyro[1] as f64,
            frame.gyro[2] as f64,
        );
        let raw_a = Vector3::new(
            frame.accel_g[0] as f64,
            frame.accel_g[1] as f64,
            frame.accel_g[2] as f64,
        );
        // Plausibility in the IMU's own axes: beyond the range, or a step no hull makes.
        let imu_rate = raw_g * self.gyro_scale;
        let plaus = self.cfg.plausibility;
        let mut held = false;
        let mut gyro_valid = [true; 3];
        for (i, valid) in gyro_valid.iter_mut().enumerate() {
            if !frame.gyro_valid[i] {
                *valid = false;
                continue;
            }
            match self.gyro_guard.check(&plaus, i, imu_rate[i], dt) {
                GyroVerdict::Accepted => {}
                GyroVerdict::OutOfRange => {
                    self.stats.gyro_out_of_range += 1;
                    *valid = false;
                }
                GyroVerdict::Step => {
                    self.stats.gyro_step_rejected += 1;
                    *valid = false;
                }
                GyroVerdict::StepAccepted => {
                    self.stats.gyro_step_accepted += 1;
                    self.step_suspect_until_s = self.imu_time_s + STEP_SUSPECT_S;
                    self.last_gyro_anomaly_s = self.imu_time_s;
                }
            }
            if !*valid {
                held = true;
                self.last_gyro_anomaly_s = self.imu_time_s;
            }
        }
        // What a rate taken after a hold may have turned, if it was the fault's (IMU axes).
        let doubt = self.gyro_guard.take_doubt();
        let turned = self.gyro_guard.turned();
        let mut accel_valid = frame.accel_valid;
        for (i, valid) in accel_valid.iter_mut().enumerate() {
            if *valid && !accel_plausible(&plaus, raw_a[i]) {
                self.stats.accel_out_of_range += 1;
                *valid = false;
            }
        }
        let gyro_ok = gyro_valid.iter().all(|v| *v);
        let accel_ok = accel_valid.iter().all(|v| *v);
        let mut gyro = self.to_body(&imu_rate);
        if !gyro_ok {
            self.stats.gyro_invalid_frames += 1;
            self.last_gyro_invalid_s = self.imu_time_s;
            if self.mount_is_identity {
                for i in 0..3 {
                    if !gyro_valid[i] {
                        gyro[i] = self.gyro[i] + self.earth_body[i];
                    }
                }
            } else {
                // Rotated axes mix: an invalid axis spoils all three body axes.
                gyro = self.gyro + self.earth_body;
            }
        }
        if !accel_ok {
            self.stats.accel_invalid_frames += 1;
        }
        let accel = self.to_body(&(raw_a * STANDARD_GRAVITY));
        let accel_valid = if self.mount_is_identity || accel_ok {
            accel_valid
        } else {
            [false; 3]
        };

        // Earth rate from the current attitude.
        if let (Some(lat), Some(ekf)) = (self.cfg.latitude_deg, &self.ekf) {
            if self.earth_countdown == 0 {
                self.earth_body = earth_rate_body(lat, &ekf.attitude());
                self.earth_countdown = EARTH_REFRESH_FRAMES;
            }
            self.earth_countdown -= 1;
        }
        let gyro = gyro - self.earth_body;
        self.gyro = gyro;
        let fault_restart = self.gyro_fault_restart(&turned, &gyro, dt, &accel, accel_ok);
        if self.nav.is_some() {
            if fault_restart {
                self.restart_navigator(ReinitCause::GyroFault);
            }
            // The navigator turns its frame with the Earth itself: `earth_body` stays zero.
            let unknown = ins_path::UnknownMotion {
                held,
                unresolved: step.unresolved,
                doubt: self.doubt_in_body(&doubt),
            };
            self.ins_frame(&gyro, &accel, accel_ok, &unknown, dt);
            return Some(self.imu_time_s);
        }

        if fault_restart && self.ekf.is_some() {
            self.restart(ReinitCause::GyroFault);
        }
        let Some(ekf) = self.ekf.as_mut() else {
            self.start_up(&gyro, accel_ok.then_some(&accel), dt);
            return Some(self.imu_time_s);
        };

        // A long gap is coasted over, and the sample after it integrated over its own period.
        let gap = dt - period;
        let long = gap > LONG_GAP_S || step.unresolved;
        let dt = if long {
            let wrap_s = if step.unresolved {
                self.clock.wrap() as f64 * period
            } else {
                0.0
            };
            let (d_att, var) = gap_motion(
                self.yaw_rate.value(),
                &ekf.euler_rates(&gyro),
                gap.max(0.0),
                wrap_s,
            );
            let before = ekf.attitude_std();
            ekf.coast(&d_att, &var, gap);
            if let Some(p) = self.probation.as_mut() {
                p.shadow.coast(&d_att, &var, gap);
            }
            self.stats.long_gaps += u64::from(gap > LONG_GAP_S);
            let mut limit =
                before.map(|s| (GAP_RECOVERED_FACTOR * s).max(GAP_RECOVERED_DEG.to_radians()));
            // A gap while still recovering from one (the counter's part of a long gap, then
            // the wraps the host clock found) keeps the σ from before the first.
            if let Some((_, earlier)) = self.recovery {
                limit = limit.inf(&earlier);
            }
            self.recovery = Some((self.imu_time_s, limit));
            // The means of the innovations before the gap say nothing of the state after it.
            self.tilt_mean = [InnovationMean::default(); 2];
            self.heading_mean = InnovationMean::default();
            if let Some(h) = self.yaw_history.as_mut() {
                h.clear();
            }
            period
        } else {
            dt
        };
        let yaw_before = ekf.attitude().z;
        ekf.predict(&gyro, dt);
        if let Some(h) = self.yaw_history.as_mut() {
            h.push(
                self.imu_time_s,
                crate::filter::model::wrap_pi(ekf.attitude().z - yaw_before),
            );
        }
        if let Some(p) = self.probation.as_mut() {
            p.shadow.predict(&gyro, dt);
        }
        // The motion in a held-back sample, or in an outage, is unknown: each widens the
        // attitude σ by what the largest expected rate would turn in the time.
        let unknown = u8::from(held) + u8::from(dt > OUTAGE_S);
        if unknown > 0 {
            let var = f64::from(unknown) * (OUTAGE_RATE_RPS * dt).powi(2);
            ekf.inflate_attitude(var);
            if let Some(p) = self.probation.as_mut() {
                p.shadow.inflate_attitude(var);
            }
        }
        if dt > OUTAGE_S || long {
            self.prev_rate = None;
        }
        let euler = ekf.euler_rates(&gyro);
        self.yaw_rate.update(euler.z, dt, YAW_RATE_TAU_S);
        // The learner integrates the gyro heading only while the bias is known and the gyro
        // above suspicion: a bias still moving would bend the heading it fits the compass
        // against, and a gyro fault taken into it would teach it a curve that hides the fault
        // from the compass. Feeding resumes on a new reference.
        if let Some(d) = self.deviation.as_mut() {
            let t = self.imu_time_s;
            let feed = self.convergence.converged()
                && !long
                && !self.unsettled
                && self.recovery.is_none()
                && t - self.last_gyro_anomaly_s > SUSPECT_S
                && t - self.last_gyro_invalid_s > GYRO_SUSPECT_S
                && t >= self.step_suspect_until_s;
            if feed {
                if !self.deviation_fed {
                    d.break_reference();
                }
                d.on_gyro(euler.z, dt);
            }
            self.deviation_fed = feed;
        }

        let rate = ekf.corrected_rate(&gyro);
        let mut known = Vector3::zeros();
        // The heave's lever-arm term takes the angular acceleration low-passed (`heave_alpha`).
        let mut heave_lever = Vector3::zeros();
        if let Some(r) = &self.lever_arm {
            let alpha = self.prev_rate.map_or(Vector3::zeros(), |p| (rate - p) / dt);
            known += lever_arm_accel(&rate, &alpha, r);
            if self.heave.is_some() {
                heave_lever = (alpha - heave_alpha(&mut self.heave_alpha, &alpha, dt)).cross(r);
            }
        }
        self.prev_rate = Some(rate);
        let horizontal = self.gnss.horizontal(self.imu_time_s, self.cfg.speed_mps);
        self.aiding = horizontal.aiding;
        if let Some(v) = horizontal.speed_mps {
            let course_rate = self.course_rate.update(euler.z, dt, COURSE_RATE_TAU_S);
            known += turn_accel(v, course_rate, ekf.trig());
        }
        if horizontal.surge_mps2 != 0.0 {
            known += surge_accel(horizontal.surge_mps2, ekf.trig());
        }
        let y = accel - known;
        let g = self.cfg.gravity_mps2;
        // The innovation before the update: it teaches the noise and checks the tilt.
        // While IMU time is unsettled or the attitude is coming back from a gap, the
        // innovations are the state's error, not the sensor's: neither learnt nor judged.
        let judge = !self.unsettled && self.recovery.is_none();
        let nu = accel_ok.then(|| y - crate::filter::model::gravity_specific_force(ekf.trig(), g));
        if let Some(nu) = nu.as_ref().filter(|_| judge) {
            self.accel_noise.push(nu, dt);
        }
        let var = self.cfg.noise.accel_variance_from(
            self.accel_noise.variance(),
            (y.norm() - g).abs(),
            rate.norm(),
        );
        let fade = (-dt / DOUBT_TAU_S).exp();
        for d in &mut self.doubt {
            *d *= fade;
        }
        if let Some(nu) = nu.filter(|_| judge) {
            // Does the accelerometer, on average over the last second, contradict the tilt?
            let std = ekf.attitude_std();
            let mut contradiction = 0.0f64;
            for (axis, (mean, innovation)) in self
                .tilt_mean
                .iter_mut()
                .zip([-nu.y / g, nu.x / g])
                .enumerate()
            {
                if let Some(by) = mean.push(innovation, dt, var / (g * g), std[axis]) {
                    contradiction = contradiction.max(by);
                    self.stats.accel_contradictions += 1;
                }
            }
            if contradiction > 0.0 {
                let t = self.imu_time_s;
                contradicted(
                    ekf,
                    &mut self.doubt,
                    contradiction,
                    t - self.last_gyro_anomaly_s,
                );
                self.last_contradiction_s = t;
            }
        }
        if accel_valid.iter().any(|v| *v) {
            let gate = self.cfg.noise.accel_gate_chi2;
            if let Some(p) = self.probation.as_mut() {
                p.shadow.update_accel(&y, accel_valid, var, g, gate);
            }
            match ekf.update_accel(&y, accel_valid, var, g, gate) {
                UpdateOutcome::Applied { .. } => {
                    self.stats.accel_updates += 1;
                    self.last_accel_applied_s = self.imu_time_s;
                }
                UpdateOutcome::Rejected { .. } => self.stats.accel_rejected += 1,
            }
        }

        let pitch_limit = self.cfg.max_pitch_deg.to_radians();
        if !ekf.is_healthy() {
            self.restart(ReinitCause::Numerical);
        } else if ekf.attitude().y.abs() > pitch_limit {
            self.restart(ReinitCause::PitchGuard);
        } else {
            self.judge_probation();
            let Some(ekf) = self.ekf.as_ref() else {
                return Some(self.imu_time_s);
            };
            if let Some((since, limit)) = self.recovery {
                let std = ekf.attitude_std();
                if self.imu_time_s - since >= GAP_SUSPECT_S && (0..3).all(|i| std[i] <= limit[i]) {
                    self.recovery = None;
                }
            }
            let max_std = ekf.bias_std().amax().to_degrees();
            self.convergence.update(max_std);
            self.memory.offer(self.imu_time_s, || Some(belief_of(ekf)));
            self.feed_heave(&(y + heave_lever), dt, long, accel_ok);
        }
        Some(self.imu_time_s)
    }

    /// Hands the heave (when on) this frame's specific force `f` (body axes, m/s², its lever-arm
    /// terms applied), with the attitude, its σ and its trust from the estimate as published
    /// (on probation its σ covers the shadow's too), built once for the frame. A long gap
    /// restarts it; a frame whose accelerometer is not usable is not pushed.
    fn feed_heave(&mut self, f: &Vector3<f64>, dt: f64, long: bool, accel_ok: bool) {
        if self.heave.is_none() {
            return;
        }
        let Some(e) = self.estimate() else { return };
        let g = self.cfg.gravity_mps2;
        let Some(h) = self.heave.as_mut() else { return };
        if long {
            h.restart();
        }
        if accel_ok {
            let trusted = matches!(e.status, FilterStatus::Converging | FilterStatus::Converged);
            h.set_tilt_std(e.std_deg[0].to_radians().hypot(e.std_deg[1].to_radians()));
            let att = [e.roll_deg.to_radians(), e.pitch_deg.to_radians()];
            h.push(e.imu_time_s, dt, &[f.x, f.y, f.z], att, g, trusted);
        }
    }

    /// Feeds one compass heading (true, deg) that arrived while the IMU was at the latest frame.
    pub fn on_heading(&mut self, true_heading_deg: f64) {
        self.on_heading_fix(HeadingFix::compass(true_heading_deg));
    }

    /// Feeds one true heading that arrived while the IMU was at the latest frame, weighed as
    /// its source's kind says (`heading`).
    pub fn on_heading_fix(&mut self, fix: HeadingFix) {
        let HeadingFix {
            true_deg: true_heading_deg,
            origin,
        } = fix;
        if !true_heading_deg.is_finite() {
            return;
        }
        if self.unsettled && self.running() {
            // Which IMU frame it belongs to is not known until IMU time is settled.
            self.stats.compass_untimed += 1;
            return;
        }
        let raw = true_heading_deg.to_radians();
        if self.nav.is_some() {
            self.ins_heading(raw, origin);
            return;
        }
        let n = &self.cfg.noise;
        // The learnt deviation and lag (none until identified, docs/model.md §14): the
        // correction is the curve at the heading of the reading's instant. A dual antenna's
        // heading has none: its own σ and latency.
        let mut newly_offered = None;
        let antenna = match origin {
            HeadingOrigin::Antenna(a) => Some(a),
            HeadingOrigin::Compass => None,
        };
        if antenna.is_some() && self.yaw_history.is_none() {
            self.yaw_history = Some(YawHistory::default());
        }
        let (heading, compass_var, latency) =
            match (antenna, self.deviation.as_mut(), self.ekf.as_ref()) {
                (Some(a), _, _) => (raw, a.std_deg.to_radians().powi(2), a.latency_s),
                (None, Some(d), Some(ekf)) => {
                    if self.deviation_fed {
                        d.on_heading(raw);
                    }
                    let lag = d.lag_s().unwrap_or(self.cfg.compass_latency_s);
                    let at = ekf.attitude().z - ekf.euler_rates(&self.gyro).z * lag;
                    let offered = d.curve();
                    if !self.deviation_offered {
                        newly_offered = offered;
                    }
                    self.deviation_offered = offered.is_some();
                    let var = n.compass_variance() + d.extra_variance_rad2(at);
                    (raw - d.correction_rad(at), var, lag)
                }
                _ => (raw, n.compass_variance(), self.cfg.compass_latency_s),
            };
        if let (Some(c), Some(e)) = (newly_offered, self.ekf.as_mut()) {
            // The yaw and its bias were learnt against a compass off by up to the curve's
            // amplitude, which changed sign over each turn: widen both by what that could have
            // left in them (the amplitude; the amplitude over a turn).
            let amp = c.b_deg.hypot(c.c_deg).to_radians();
            e.inflate_attitude_axis(2, amp * amp);
            e.inflate_bias_axis(2, (amp / DEVIATION_TURN_S).powi(2));
        }
        self.last_heading = Some((heading, self.imu_time_s));
        let Some(ekf) = self.ekf.as_mut() else {
            return;
        };
        let v = crate::filter::model::wrap_pi(heading - ekf.attitude().z);
        if self.compass_reject_run + 1 >= COMPASS_CONTRADICTION_RUN {
            // Widen yaw σ by the disagreement before this heading is judged.
            let before = ekf.attitude_std().z;
            if v.abs() > 3.0 * before {
                ekf.inflate_attitude_axis(2, v * v);
                self.stats.compass_contradictions += 1;
                self.last_contradiction_s = self.imu_time_s;
            }
        }
        // Does the compass, on average over the last second, contradict the yaw? (Not while
        // the yaw is coming back from a gap.)
        let dt = (self.imu_time_s - self.last_heading_t).clamp(0.0, consistency::MEAN_TAU_S);
        self.last_heading_t = self.imu_time_s;
        let std = ekf.attitude_std().z;
        let judged = self.recovery.is_none();
        if let Some(by) = judged
            .then(|| self.heading_mean.push(v, dt, compass_var, std))
            .flatten()
        {
            let since = self.imu_time_s - self.last_gyro_anomaly_s;
            contradicted(ekf, &mut self.doubt, by, since);
            self.stats.compass_contradictions += 1;
            self.last_contradiction_s = self.imu_time_s;
        }
        let force = self.compass_reject_run >= COMPASS_FORCE_AFTER;
        let gate = if force {
            f64::INFINITY
        } else {
            n.compass_gate_chi2
        };
        // A dual antenna's heading is compared with the yaw of its instant (the turning since
        // from the history, else the heading rate times its latency) and corrects only the
        // yaw and the bias about the vertical.
        let gyro = self.gyro;
        let yaw_change = antenna.map(|_| {
            self.yaw_history
                .as_ref()
                .and_then(|h| h.change_over(latency))
                .unwrap_or_else(|| ekf.euler_rates(&gyro).z * latency)
        });
        let update = |f: &mut Ekf, gate: f64| match yaw_change {
            Some(change) => f.update_heading_yaw_only(heading, change, compass_var, gate),
            None => f.update_heading(heading, latency, &gyro, compass_var, gate),
        };
        if let Some(p) = self.probation.as_mut() {
            update(&mut p.shadow, n.compass_gate_chi2);
        }
        let out = update(ekf, gate);
        match out {
            UpdateOutcome::Applied { .. } => {
                self.stats.compass_updates += 1;
                if force {
                    self.stats.compass_forced += 1;
                }
                self.compass_reject_run = 0;
                self.last_compass_applied_s = self.imu_time_s;
            }
            UpdateOutcome::Rejected { .. } => {
                self.stats.compass_rejected += 1;
                self.compass_reject_run += 1;
            }
        }
    }

    /// One report of the GNSS receiver, arrived while the IMU was at the latest frame: its
    /// speed over ground aids the turn term (see `aiding`), once it passes the hull's limits
    /// (`GnssAiding::screen`).
    pub fn on_gnss(&mut self, report: &crate::protocol::gnss::GnssReport) {
        let report = &self
            .gnss
            .screen(report, self.imu_time_s, &self.cfg.plausibility);
        self.gnss.on_report(report, self.imu_time_s);
        if let Some(nav) = self.nav.as_mut() {
            nav.gnss(report, self.imu_time_s);
            if let Some(p) = self.nav_probation.as_mut() {
                p.shadow.gnss(report, self.imu_time_s);
            }
            return;
        }
        // A course over ground (from a valid fix: the reader gives none otherwise) tells the
        // deviation learner the curve's constant A.
        if let (Some(d), Some(track), Some(speed)) =
            (self.deviation.as_mut(), report.track_deg, report.speed_mps)
        {
            if self.deviation_fed {
                d.on_course(track.to_radians(), speed);
            }
        }
    }

    /// Starts the deviation learner (when `learn_deviation` is on), or the navigator's
    /// deviation and lag states, from `curve`, a curve learnt before a restart, instead of the
    /// configured seed.
    pub fn warm_start_deviation(&mut self, curve: deviation::DeviationCurve) {
        if let Some(nav) = self.nav.as_mut() {
            nav.set_deviation_prior(curve);
        }
        if let Some(d) = self.deviation.as_mut() {
            *d = deviation_learner(&self.cfg, Some(curve));
        }
    }

    /// The learnt compass deviation curve and lag, once any part of it is identified (the
    /// learner's, or the navigator's states).
    pub fn deviation(&self) -> Option<deviation::DeviationCurve> {
        if let Some(nav) = &self.nav {
            return nav.deviation_curve();
        }
        self.deviation.as_ref().and_then(DeviationLearner::curve)
    }

    /// The deviation learner's counters (None when it is off).
    pub fn deviation_counters(&self) -> Option<deviation::DeviationCounters> {
        self.deviation.as_ref().map(DeviationLearner::counters)
    }

    /// What the latest frame's turn term came from (`gnss`, `configured`, `none`).
    pub fn aiding(&self) -> Aiding {
        self.aiding
    }

    /// The GNSS aiding's counters, its receiver's last stated fix and latest valid speed.
    pub fn gnss(&self) -> aiding::GnssView {
        self.gnss.view()
    }

    /// A heading whose time is not known (an older one of a read holding several): counted,
    /// not used.
    pub fn on_untimed_heading(&mut self) {
        self.stats.compass_untimed += 1;
    }

    /// The estimate at the latest frame (None while initializing).
    pub fn estimate(&self) -> Option<Estimate> {
        if let Some(nav) = &self.nav {
            return self.ins_estimate(nav);
        }
        let ekf = self.ekf.as_ref()?;
        let att = ekf.attitude().map(f64::to_degrees);
        let rate = ekf.corrected_rate(&self.gyro).map(f64::to_degrees);
        let mut std = published_std_rad(ekf, &self.doubt);
        // On probation the σ also covers the cold shadow's attitude and σ (`probation`).
        if let Some(p) = &self.probation {
            std = probation::attitude_std_on_probation(
                &std,
                &ekf.attitude(),
                &p.shadow.attitude(),
                &p.shadow.attitude_std(),
            );
        }
        let std: [f64; 3] = std.map(f64::to_degrees).into();
        let bias = ekf.bias().map(f64::to_degrees);
        let bias_std = match &self.probation {
            Some(p) => probation::bias_std_on_probation(
                &ekf.bias_std(),
                &ekf.bias(),
                &p.shadow.bias(),
                &p.shadow.bias_std(),
            ),
            None => ekf.bias_std(),
        }
        .map(f64::to_degrees);
        Some(Estimate {
            imu_time_s: self.imu_time_s,
            roll_deg: att.x,
            pitch_deg: att.y,
            yaw_deg: crate::filter::model::wrap_360_deg(att.z),
            rate_dps: rate.into(),
            std_deg: std,
            bias_dps: bias.into(),
            bias_std_dps: bias_std.into(),
            status: self.vouched_status(&std),
            converged: self.bias_vouched(&bias_std),
        })
    }

    /// Whether the published biases count as converged: the bias convergence, held to the
    /// published σ `bias_std_dps` (on probation it covers the cold shadow, so a warm bias is
    /// converged only once it is kept).
    fn bias_vouched(&self, bias_std_dps: &Vector3<f64>) -> bool {
        // `<=`: a NaN σ is never within the threshold.
        self.convergence.converged()
            && (!self.on_probation()
                || bias_std_dps
                    .iter()
                    .all(|s| *s <= self.cfg.converged_bias_std_dps))
    }

    /// Heave, the sea's periods and amplitudes of the latest frame (None while heave is off,
    /// the attitude initialising, or just after a restart).
    pub fn motion(&self) -> Option<&heave::MotionEstimate> {
        self.heave.as_ref()?.estimate()
    }

    /// The published status: the sensors' and the biases' (`sensor_status`), and never
    /// `converged` with an attitude σ beyond `converged_tilt_std_deg` (roll, pitch) or
    /// `converged_yaw_std_deg`: such an estimate is `degraded`, whatever made its σ grow.
    pub fn status(&self) -> FilterStatus {
        match self.estimate() {
            Some(e) => e.status,
            None => self.sensor_status(),
        }
    }

    /// `sensor_status` held to the attitude σ `std_deg` the estimate publishes.
    fn vouched_status(&self, std_deg: &[f64; 3]) -> FilterStatus {
        let st = self.sensor_status();
        let limits = self.cfg.converged_std_limits_deg();
        // Not `<=`: a NaN σ is beyond any limit.
        let within = (0..3).all(|i| std_deg[i] <= limits[i]);
        if st == FilterStatus::Converged && !within {
            FilterStatus::Degraded
        } else {
            st
        }
    }

    /// The status from the sensors and the bias convergence alone.
    fn sensor_status(&self) -> FilterStatus {
        let t = self.imu_time_s;
        let degraded = self.running()
            && (t - self.last_compass_applied_s > self.cfg.compass_timeout_s
                || t - self.last_accel_applied_s > self.cfg.accel_timeout_s
                || t - self.last_gyro_invalid_s < GYRO_SUSPECT_S
                || t - self.last_contradiction_s < SUSPECT_S
                || t < self.step_suspect_until_s
                || self.compass_reject_run >= 2
                || self.unsettled
                || self.recovery.is_some());
        status::status(self.running(), self.convergence.converged(), degraded)
    }

    /// Forces a degraded sensor state to be visible when the IMU itself stops: the caller
    /// tells how long (host time) it has been silent. Returns the status to publish.
    pub fn status_with_imu_silence(&self, imu_silent_s: f64) -> FilterStatus {
        if self.running() && imu_silent_s > 1.0 {
            FilterStatus::Degraded
        } else {
            self.status()
        }
    }

    fn to_body(&self, v: &Vector3<f64>) -> Vector3<f64> {
        if self.mount_is_identity {
            *v
        } else {
            self.mount * v
        }
    }

    fn start_up(&mut self, gyro: &Vector3<f64>, accel: Option<&Vector3<f64>>, dt: f64) {
        let Some((roll, pitch)) = self.init.push(gyro, accel, dt) else {
            return;
        };
        if pitch.abs() > self.cfg.max_pitch_deg.to_radians() {
            // The pitch guard would restart a filter started here on its next frame: wait for
            // a tilt it can hold, from a new window.
            self.init.reset();
            return;
        }
        let Some(yaw) = self.start_heading(gyro.z) else {
            return;
        };
        let att = Vector3::new(roll, pitch, yaw);
        let noise = &self.cfg.noise;
        let carried = self.memory.carried(
            self.imu_time_s,
            noise.gyro_bias_rw_dps_rt_s,
            self.cfg.reinit_bias_allowance_dps,
        );
        let prior = if let Some(w) = self.warm.take() {
            self.stats.warm_starts += 1;
            Some(w)
        } else if let Some(c) = carried {
            self.stats.carried_bias_starts += 1;
            Some(c)
        } else {
            None
        };
        let cold = Ekf::new(att, Vector3::zeros(), noise);
        self.ekf = Some(match prior {
            Some(b) => {
                self.probation = Some(Probation::new(cold.clone(), self.imu_time_s));
                Ekf::with_bias_std(
                    att,
                    Vector3::from(b.bias_dps).map(f64::to_radians),
                    Vector3::from(b.std_dps).map(f64::to_radians),
                    noise,
                )
            }
            None => cold,
        });
        // A warm filter may be converged from its first frame.
        if let Some(ekf) = &self.ekf {
            self.convergence.update(ekf.bias_std().amax().to_degrees());
        }
        self.last_compass_applied_s = self.imu_time_s;
        self.last_accel_applied_s = self.imu_time_s;
        self.prev_rate = None;
        self.earth_countdown = 0;
    }

    /// The heading a filter starts from: the latest, when it is at most
    /// `INIT_HEADING_MAX_AGE_S` old, carried to now with the (uncorrected) yaw rate
    /// `gyro_z` over its age and the compass latency (the bias σ covers the rest), rad.
    fn start_heading(&self, gyro_z: f64) -> Option<f64> {
        let (heading, heading_t) = self.last_heading?;
        let age = self.imu_time_s - heading_t;
        (age <= INIT_HEADING_MAX_AGE_S)
            .then_some(heading + gyro_z * (age + self.cfg.compass_latency_s))
    }

    /// Ends the probation of a warm or carried bias when it is decided; a rejected bias
    /// gives way to the shadow that started cold, and the bias memory (which held snapshots
    /// of the rejected filter) is cleared; a kept one keeps the σ it had on probation
    /// (`probation::kept_bias_inflation`).
    fn judge_probation(&mut self) {
        let (Some(p), Some(ekf)) = (self.probation.as_ref(), self.ekf.as_ref()) else {
            return;
        };
        if !p.shadow.is_healthy() {
            self.probation = None;
            return;
        }
        let (warm, shadow) = (BiasEstimate::of_ekf(ekf), BiasEstimate::of_ekf(&p.shadow));
        match p.check(&warm, &shadow, self.imu_time_s) {
            Verdict::Pending => {}
            Verdict::Kept => {
                self.probation = None;
                let add = probation::kept_bias_inflation(&warm, &shadow);
                if let Some(ekf) = self.ekf.as_mut() {
                    for (axis, var) in add.iter().enumerate() {
                        ekf.inflate_bias_axis(axis, *var);
                    }
                }
            }
            Verdict::Rejected { .. } => {
                if let Some(p) = self.probation.take() {
                    self.ekf = Some(p.shadow);
                }
                self.warm_bias_rejected();
            }
        }
    }

    /// After the shadow took over from a rejected warm or carried bias (either filter): counted,
    /// convergence earned again, and the bias memory (which held snapshots of the rejected
    /// filter) cleared.
    fn warm_bias_rejected(&mut self) {
        self.stats.warm_start_rejected += 1;
        self.convergence.reset();
        self.memory.clear();
    }

    /// True while a warm or carried bias is on probation.
    pub fn on_probation(&self) -> bool {
        self.probation.is_some() || self.nav_probation.is_some()
    }

    fn restart(&mut self, cause: ReinitCause) {
        self.stats.reinitializations += 1;
        if cause == ReinitCause::Numerical {
            self.stats.numerical_reinitializations += 1;
        }
        if let Some(ekf) = self.ekf.as_ref() {
            let p = ekf.covariance();
            self.last_reinit = Some(ReinitRecord {
                imu_time_s: self.imu_time_s,
                cause,
                attitude_deg: ekf.attitude().map(f64::to_degrees).into(),
                bias_dps: ekf.bias().map(f64::to_degrees).into(),
                covariance_diagonal: std::array::from_fn(|i| p[(i, i)]),
            });
        }
        self.ekf = None;
        self.probation = None;
        self.fault_watch = None;
        if let Some(h) = self.yaw_history.as_mut() {
            h.clear();
        }
        if let Some(h) = self.heave.as_mut() {
            h.restart();
        }
        self.init.reset();
        self.convergence.reset();
        self.earth_body = Vector3::zeros();
    }
}

/// A deviation learner for `cfg`, starting from `seed`: its lag starts at the filter's
/// `compass_latency_s`.
fn deviation_learner(
    cfg: &EstimatorConfig,
    seed: Option<deviation::DeviationCurve>,
) -> DeviationLearner {
    let d = deviation::DeviationConfig {
        lag_seed_s: cfg.compass_latency_s,
        ..cfg.deviation.clone()
    };
    DeviationLearner::new(d, seed)
}

/// The time over which a deviation the filter did not know may have moved its yaw bias: a
/// turn through half the compass rose, s.
const DEVIATION_TURN_S: f64 = 30.0;

/// How long the status stays `degraded` after a gyro step was taken as real, s: long enough
/// for the accelerometer and compass checks (one-second means) to judge it.
const STEP_SUSPECT_S: f64 = 3.0;

/// The least accelerometer σ the estimator may learn. Without the lever arm and the speed
/// the accelerometer carries offsets no innovation can reveal (the mean of ω × (ω × r) on a
/// rocking boat, the turn's centripetal acceleration): the filter absorbs them as tilt, so
/// only the configured, conservative noise keeps σ honest then.
fn accel_noise_floor(cfg: &EstimatorConfig) -> f64 {
    let described = cfg.speed_mps.is_some() && cfg.lever_arm_m.iter().any(|v| *v != 0.0);
    if described {
        cfg.noise.accel_noise_floor_mps2
    } else {
        cfg.noise.accel_noise_std_mps2
    }
}

/// What a gap of `gap_s` is coasted with: the attitude change (the yaw at the mean yaw rate
/// before it, the tilt held) and the variance of what is not known. The yaw may have turned
/// at another rate (`GAP_YAW_RATE_RPS` more than the edge's), the tilt anywhere in the waves
/// (`OUTAGE_RATE_RPS` over the gap, at most `GAP_TILT_STD_MAX_RAD`). `unaccounted_s` is time
/// the IMU clock may be off by (a counter period when the host clock did not settle it): each
/// axis may be off by its rate at the gap's edge over that time, and more.
fn gap_motion(
    yaw_rate: f64,
    euler_rates: &Vector3<f64>,
    gap_s: f64,
    unaccounted_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let yaw_rate = if yaw_rate.is_finite() { yaw_rate } else { 0.0 };
    let d_att = Vector3::new(0.0, 0.0, yaw_rate * gap_s);
    let tilt = (OUTAGE_RATE_RPS * gap_s).min(GAP_TILT_STD_MAX_RAD);
    let yaw = ((yaw_rate.abs() + GAP_YAW_RATE_RPS) * gap_s).min(std::f64::consts::PI);
    let var = Vector3::new(tilt * tilt, tilt * tilt, yaw * yaw)
        + euler_rates.map(|r| {
            let r = if r.is_finite() {
                r.abs()
            } else {
                OUTAGE_RATE_RPS
            };
            ((r + GAP_YAW_RATE_RPS) * unaccounted_s).powi(2)
        });
    (d_att, var)
}

/// The filter's bias and σ in deg/s.
fn belief_of(ekf: &Ekf) -> BiasBelief {
    BiasBelief {
        bias_dps: ekf.bias().map(f64::to_degrees).into(),
        std_dps: ekf.bias_std().map(f64::to_degrees).into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::model::{Trig, gravity_specific_force};
    use crate::protocol::kvh::STATUS_ALL_VALID;

    /// The source report's EKF, for the tests of what only it has (its pitch guard, its
    /// re-initialisation and probation; the navigator's are in tests/ins.rs).
    fn report_config() -> EstimatorConfig {
        EstimatorConfig {
            filter: FilterKind::Report,
            ..EstimatorConfig::default()
        }
    }

    /// Sample `k` as a KVH frame with `status` bits would give it.
    fn frame(k: u64, gyro: [f32; 3], accel_g: [f32; 3], status: u8) -> ImuSample {
        crate::protocol::kvh::ImuFrame {
            gyro,
            accel_g,
            status,
            seq: (k % 128) as u8,
            temperature_c: 25.0,
        }
        .sample()
    }

    fn level_accel_g() -> [f32; 3] {
        [0.0, 0.0, -1.0]
    }

    /// Runs `n` frames from `make(k)` with a heading every 100 frames.
    fn run(est: &mut Estimator, n: u64, make: impl Fn(u64) -> ImuSample) {
        for k in 0..n {
            est.on_imu(&make(k), k as f64 * 0.001);
            if k % 100 == 0 {
                est.on_heading(45.0);
            }
        }
    }

    #[test]
    fn invalid_and_non_finite_axes_never_reach_the_estimate() {
        let mut est = Estimator::new(EstimatorConfig::default());
        let bias = 0.01f32;
        // Every 10th frame has a NaN gyro x flagged invalid (as the framer does) and a bogus
        // accel y flagged invalid.
        run(&mut est, 20_000, |k| {
            if k % 10 == 0 {
                frame(
                    k,
                    [f32::NAN, bias, 0.0],
                    [0.0, 5.0, -1.0],
                    STATUS_ALL_VALID & !0x01 & !0x20,
                )
            } else {
                frame(k, [bias, bias, 0.0], level_accel_g(), STATUS_ALL_VALID)
            }
        });
        let e = est.estimate().expect("started");
        assert!(e.roll_deg.is_finite() && e.pitch_deg.is_finite() && e.yaw_deg.is_finite());
        assert!(e.roll_deg.abs() < 0.2 && e.pitch_deg.abs() < 0.2, "{e:?}");
        assert!(
            (e.bias_dps[0] - f64::from(bias).to_degrees()).abs() < 0.05,
            "{e:?}"
        );
        let s = est.stats();
        assert_eq!(s.gyro_invalid_frames, 2000);
        assert_eq!(s.accel_invalid_frames, 2000);
    }

    #[test]
    fn pitch_near_ninety_degrees_reinitialises_without_nan() {
        let mut est = Estimator::new(report_config());
        run(&mut est, 5000, |k| {
            frame(k, [0.0; 3], level_accel_g(), STATUS_ALL_VALID)
        });
        assert!(est.estimate().is_some());
        // Pitch up at 60 deg/s, the accelerometer agreeing, until past the guard.
        let rate = 60f64.to_radians();
        for k in 5000..7000u64 {
            let pitch = (rate * (k - 5000) as f64 * 0.001).min(89.0f64.to_radians());
            let a = gravity_specific_force(&Trig::new(0.0, pitch), 9.80665) / 9.80665;
            let f = frame(
                k,
                [0.0, rate as f32, 0.0],
                [a.x as f32, a.y as f32, a.z as f32],
                STATUS_ALL_VALID,
            );
            est.on_imu(&f, k as f64 * 0.001);
            if let Some(e) = est.estimate() {
                assert!(e.pitch_deg.is_finite() && e.roll_deg.is_finite() && e.yaw_deg.is_finite());
            }
        }
        assert!(est.stats().reinitializations >= 1, "{:?}", est.stats());
    }

    /// The navigator has no Euler angle inside: pitching up through 90° to 120° and back
    /// restarts nothing, every estimate is a number, and it comes back level.
    #[test]
    fn the_navigator_pitches_through_ninety_degrees_without_a_restart() {
        let mut est = Estimator::new(EstimatorConfig {
            filter: FilterKind::Ins,
            ..EstimatorConfig::default()
        });
        let rate = 60f64.to_radians();
        let (mut pitch, mut over_the_top) = (0.0f64, false);
        for k in 0..12_000u64 {
            // Level for 5 s, up at 60 deg/s for 2 s, down for 2 s, level again.
            let q = match k {
                5000..7000 => rate,
                7000..9000 => -rate,
                _ => 0.0,
            };
            pitch += q * 0.001;
            let a = gravity_specific_force(&Trig::new(0.0, pitch), 9.80665) / 9.80665;
            let f = frame(
                k,
                [0.0, q as f32, 0.0],
                [a.x as f32, a.y as f32, a.z as f32],
                STATUS_ALL_VALID,
            );
            est.on_imu(&f, k as f64 * 0.001);
            if k % 100 == 0 && !(5000..9000).contains(&k) {
                est.on_heading(30.0);
            }
            if let Some(e) = est.estimate() {
                assert!(e.pitch_deg.is_finite() && e.roll_deg.is_finite() && e.yaw_deg.is_finite());
                // Past 90° the Euler angles flip: roll reads 180°.
                over_the_top |= e.roll_deg.abs() > 170.0;
            }
        }
        assert!(over_the_top, "the estimate never went over the top");
        assert_eq!(est.stats().reinitializations, 0, "{:?}", est.stats());
        let e = est.estimate().unwrap();
        assert!(e.pitch_deg.abs() < 0.5 && e.roll_deg.abs() < 0.5, "{e:?}");
    }

    #[test]
    fn a_tilt_beyond_the_pitch_guard_does_not_start_the_filter() {
        // Regression (found by the `pipeline` fuzz target): the start-up took any tilt, so a
        // filter started at 85 deg pitch, published that estimate, and was restarted by the
        // pitch guard on its next frame, once every start-up window.
        let mut est = Estimator::new(report_config());
        let accel_at = |pitch_rad: f64| {
            let a = gravity_specific_force(&Trig::new(0.0, pitch_rad), 9.80665) / 9.80665;
            [a.x as f32, a.y as f32, a.z as f32]
        };
        let steep = 85f64.to_radians();
        run(&mut est, 10_000, |k| {
            frame(k, [0.0; 3], accel_at(steep), STATUS_ALL_VALID)
        });
        assert!(est.estimate().is_none());
        assert_eq!(est.stats().reinitializations, 0, "{:?}", est.stats());
        // Back to level at 60 deg/s, the gyro agreeing: the filter starts, level.
        let rate = 60f64.to_radians();
        for k in 10_000..16_000u64 {
            let pitch = (steep - rate * (k - 10_000) as f64 * 0.001).max(0.0);
            let gyro = if pitch > 0.0 { -rate as f32 } else { 0.0 };
            let f = frame(k, [0.0, gyro, 0.0], accel_at(pitch), STATUS_ALL_VALID);
            est.on_imu(&f, k as f64 * 0.001);
            if k % 100 == 0 {
                est.on_heading(45.0);
            }
            if let Some(e) = est.estimate() {
                assert!(e.pitch_deg.abs() <= 80.0, "{e:?}");
            }
        }
        let e = est.estimate().expect("started once level");
        assert!(e.pitch_deg.abs() < 1.0, "{e:?}");
        assert_eq!(est.stats().reinitializations, 0);
    }

    #[test]
    fn a_reinitialisation_keeps_the_learnt_bias_with_an_inflated_sigma() {
        let cfg = report_config();
        let allowance = cfg.reinit_bias_allowance_dps;
        let mut est = Estimator::new(cfg);
        let bias = [0.004f32, -0.006, 0.008]; // rad/s: 0.23, −0.34, 0.46 deg/s
        run(&mut est, 120_000, |k| {
            frame(k, bias, level_accel_g(), STATUS_ALL_VALID)
        });
        let learnt = est.bias_belief().expect("running");
        for (b, truth) in learnt.bias_dps.iter().zip(bias) {
            assert!(
                (b - f64::from(truth).to_degrees()).abs() < 0.01,
                "{learnt:?}"
            );
        }
        // Pitch up past the guard with the accelerometer agreeing.
        let rate = 60f64.to_radians();
        let mut k = 120_000u64;
        while est.stats().reinitializations == 0 {
            let pitch = (rate * (k - 120_000) as f64 * 0.001).min(89.0f64.to_radians());
            let a = gravity_specific_force(&Trig::new(0.0, pitch), 9.80665) / 9.80665;
            let g = [bias[0], bias[1] + rate as f32, bias[2]];
            est.on_imu(
                &frame(k, g, [a.x as f32, a.y as f32, a.z as f32], STATUS_ALL_VALID),
                k as f64 * 0.001,
            );
            k += 1;
            assert!(k < 125_000, "the guard never fired");
        }
        assert_eq!(
            est.last_reinit().map(|r| r.cause),
            Some(ReinitCause::PitchGuard)
        );
        assert_eq!(est.stats().numerical_reinitializations, 0);
        // Level again: the next filter starts from the carried bias, σ ≈ the allowance.
        for j in k..k + 4000 {
            est.on_imu(
                &frame(j, bias, level_accel_g(), STATUS_ALL_VALID),
                j as f64 * 0.001,
            );
            if j % 100 == 0 {
                est.on_heading(45.0);
            }
        }
        let again = est.bias_belief().expect("restarted");
        assert_eq!(est.stats().carried_bias_starts, 1);
        for i in 0..3 {
            assert!(
                (again.bias_dps[i] - learnt.bias_dps[i]).abs() < 0.01,
                "{again:?} vs {learnt:?}"
            );
            assert!(
                again.std_dps[i] < 2.0 * allowance && again.std_dps[i] > 0.2 * allowance,
                "{again:?}"
            );
        }
    }

    fn warm_run(belief: BiasBelief, truth_rps: [f32; 3], seconds: u64) -> Estimator {
        let mut est = Estimator::new(report_config());
        est.warm_start(belief);
        run(&mut est, seconds * 1000, |k| {
            frame(k, truth_rps, level_accel_g(), STATUS_ALL_VALID)
        });
        est
    }

    /// A right warm bias is kept, but its published bias is `converged` only once the
    /// probation has kept it: before that its σ also covers the cold shadow, which cannot
    /// yet tell it from another.
    #[test]
    fn a_right_warm_bias_is_kept_and_vouched_for_once_kept() {
        let truth = [0.004f32, -0.006, 0.008];
        let belief = BiasBelief {
            bias_dps: truth.map(|v| f64::from(v).to_degrees() + 0.003),
            std_dps: [0.008; 3],
        };
        let est = warm_run(belief, truth, 5);
        assert_eq!(est.stats().warm_starts, 1);
        assert!(est.on_probation());
        let e = est.estimate().expect("running");
        assert!(!e.converged, "{e:?}");
        assert!(e.bias_std_dps.iter().all(|s| *s > 0.1), "{e:?}");
        let est = warm_run(belief, truth, 120);
        assert_eq!(est.stats().warm_start_rejected, 0, "{:?}", est.stats());
        assert!(!est.on_probation());
        let e = est.estimate().expect("running");
        assert!(e.converged, "{e:?}");
        for (b, t) in e.bias_dps.iter().zip(truth) {
            assert!((b - f64::from(t).to_degrees()).abs() < 0.01, "{e:?}");
        }
    }

    #[test]
    fn a_wrong_warm_bias_is_rejected_and_the_cold_shadow_takes_over() {
        let truth = [0.004f32, -0.006, 0.008];
        let mut wrong = truth.map(|v| f64::from(v).to_degrees());
        wrong[2] += 0.3;
        let belief = BiasBelief {
            bias_dps: wrong,
            std_dps: [0.008; 3],
        };
        let est = warm_run(belief, truth, 120);
        let s = est.stats();
        assert_eq!((s.warm_starts, s.warm_start_rejected), (1, 1), "{s:?}");
        let e = est.estimate().expect("running");
        for (b, t) in e.bias_dps.iter().zip(truth) {
            assert!((b - f64::from(t).to_degrees()).abs() < 0.05, "{e:?}");
        }
    }

    #[test]
    fn a_stall_the_host_clock_cannot_settle_widens_sigma_and_is_degraded_until_back() {
        let mut est = Estimator::new(EstimatorConfig::default());
        let level = |k| frame(k, [0.0; 3], level_accel_g(), STATUS_ALL_VALID);
        // Turning at 10 deg/s on level ground, a heading every 100 frames.
        let rate = 10f64.to_radians();
        let turning = |k| {
            frame(
                k,
                [0.0, 0.0, rate as f32],
                level_accel_g(),
                STATUS_ALL_VALID,
            )
        };
        let heading = |k: u64| (45.0 + 10.0 * k as f64 * 0.001).rem_euclid(360.0);
        run(&mut est, 30_000, level);
        for k in 30_000..40_000u64 {
            est.on_imu(&turning(k), k as f64 * 0.001);
            if k % 100 == 0 {
                est.on_heading(heading(k));
            }
        }
        assert_ne!(est.status(), FilterStatus::Degraded);
        let before = est.estimate().expect("running").std_deg;
        // The host stalls 5 s and loses 4,431 frames; afterwards every read is a backlog (never
        // live): IMU time is unsettled until the clock's timeout settles it on a best guess.
        let mut settled_at = None;
        for k in 44_431..52_000u64 {
            let unsettled_before = est.clock.unsettled();
            est.on_imu_stamped(&turning(k), k as f64 * 0.001, false);
            if k % 100 == 0 {
                est.on_heading(heading(k));
            }
            if unsettled_before && !est.clock.unsettled() && settled_at.is_none() {
                settled_at = Some(k);
                let e = est.estimate().expect("running");
                assert_eq!(e.status, FilterStatus::Degraded);
                // Widened by at least the yaw rate over a counter period (1.3°).
                assert!(e.std_deg[2] > before[2].hypot(1.2), "{e:?} vs σ {before:?}");
            } else if est.clock.unsettled() {
                assert_eq!(est.status(), FilterStatus::Degraded, "frame {k}");
            }
        }
        assert!(settled_at.is_some());
        let s = est.stats();
        assert_eq!(s.time_unresolved, 1, "{s:?}");
        assert!(s.compass_untimed > 40, "{s:?}");
        // Live again: the compass and accelerometer bring it back.
        for k in 52_000..60_000u64 {
            est.on_imu(&turning(k), k as f64 * 0.001);
            if k % 100 == 0 {
                est.on_heading(heading(k));
            }
        }
        let e = est.estimate().expect("running");
        assert_ne!(e.status, FilterStatus::Degraded, "{e:?}");
        let yaw_err = (e.yaw_deg - heading(59_999) + 540.0).rem_euclid(360.0) - 180.0;
        assert!(yaw_err.abs() < 3.0 * e.std_deg[2], "{yaw_err} vs {e:?}");
    }

    #[test]
    fn status_goes_degraded_without_compass_and_back() {
        let cfg = EstimatorConfig::default();
        let timeout = cfg.compass_timeout_s;
        let mut est = Estimator::new(cfg);
        run(&mut est, 4000, |k| {
            frame(k, [0.0; 3], level_accel_g(), STATUS_ALL_VALID)
        });
        assert_ne!(est.status(), FilterStatus::Degraded);
        let silent = ((timeout + 1.0) * 1000.0) as u64;
        for k in 4000..4000 + silent {
            est.on_imu(
                &frame(k, [0.0; 3], level_accel_g(), STATUS_ALL_VALID),
                k as f64 * 0.001,
            );
        }
        assert_eq!(est.status(), FilterStatus::Degraded);
        est.on_heading(45.0);
        assert_ne!(est.status(), FilterStatus::Degraded);
    }
}
