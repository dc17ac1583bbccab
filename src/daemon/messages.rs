//! The JSON payloads published over zenoh (SPEC §4). Field names are the stable contract;
//! fields may be added. Documented in the README ("What it publishes").

use serde::{Deserialize, Serialize};

use crate::estimator::Estimate;

/// `{prefix}/attitude`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AttitudeMsg {
    pub imu_time_s: f64,
    pub time_unix_s: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
    pub rate_dps: [f64; 3],
    pub std_deg: [f64; 3],
    pub status: String,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

impl AttitudeMsg {
    pub fn new(e: &Estimate, time_unix_s: f64, status: &str) -> Self {
        Self {
            imu_time_s: e.imu_time_s,
            time_unix_s,
            roll_deg: e.roll_deg,
            pitch_deg: e.pitch_deg,
            yaw_deg: e.yaw_deg,
            rate_dps: e.rate_dps,
            std_deg: e.std_deg,
            status: status.to_string(),
            zid: None,
        }
    }
}

/// `{prefix}/gyro_bias`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroBiasMsg {
    pub imu_time_s: f64,
    pub time_unix_s: f64,
    pub bias_dps: [f64; 3],
    pub std_dps: [f64; 3],
    pub converged: bool,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

impl GyroBiasMsg {
    pub fn new(e: &Estimate, time_unix_s: f64) -> Self {
        Self {
            imu_time_s: e.imu_time_s,
            time_unix_s,
            bias_dps: e.bias_dps,
            std_dps: e.bias_std_dps,
            converged: e.converged,
            zid: None,
        }
    }
}

/// Per-sensor counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorStatus {
    pub port: String,
    /// "opening" | "open" | "lost".
    pub state: String,
    /// Frames (IMU) or heading sentences (compass) decoded.
    pub frames: u64,
    /// Measured over the last status period, Hz.
    pub rate_hz: f64,
    /// Bad CRC (IMU) or bad NMEA checksum (compass).
    pub checksum_errors: u64,
    /// IMU: garbage bytes skipped; compass: malformed, out-of-range and other sentences.
    pub bad_input: u64,
    /// IMU only: sequence gaps and the frames lost in them; NaN/inf fields.
    pub seq_gaps: u64,
    pub frames_lost: u64,
    pub non_finite: u64,
    /// Host seconds since the last decoded sample (null before the first).
    pub last_sample_age_s: Option<f64>,
    pub opens: u64,
    pub losses: u64,
    pub last_error: String,
    /// IMU only: the configured rate (`estimator.imu_rate_hz`) `rate_hz` is judged against.
    #[serde(default)]
    pub nominal_rate_hz: Option<f64>,
    /// IMU only: bytes keep arriving but no frame decodes (wrong format or baud?).
    #[serde(default)]
    pub undecodable: bool,
    /// IMU only: host seconds spent undecodable since the start.
    #[serde(default)]
    pub undecodable_s: f64,
    /// IMU only: gaps longer than the sequence counter's period (whole wraps), found from the
    /// host clock after a stall or an outage; their frames are in `frames_lost`.
    #[serde(default)]
    pub wrap_gaps: u64,
    /// IMU only: times the host clock and the counter could not settle IMU time after a stall
    /// (it may be off by up to a counter period): attitude σ widened, status `degraded`.
    #[serde(default)]
    pub time_unresolved: u64,
}

/// Filter counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FilterStatusMsg {
    pub status: String,
    pub converged: bool,
    pub accel_updates: u64,
    pub accel_rejected: u64,
    pub compass_updates: u64,
    pub compass_rejected: u64,
    pub reinitializations: u64,
    /// Re-initialisations for a numerical reason (never expected: each is logged).
    pub numerical_reinitializations: u64,
    /// Filters started from the bias carried across a re-initialisation.
    pub carried_bias_starts: u64,
    /// Filters started from the state file's bias.
    pub warm_starts: u64,
    /// Warm or carried biases the data contradicted (the filter then started cold).
    pub warm_start_rejected: u64,
    /// Gyro axis samples beyond the unit's range, held back as an impossible step, and steps
    /// that persisted and were taken as real.
    pub gyro_out_of_range: u64,
    pub gyro_step_rejected: u64,
    pub gyro_step_accepted: u64,
    /// Accelerometer axis samples beyond the unit's range.
    pub accel_out_of_range: u64,
    /// Times the accelerometer or the compass, over a second, contradicted the attitude.
    pub accel_contradictions: u64,
    pub compass_contradictions: u64,
    pub gyro_invalid_frames: u64,
    pub accel_invalid_frames: u64,
    /// IMU gaps coasted over (longer than 0.1 s): attitude σ widened, status `degraded` until
    /// the accelerometer and compass bring it back.
    #[serde(default)]
    pub long_gaps: u64,
    /// Headings not used because their time was unknown (a backlog of several in one read,
    /// or IMU time unsettled after a stall).
    #[serde(default)]
    pub compass_untimed: u64,
}

