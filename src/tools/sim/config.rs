//! Simulator settings: the default trial (docs/source-report.md §3.7: the source report's
//! Table 1 rocking) by default, sea-state presets
//! (`SeaState`), gyro classes (`GyroClass`), compass sentence and deviation options, and
//! fault options. Every option added after the default trial is zero or off by default, so
//! the default trial is the same byte stream it always was.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::protocol::kvh::ImuFormat;

/// Fault injection. Faults never touch the first second, so the first IMU frame decodes
/// and truth and estimate share time zero.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    /// Compass silent from `.0` s for `.1` s.
    pub compass_dropout: Option<(f64, f64)>,
    /// Probability that an IMU frame has one byte corrupted (fails its CRC).
    pub corrupt_prob: f64,
    /// Probability that an IMU frame is lost.
    pub lost_frame_prob: f64,
    /// IMU silent from `.0` s for `.1` frames (≥ 128 exercises the sequence-counter wrap).
    pub imu_outage: Option<(f64, u32)>,
    /// A burst of 1-64 random bytes on both ports every this many seconds.
    pub garbage_every_s: Option<f64>,
    /// Absurd gyro readings in frames that are otherwise perfect (valid CRC, sequence and
    /// status): a fault of the link or the sensor the estimator must not take for motion.
    pub gyro_spike: Option<GyroSpike>,
    /// The reader of both ports stopped for a while (a host stall): the port buffers fill and
    /// lose what does not fit, and the reader resumes on a backlog (see `sim::stall`).
    pub host_stall: Option<super::stall::HostStall>,
    /// GNSS receiver silent from `.0` s for `.1` s (an outage: no sentences).
    pub gnss_outage: Option<(f64, f64)>,
    /// GNSS receiver without a fix from `.0` s for `.1` s (sentences say so, no speed).
    pub gnss_no_fix: Option<(f64, f64)>,
    /// GNSS receiver reporting a speed over ground of `.2` m/s from `.0` s for `.1` s, with a
    /// valid fix and checksum (a spoofer, or a receiver's glitch).
    pub gnss_false_speed: Option<(f64, f64, f64)>,
    /// The compass reads `.2` deg off from `.0` s for `.1` s, with valid sentences (a
    /// magnetic disturbance: a load switched on near it, a steel hull alongside).
    pub compass_disturbance: Option<(f64, f64, f64)>,
}

/// `frames` frames from `start_s` on report `rate_rps` on gyro axis `axis` (0-2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroSpike {
    pub start_s: f64,
    pub frames: u32,
    pub axis: usize,
    pub rate_rps: f32,
}

/// Which heading sentence the simulated compass sends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CompassSentence {
    /// Magnetic heading with the deviation and variation fields filled in (the default).
    #[default]
    Hdg,
    /// True heading (the compass applies its deviation table and the variation itself).
    Hdt,
    /// Magnetic heading, deviation-compensated by the compass; the receiver adds the
    /// variation it is configured with.
    Hdm,
}

impl CompassSentence {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Hdg => "hdg",
            Self::Hdt => "hdt",
            Self::Hdm => "hdm",
        }
    }
}

/// Gyro classes: angle random walk and bias instability presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GyroClass {
    /// The source report's fibre-optic gyro class: ARW 0.05 deg/√h, constant bias.
    Fog,
    /// An industrial MEMS gyro: ARW 0.2 deg/√h, bias wandering as a Gauss-Markov process
    /// (σ 0.003 deg/s ≈ 11 deg/h, correlation time 100 s) plus a rate random walk of
    /// 5e-5 deg/s per √s.
    Mems,
}

impl GyroClass {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Fog => "fog",
            Self::Mems => "mems",
        }
    }

    /// Sets the gyro noise and bias-instability settings of `cfg` to this class.
    pub fn apply(self, cfg: &mut SimConfig) {
        let (arw, rw, gm, tau) = match self {
            Self::Fog => (0.05, 0.0, 0.0, 100.0),
            Self::Mems => (0.2, 5e-5, 0.003, 100.0),
        };
        cfg.gyro_arw_deg_rt_h = arw;
        cfg.gyro_bias_rw_dps_rt_s = rw;
        cfg.gyro_bias_gm_dps = gm;
        cfg.gyro_bias_gm_tau_s = tau;
    }
}

/// Named sea states. `Seed` is the default trial (docs/source-report.md §3.7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeaState {
    /// Harbour: mean |roll rate| 5 deg/s at 3 s, heave 0.2 m/s².
    Calm,
    /// The default trial (the source report's Table 1): mean |roll rate| 15 deg/s at 0.8-1.4 s.
    Seed,
    /// Mean |roll rate| 20 deg/s at 2.5 s, heave 1 m/s².
    Moderate,
    /// Mean |roll rate| 40 deg/s at 1.5 s (roll peaks about ±40°), heave 3 m/s².
    Rough,
    /// Beam seas: mean |roll rate| 35 deg/s at 1.6 s, little pitch, heave 2 m/s².
    Beam,
}

/// `FromStr` for the option enums, by the names `as_str` gives.
macro_rules! from_name {
    ($t:ty, $what:literal, [$($v:expr),+]) => {
        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                let all = [$($v),+];
                all.iter()
                    .copied()
                    .find(|v| v.as_str().eq_ignore_ascii_case(s.trim()))
                    .ok_or_else(|| {
                        let names: Vec<_> = all.iter().map(|v| v.as_str()).collect();
                        format!("{s:?}: not a {}; one of {}", $what, names.join(", "))
                    })
            }
        }
    };
}

from_name!(
    CompassSentence,
    "compass sentence",
    [Self::Hdg, Self::Hdt, Self::Hdm]
);
from_name!(GyroClass, "gyro class", [Self::Fog, Self::Mems]);
from_name!(
    SeaState,
    "sea state",
    [
        Self::Calm,
        Self::Seed,
        Self::Moderate,
        Self::Rough,
        Self::Beam
    ]
);

/// Mean |x| of a zero-mean Gaussian over its RMS, √(2/π) ≈ 0.80 (a sum of a few
/// random-phase sinusoids is close to Gaussian).
pub const MEAN_ABS_OVER_RMS: f64 = 0.797_884_560_802_865_4;

/// The period range (`peak` × (1 − `spread`), `peak` × (1 + `spread`)), s.
pub fn period_range(peak_s: f64, spread: f64) -> (f64, f64) {
    (peak_s * (1.0 - spread), peak_s * (1.0 + spread))
}

/// One sea: wave motion given as mean |rate| and a peak period (± 25 %).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sea {
    pub roll_rate_mean_dps: f64,
    pub roll_period_s: f64,
    pub pitch_rate_mean_dps: f64,
    pub pitch_period_s: f64,
    pub yaw_rate_rms_dps: f64,
    pub yaw_period_s: f64,
    pub heave_rms_mps2: f64,
    pub heave_period_s: f64,
    /// Share of the wave slope the hull follows (`SimConfig::wave_following`).
    pub wave_following: f64,
}

/// Spread of the presets' wave periods about their peak period.
pub const PRESET_SPREAD: f64 = 0.25;

impl Sea {
    /// A sea from (mean |rate| deg/s, peak period s) for roll and pitch, (RMS rate deg/s,
    /// period s) for yaw and (RMS m/s², period s) for heave.
    pub const fn new(
        roll: (f64, f64),
        pitch: (f64, f64),
        yaw: (f64, f64),
        heave: (f64, f64),
    ) -> Self {
        Self {
            roll_rate_mean_dps: roll.0,
            roll_period_s: roll.1,
            pitch_rate_mean_dps: pitch.0,
            pitch_period_s: pitch.1,
            yaw_rate_rms_dps: yaw.0,
            yaw_period_s: yaw.1,
            heave_rms_mps2: heave.0,
            heave_period_s: heave.1,
            wave_following: 0.0,
        }
    }

    /// The same sea with the hull following `share` of the wave slope.
    pub const fn following(mut self, share: f64) -> Self {
        self.wave_following = share;
        self
    }