/// Queue counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QueueStatus {
    pub capacity: usize,
    pub drops: u64,
    pub max_depth: u64,
}

/// The hand-over to zenoh in `{prefix}/status`: the outbox between the filter thread and the
/// publishing thread, failed puts, and late joiners' queries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PublishStatus {
    /// Messages the outbox holds at most.
    pub capacity: usize,
    /// Messages dropped (oldest first) because the publishing thread fell behind.
    pub drops: u64,
    /// The most messages waiting at once.
    pub max_depth: u64,
    /// Puts zenoh refused.
    pub put_failures: u64,
    /// Queries received.
    pub queries: u64,
    /// Queries dropped unanswered because answers were held up (a querier on a stalled link).
    pub queries_dropped: u64,
}

/// The warm-start state file in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StateStatus {
    /// The state directory (null: no state kept).
    pub dir: Option<String>,
    /// The filter was handed the file's bias at this start.
    pub loaded: bool,
    /// Wall-clock age of the loaded file at the start, s.
    pub loaded_age_s: Option<f64>,
    /// Why this start was cold (null after a warm start): "no_state_dir", "no_file",
    /// "unreadable", "corrupt", "version", "stale", "future", "installation", "rejected".
    pub cold_start_reason: Option<String>,
    /// The same, in words (the log has it too).
    pub cold_start_detail: Option<String>,
    /// Cold starts in spite of a state file (every reason but no_state_dir and no_file).
    pub cold_starts: u64,
    pub writes: u64,
    pub write_errors: u64,
    /// Host seconds since the last successful write (null before the first).
    pub last_write_age_s: Option<f64>,
}

/// The recording in `{prefix}/status` (all zero, `dir` null, without `[record]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RecordStatus {
    /// The recording root (null: not recording).
    pub dir: Option<String>,
    /// Segments opened by this run.
    pub segments: u64,
    /// Chunk bytes recorded by this run.
    pub bytes: u64,
    /// Failed writes, retries included.
    pub write_errors: u64,
    /// Stretches of write failure, each ended by the next good write.
    pub episodes: u64,
    /// Chunks not recorded (or not known to have reached the disk).
    pub chunks_lost: u64,
    /// Writing now (false while failing, and without `[record]`).
    pub recording: bool,
}

/// `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusMsg {
    pub time_unix_s: f64,
    pub imu_time_s: f64,
    pub uptime_s: f64,
    /// "ok" (converged), "initializing", "converging", "degraded".
    pub health: String,
    /// Why health is `degraded` beyond the filter's own status: "imu_rate_low: …",
    /// "imu_rate_high: …", "imu_undecodable: …" (empty otherwise).
    #[serde(default)]
    pub health_reasons: Vec<String>,
    pub imu: SensorStatus,
    pub compass: SensorStatus,
    pub filter: FilterStatusMsg,
    pub queue: QueueStatus,
    #[serde(default)]
    pub publish: PublishStatus,
    #[serde(default)]
    pub state: StateStatus,
    #[serde(default)]
    pub record: RecordStatus,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

/// `{prefix}/telemetry`: compact and rounded, for the 3G / wireless-LAN link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TelemetryMsg {
    /// IMU time, s (0.01 s).
    pub t: f64,
    /// Host UTC time, s (0.01 s).
    pub utc: f64,
    /// Roll, pitch, yaw, deg (0.01°).
    pub rpy: [f64; 3],
    /// σ of roll, pitch, yaw, deg (0.001°).
    pub sd: [f64; 3],
    /// Gyro biases, deg/s (0.0001 deg/s).
    pub b: [f64; 3],
    /// Filter status.
    pub st: String,
    /// IMU and compass port open.
    pub imu: bool,
    pub cmp: bool,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

fn round(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

impl TelemetryMsg {
    pub fn new(
        e: &Estimate,
        time_unix_s: f64,
        status: &str,
        imu_ok: bool,
        compass_ok: bool,
    ) -> Self {
        Self {
            t: round(e.imu_time_s, 0.01),
            utc: round(time_unix_s, 0.01),
            rpy: [
                round(e.roll_deg, 0.01),
                round(e.pitch_deg, 0.01),
                round(e.yaw_deg, 0.01),
            ],
            sd: e.std_deg.map(|v| round(v, 0.001)),
            b: e.bias_dps.map(|v| round(v, 1e-4)),
            st: status.to_string(),
            imu: imu_ok,
            cmp: compass_ok,
            zid: None,
        }
    }
}