    /// Writes the sea into `cfg` (periods `PRESET_SPREAD` either side of the peak).
    pub fn apply(&self, cfg: &mut SimConfig) {
        cfg.roll_rate_rms_dps = self.roll_rate_mean_dps / MEAN_ABS_OVER_RMS;
        cfg.roll_period_s = period_range(self.roll_period_s, PRESET_SPREAD);
        cfg.pitch_rate_rms_dps = self.pitch_rate_mean_dps / MEAN_ABS_OVER_RMS;
        cfg.pitch_period_s = period_range(self.pitch_period_s, PRESET_SPREAD);
        cfg.yaw_rate_rms_dps = self.yaw_rate_rms_dps;
        cfg.yaw_period_s = period_range(self.yaw_period_s, PRESET_SPREAD);
        cfg.heave_accel_rms_mps2 = self.heave_rms_mps2;
        cfg.heave_period_s = period_range(self.heave_period_s, PRESET_SPREAD);
        cfg.wave_following = self.wave_following;
        cfg.wave_rms_over_trial = true;
    }
}

impl SeaState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Calm => "calm",
            Self::Seed => "seed",
            Self::Moderate => "moderate",
            Self::Rough => "rough",
            Self::Beam => "beam",
        }
    }

    /// The sea (None for `Seed`, whose periods are the default trial's own ranges).
    pub fn sea(self) -> Option<Sea> {
        match self {
            Self::Seed => None,
            Self::Calm => {
                Some(Sea::new((5.0, 3.0), (2.5, 2.5), (0.5, 5.0), (0.2, 3.0)).following(0.3))
            }
            Self::Moderate => {
                Some(Sea::new((20.0, 2.5), (10.0, 2.5), (2.0, 4.0), (1.0, 3.0)).following(0.4))
            }
            Self::Rough => {
                Some(Sea::new((40.0, 1.5), (20.0, 2.5), (4.0, 4.0), (3.0, 4.0)).following(0.5))
            }
            Self::Beam => {
                Some(Sea::new((35.0, 1.6), (5.0, 2.0), (2.0, 4.0), (2.0, 5.0)).following(0.6))
            }
        }
    }

    /// The default trial in this sea.
    pub fn config(self) -> SimConfig {
        let mut cfg = SimConfig::default();
        if let Some(sea) = self.sea() {
            sea.apply(&mut cfg);
        }
        cfg
    }
}

/// The sea trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub duration_s: f64,
    pub seed: u64,
    pub imu_rate_hz: f64,
    pub imu_format: ImuFormat,
    pub imu_baud: u32,
    /// Injected constant gyro biases (the source report's injected biases, docs/source-report.md §3.4: +0.5, −0.7, +0.9 deg/s).
    pub gyro_bias_dps: [f64; 3],
    /// Gyro angle random walk, deg/√h.
    pub gyro_arw_deg_rt_h: f64,
    /// Bias instability, part 1: rate random walk of the true bias, deg/s per √s (0: none).
    pub gyro_bias_rw_dps_rt_s: f64,
    /// Bias instability, part 2: first-order Gauss-Markov wander, steady-state σ in deg/s
    /// (0: none); it starts at zero, so the bias at t = 0 is `gyro_bias_dps`.
    pub gyro_bias_gm_dps: f64,
    /// Correlation time of the Gauss-Markov wander, s.
    pub gyro_bias_gm_tau_s: f64,
    pub accel_bias_mg: [f64; 3],
    /// Accelerometer white noise per sample, mg.
    pub accel_noise_mg: f64,
    /// Latitude for the Earth rate the gyro senses (None: no Earth rate).
    pub latitude_deg: Option<f64>,
    /// IMU position relative to the roll/pitch centre, body axes, m.
    pub lever_arm_m: [f64; 3],
    /// GNSS antenna position relative to the roll/pitch centre, body axes, m (a mast is
    /// negative z): its velocity over the ground carries the rotation's ω × r.
    pub gnss_antenna_m: [f64; 3],
    /// IMU mounting (roll, pitch, yaw) relative to the body, deg.
    pub mount_rpy_deg: [f64; 3],
    pub speed_mps: f64,
    pub initial_course_deg: f64,
    /// Length of each straight leg, s.
    pub leg_s: f64,
    /// Duration of each 180° turn, s (used unless `turn_rate_dps` or `turn_radius_m` is set).
    pub turn_s: f64,
    /// Mean yaw rate through a 180° turn, deg/s (the turn lasts 180 / rate s; the
    /// raised-cosine profile peaks at twice this).
    pub turn_rate_dps: Option<f64>,
    /// Turn radius at `speed_mps`, m: the mean turn rate is speed / radius.
    pub turn_radius_m: Option<f64>,
    /// RMS wave roll and pitch rates, deg/s (mean |rate| ≈ 0.8 RMS: Table 1's 15.0 and 7.1, docs/source-report.md §3.3).
    pub roll_rate_rms_dps: f64,
    pub pitch_rate_rms_dps: f64,
    /// Wave periods (min, max), s: each wave is a sum of sinusoids with periods uniform in
    /// the range, so the peak period is about the middle.
    pub roll_period_s: (f64, f64),
    pub pitch_period_s: (f64, f64),
    /// RMS yaw rate of the waves (on top of the track), deg/s.
    pub yaw_rate_rms_dps: f64,
    pub yaw_period_s: (f64, f64),
    /// RMS vertical acceleration of the roll centre, m/s².
    pub heave_accel_rms_mps2: f64,
    pub heave_period_s: (f64, f64),
    /// Scale the waves so that the RMS values above hold over this trial exactly (beats of
    /// close periods need not average out in a few minutes). Off in the default trial, which
    /// predates it; on in the other sea states and whenever `simulate` is given a wave.
    pub wave_rms_over_trial: bool,
    /// How far the hull follows the wave surface, 0-1: the horizontal orbital acceleration
    /// that tilts the apparent vertical by this share of the wave roll and pitch (0: none,
    /// as in the source report's trial; 0.3-0.7 is a small boat on a real sea).
    pub wave_following: f64,
    pub gravity_mps2: f64,
    pub compass_rate_hz: f64,
    /// Delay from the heading's instant to the sentence's arrival, s.
    pub compass_lag_s: f64,
    /// White heading noise, deg.
    pub compass_noise_deg: f64,
    /// Local magnetic variation, deg (E positive).
    pub compass_variation_deg: f64,
    /// Amplitude of the deviation the compass knows and reports in HDG (d sin ψ + d/2 cos 2ψ).
    pub compass_deviation_deg: f64,
    /// Amplitude of a small residual the compass does not know (sin(ψ + 1)), deg.
    pub compass_residual_deg: f64,
    /// Uncompensated deviation curve (A, B, C), deg: every reading is off by
    /// A + B sin ψ + C cos ψ (ψ the true heading), unreported (a steel or motor boat).
    pub compass_uncompensated_deg: [f64; 3],
    /// Which sentence the compass sends.
    pub compass_sentence: CompassSentence,
    /// Speed change around `speed_mps`: V(t) = speed + this · sin(2π t / `speed_period_s`),
    /// m/s (a boat slowing and sprinting; 0: constant).
    pub speed_variation_mps: f64,
    pub speed_period_s: f64,
    /// GNSS receiver epochs per second (RMC, VTG, GGA each; 0: no receiver).
    pub gnss_rate_hz: f64,
    /// Delay from a GNSS fix's instant to its sentences' arrival, s.
    pub gnss_latency_s: f64,
    /// Velocity noise of the receiver per horizontal axis, m/s.
    pub gnss_speed_noise_mps: f64,
    /// Rate of truth rows, Hz.
    pub truth_rate_hz: f64,
    pub faults: Faults,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            duration_s: 300.0,
            seed: 1,
            imu_rate_hz: 1000.0,
            imu_format: ImuFormat::A,
            imu_baud: 921_600,
            gyro_bias_dps: [0.5, -0.7, 0.9],
            gyro_arw_deg_rt_h: 0.05,
            gyro_bias_rw_dps_rt_s: 0.0,
            gyro_bias_gm_dps: 0.0,
            gyro_bias_gm_tau_s: 100.0,
            accel_bias_mg: [0.5, -0.3, 0.4],
            accel_noise_mg: 3.0,
            latitude_deg: Some(34.7),
            lever_arm_m: [0.4, 0.0, -0.3],
            gnss_antenna_m: [0.0; 3],
            mount_rpy_deg: [0.0, 0.0, 0.0],
            speed_mps: 1.5,
            initial_course_deg: 30.0,
            leg_s: 60.0,
            turn_s: 30.0,
            turn_rate_dps: None,
            turn_radius_m: None,
            roll_rate_rms_dps: 18.8,
            pitch_rate_rms_dps: 8.9,
            roll_period_s: (0.8, 1.4),
            pitch_period_s: (1.0, 1.8),
            yaw_rate_rms_dps: 1.5,
            yaw_period_s: (2.0, 5.0),
            heave_accel_rms_mps2: 0.5,
            heave_period_s: (1.0, 3.0),
            wave_rms_over_trial: false,
            wave_following: 0.0,
            gravity_mps2: 9.80665,
            compass_rate_hz: 10.0,
            compass_lag_s: 0.05,
            compass_noise_deg: 0.3,
            compass_variation_deg: -7.1,
            compass_deviation_deg: 2.0,
            compass_residual_deg: 0.2,
            compass_uncompensated_deg: [0.0; 3],
            compass_sentence: CompassSentence::Hdg,
            speed_variation_mps: 0.0,
            speed_period_s: 120.0,
            gnss_rate_hz: 0.0,
            gnss_latency_s: 0.15,
            gnss_speed_noise_mps: 0.05,
            truth_rate_hz: 100.0,
            faults: Faults::default(),
        }
    }
}

/// Largest RMS wave roll angle accepted, deg (peaks reach about 2.5 times this).
pub const MAX_ROLL_RMS_DEG: f64 = 25.0;
/// Largest RMS wave pitch angle accepted, deg.
pub const MAX_PITCH_RMS_DEG: f64 = 15.0;

/// RMS angle of a wave with RMS rate `rate_rms` and periods in `period_s`, deg (for the
/// middle period: rate / ω).
pub fn angle_rms_deg(rate_rms: f64, period_s: (f64, f64)) -> f64 {
    rate_rms * 0.5 * (period_s.0 + period_s.1) / std::f64::consts::TAU
}

/// Mean turn rate for a turn of `radius_m` at `speed_mps`, deg/s (rate = speed / radius).
pub fn turn_rate_for_radius_dps(speed_mps: f64, radius_m: f64) -> f64 {
    (speed_mps / radius_m).to_degrees()
}

impl SimConfig {
    /// Duration of each 180° turn, s: from the turn rate or radius when set.
    pub fn turn_duration_s(&self) -> f64 {
        match (self.turn_rate_dps, self.turn_radius_m) {
            (Some(rate), _) => 180.0 / rate,
            (None, Some(radius)) => 180.0 / turn_rate_for_radius_dps(self.speed_mps, radius),
            (None, None) => self.turn_s,
        }
    }

    /// Parses a whole trial from TOML (missing keys take the default trial's values).
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    pub fn lever_arm(&self) -> Vector3<f64> {
        Vector3::from(self.lever_arm_m)
    }

    /// Speed through the water at `t_s` and its rate of change: (m/s, m/s²).
    pub fn speed_at(&self, t_s: f64) -> (f64, f64) {
        if self.speed_variation_mps == 0.0 {
            return (self.speed_mps, 0.0);
        }
        let w = std::f64::consts::TAU / self.speed_period_s;
        let (s, c) = (w * t_s).sin_cos();
        (
            self.speed_mps + self.speed_variation_mps * s,
            self.speed_variation_mps * w * c,
        )
    }

    /// Checks the settings that would make the simulation meaningless.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("duration_s", self.duration_s),
            ("imu_rate_hz", self.imu_rate_hz),
            ("compass_rate_hz", self.compass_rate_hz),
            ("truth_rate_hz", self.truth_rate_hz),
            ("gravity_mps2", self.gravity_mps2),
        ];
        if let Some((name, v)) = crate::validate::first_not_positive(&positive) {
            return Err(format!("{name} = {v}: must be finite and > 0"));
        }
        let non_negative = [
            ("gyro_arw_deg_rt_h", self.gyro_arw_deg_rt_h),
            ("gyro_bias_rw_dps_rt_s", self.gyro_bias_rw_dps_rt_s),
            ("gyro_bias_gm_dps", self.gyro_bias_gm_dps),
            ("accel_noise_mg", self.accel_noise_mg),
            ("speed_mps", self.speed_mps),
            ("leg_s", self.leg_s),
            ("turn_s", self.turn_s),
            ("roll_rate_rms_dps", self.roll_rate_rms_dps),
            ("pitch_rate_rms_dps", self.pitch_rate_rms_dps),
            ("yaw_rate_rms_dps", self.yaw_rate_rms_dps),
            ("heave_accel_rms_mps2", self.heave_accel_rms_mps2),
            ("compass_lag_s", self.compass_lag_s),
            ("compass_noise_deg", self.compass_noise_deg),
            ("speed_variation_mps", self.speed_variation_mps),
            ("gnss_rate_hz", self.gnss_rate_hz),
            ("gnss_latency_s", self.gnss_latency_s),
            ("gnss_speed_noise_mps", self.gnss_speed_noise_mps),
        ];
        if let Some((name, v)) = crate::validate::first_negative(&non_negative) {
            return Err(format!("{name} = {v}: must be finite and >= 0"));
        }
        if let Some((name, v)) = crate::validate::first_not_positive(&[
            ("gyro_bias_gm_tau_s", self.gyro_bias_gm_tau_s),
            ("speed_period_s", self.speed_period_s),
            ("turn_rate_dps", self.turn_rate_dps.unwrap_or(1.0)),
            ("turn_radius_m", self.turn_radius_m.unwrap_or(1.0)),
        ]) {
            return Err(format!("{name} = {v}: must be finite and > 0"));
        }
        let finite = [
            ("initial_course_deg", self.initial_course_deg),
            ("compass_variation_deg", self.compass_variation_deg),
            ("compass_deviation_deg", self.compass_deviation_deg),
            ("compass_residual_deg", self.compass_residual_deg),
            (
                "compass_uncompensated_deg[0]",
                self.compass_uncompensated_deg[0],
            ),
            (
                "compass_uncompensated_deg[1]",
                self.compass_uncompensated_deg[1],
            ),
            (
                "compass_uncompensated_deg[2]",
                self.compass_uncompensated_deg[2],
            ),
            ("gnss_antenna_m[0]", self.gnss_antenna_m[0]),
            ("gnss_antenna_m[1]", self.gnss_antenna_m[1]),
            ("gnss_antenna_m[2]", self.gnss_antenna_m[2]),
        ];
        if let Some((name, v)) = finite.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!("{name} = {v}: must be finite"));
        }
        if self.speed_variation_mps > self.speed_mps {
            return Err(format!(
                "speed_variation_mps = {}: at most speed_mps ({}), a boat does not sail backwards",
                self.speed_variation_mps, self.speed_mps
            ));
        }
        if self.gnss_rate_hz > 20.0 {
            return Err(format!(
                "gnss_rate_hz = {}: at most 20 Hz",
                self.gnss_rate_hz
            ));
        }
        if self.turn_rate_dps.is_some() && self.turn_radius_m.is_some() {
            return Err("turn_rate_dps and turn_radius_m: give one, not both".into());
        }
        if self.turn_radius_m.is_some() && self.speed_mps <= 0.0 {
            return Err(format!(
                "turn_radius_m needs speed_mps > 0 (speed_mps = {})",
                self.speed_mps
            ));
        }
        for (name, (lo, hi)) in [
            ("roll_period_s", self.roll_period_s),
            ("pitch_period_s", self.pitch_period_s),
            ("yaw_period_s", self.yaw_period_s),
            ("heave_period_s", self.heave_period_s),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
                return Err(format!(
                    "{name} = ({lo}, {hi}): want 0 < min <= max, finite"
                ));
            }
        }
        // Keep the waves inside what an Euler-angle filter (and a boat) can live with.
        for (name, rate, period, max) in [
            (
                "roll_rate_rms_dps",
                self.roll_rate_rms_dps,
                self.roll_period_s,
                MAX_ROLL_RMS_DEG,
            ),
            (
                "pitch_rate_rms_dps",
                self.pitch_rate_rms_dps,
                self.pitch_period_s,
                MAX_PITCH_RMS_DEG,
            ),
        ] {
            let angle_rms = angle_rms_deg(rate, period);
            if angle_rms > max {
                return Err(format!(
                    "{name} = {rate} at periods {period:?} s: an RMS angle of {angle_rms:.1}° \
                     (over {max}°); lower the rate or the period"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.wave_following) {
            return Err(format!(
                "wave_following = {}: must be in [0, 1]",
                self.wave_following
            ));
        }
        if let Some(st) = self.faults.host_stall {
            if !(st.start_s.is_finite() && st.length_s.is_finite() && st.length_s >= 0.0) {
                return Err(format!(
                    "host_stall = ({}, {}): want a finite start and a length >= 0",
                    st.start_s, st.length_s
                ));
            }
        }
        if self.imu_baud == 0 {
            return Err("imu_baud = 0: must be > 0".into());
        }
        let bytes_per_s = self.imu_rate_hz * self.imu_format.frame_len() as f64 * 10.0;
        if bytes_per_s > self.imu_baud as f64 {
            return Err(format!(
                "imu_baud = {}: {} Hz of {}-byte frames needs at least {} baud",
                self.imu_baud,
                self.imu_rate_hz,
                self.imu_format.frame_len(),
                bytes_per_s.ceil()
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_round_trip_and_the_bad_key_is_named() {
        let mut cfg = SeaState::Rough.config();
        GyroClass::Mems.apply(&mut cfg);
        cfg.compass_sentence = CompassSentence::Hdt;
        cfg.turn_radius_m = Some(25.0);
        let text = toml::to_string(&cfg).unwrap();
        assert_eq!(SimConfig::from_toml(&text).unwrap(), cfg);
        let partial = SimConfig::from_toml("seed = 4\ncompass_sentence = \"hdm\"\n").unwrap();
        assert_eq!(partial.seed, 4);
        assert_eq!(partial.compass_sentence, CompassSentence::Hdm);
        assert_eq!(
            partial.roll_rate_rms_dps,
            SimConfig::default().roll_rate_rms_dps
        );
        let err = SimConfig::from_toml("roll_rate_mean = 3.0\n").unwrap_err();
        assert!(err.contains("roll_rate_mean"), "{err}");
    }

    #[test]
    fn validation_names_the_key() {
        let bad = |f: fn(&mut SimConfig), key: &str| {
            let mut c = SimConfig::default();
            f(&mut c);
            let err = c.validate().unwrap_err();
            assert!(err.contains(key), "{key}: {err}");
        };
        bad(|c| c.heave_accel_rms_mps2 = -1.0, "heave_accel_rms_mps2");
        bad(|c| c.roll_period_s = (2.0, 1.0), "roll_period_s");
        bad(|c| c.yaw_period_s = (0.0, 1.0), "yaw_period_s");
        bad(|c| c.gyro_bias_gm_tau_s = 0.0, "gyro_bias_gm_tau_s");
        bad(
            |c| c.compass_uncompensated_deg[1] = f64::NAN,
            "compass_uncompensated_deg[1]",
        );
        bad(|c| c.turn_radius_m = Some(-3.0), "turn_radius_m");
        bad(|c| c.compass_noise_deg = f64::INFINITY, "compass_noise_deg");
        bad(
            |c| c.faults.host_stall = Some(super::super::stall::HostStall::new(10.0, -1.0)),
            "host_stall",
        );
        // 40 deg/s RMS at 8 s would roll ±50° RMS.
        bad(
            |c| {
                c.roll_rate_rms_dps = 40.0;
                c.roll_period_s = (7.0, 9.0);
            },
            "roll_rate_rms_dps",
        );
        for s in [
            SeaState::Calm,
            SeaState::Seed,
            SeaState::Moderate,
            SeaState::Rough,
            SeaState::Beam,
        ] {
            s.config().validate().unwrap();
            assert_eq!(s.as_str().parse::<SeaState>(), Ok(s));
        }
        assert!("choppy".parse::<SeaState>().unwrap_err().contains("rough"));
        assert_eq!(SeaState::Seed.config(), SimConfig::default());
    }
}
