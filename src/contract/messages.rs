//! The messages the daemon publishes, typed: field names and enum words are the stable
//! contract (fields may be added, never renamed); documented in docs/interface.md. How a
//! message becomes bytes is the format's business (`json.rs`); this file only says what is
//! in it.

use serde::{Deserialize, Serialize};

/// The filter's status word: `status` of attitude and of the filter counters, `st` of
/// telemetry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterState {
    #[default]
    Initializing,
    Converging,
    Converged,
    Degraded,
    /// A word this build does not know (from a newer daemon): read, never sent.
    #[serde(other)]
    Unknown,
}

impl FilterState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Initializing => "initializing",
            Self::Converging => "converging",
            Self::Converged => "converged",
            Self::Degraded => "degraded",
            Self::Unknown => "unknown",
        }
    }
}

/// The daemon's health in `status`: the filter's status with `converged` read as `ok`, and
/// `degraded` also when a sensor is in trouble (`health_reasons`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Health {
    Ok,
    #[default]
    Initializing,
    Converging,
    Degraded,
    /// A word this build does not know (from a newer daemon): read, never sent.
    #[serde(other)]
    Unknown,
}

impl Health {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Initializing => "initializing",
            Self::Converging => "converging",
            Self::Degraded => "degraded",
            Self::Unknown => "unknown",
        }
    }
}

/// The state of one serial port, `state` of a sensor in `status`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PortState {
    /// Not yet opened, or waiting to reopen.
    #[default]
    Opening,
    Open,
    /// Failed, returned EOF or went silent: reopening.
    Lost,
    /// Not configured (an optional stream, `gnss.source = "none"`): never opened.
    Off,
    /// A word this build does not know (from a newer daemon): read, never sent.
    #[serde(other)]
    Unknown,
}

impl PortState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Opening => "opening",
            Self::Open => "open",
            Self::Lost => "lost",
            Self::Off => "off",
            Self::Unknown => "unknown",
        }
    }
}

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
    pub status: FilterState,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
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

/// Per-sensor counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorStatus {
    pub port: String,
    pub state: PortState,
    /// Frames (IMU), heading sentences (compass) or reports (GNSS) decoded.
    pub frames: u64,
    /// Measured over the last status period, Hz.
    pub rate_hz: f64,
    /// Bad CRC (IMU) or bad NMEA checksum (compass).
    pub checksum_errors: u64,
    /// IMU: garbage bytes skipped; compass: malformed lines, empty, out-of-range or not-valid
    /// headings; GNSS: malformed lines and bad fields.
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
    /// Compass and GNSS: well-formed lines of types not read here (GSV, GSA, AIS, proprietary
    /// sentences; gpsd's VERSION, DEVICES, WATCH and other classes): normal traffic, counted
    /// apart from `bad_input`.
    #[serde(default)]
    pub other: u64,
    /// Compass and GNSS: the instruments seen on the port (a sentence address; a GNSS talker
    /// or gpsd device) and which one is used (docs/wire-formats.md §2.7, §3.7); empty before
    /// the first, and for the IMU.
    #[serde(default)]
    pub sources: Vec<SourceStatus>,
    /// Compass and GNSS: times the source in use stopped and another took its place.
    #[serde(default)]
    pub source_switches: u64,
    /// Compass: the declination for magnetic headings (HDM, HDG without variation), deg, E
    /// positive; null when none is known.
    #[serde(default)]
    pub declination_deg: Option<f64>,
    /// Compass: where the last heading's declination came from: `sentence` (HDG's own
    /// variation), `gnss` (the receiver's stated variation), `wmm2025` (the model at the
    /// receiver's position), `config`, `none` (a magnetic heading taken as true: a health
    /// reason) or `not_needed` (a true heading); null before the first heading.
    #[serde(default)]
    pub declination_source: Option<String>,
    /// Compass and GNSS: sentences longer than NMEA's 82 characters that were read (up to
    /// 256; also counted by type above).
    #[serde(default)]
    pub long_sentences: u64,
}

/// One instrument on a port that carries several, in [`SensorStatus::sources`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceStatus {
    /// Its sentence address: `HCHDG`, `GPTHS`, `PASHR`.
    pub name: String,
    /// Whether its values are the ones used.
    pub selected: bool,
    /// Valid values used.
    pub used: u64,
    /// Valid values not used (another source was in use).
    pub ignored: u64,
    /// Its mean difference from the source in use, deg (this one minus that one); null for
    /// the one in use and before a comparison.
    pub mean_difference_deg: Option<f64>,
    /// Whether it disagrees with the source in use beyond their σ: a health reason.
    pub disagrees: bool,
}

/// Filter counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FilterStatusMsg {
    /// The filter behind the estimate: "report" (the source report's EKF) or "ins" (the
    /// inertial navigator). Absent from older daemons (which ran the report's).
    #[serde(default = "report_filter")]
    pub kind: String,
    pub status: FilterState,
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
    /// The compass deviation curve and lag learnt in flight (docs/model.md §14), once any part
    /// is identified; null before, and without `estimator.learn_deviation`.
    #[serde(default)]
    pub deviation: Option<DeviationMsg>,
    /// The deviation learner's counters (with `estimator.learn_deviation` and the report's
    /// filter; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deviation_learner: Option<DeviationLearnerStatusMsg>,
    /// The navigator's measurements (with `kind` "ins"; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigator: Option<NavigatorStatusMsg>,
}

/// A compass deviation curve A + B sin ψ + C cos ψ and lag, with σ (`filter.deviation`;
/// docs/model.md §14).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeviationMsg {
    /// Constant deviation, deg; null when unknown (no course over ground yet).
    pub a_deg: Option<f64>,
    pub b_deg: f64,
    pub c_deg: f64,
    /// Compass lag: delay from the heading's instant to the line's arrival, s.
    pub lag_s: f64,
    pub std: DeviationStdMsg,
}

/// The 1σ of a [`DeviationMsg`]'s terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeviationStdMsg {
    /// σ of A, deg; null when A is unknown.
    pub a_deg: Option<f64>,
    pub b_deg: f64,
    pub c_deg: f64,
    pub lag_s: f64,
}

/// The compass deviation learner's counters in `{prefix}/status`
/// (`filter.deviation_learner`; docs/model.md §14).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviationLearnerStatusMsg {
    /// Headings that updated the curve, and gated out (χ²(1) 99.9 %).
    pub headings_used: u64,
    pub headings_rejected: u64,
    /// Headings before enough gyro history (just after a start or a break).
    pub headings_unreferenced: u64,
    /// Courses over ground that updated A, and gated out.
    pub courses_used: u64,
    pub courses_rejected: u64,
    /// Non-finite or impossible inputs, ignored.
    pub nonfinite_inputs: u64,
    /// Times the gyro heading was broken (a gyro step too long, a run of rejections).
    pub reference_breaks: u64,
    /// Times the covariance stopped being valid and the learner went back to its seed.
    pub numerical_resets: u64,
    /// Seeds handed to the learner and not used because a value or σ was out of its range (the
    /// configured seed and the state file's curve are checked before they get there, so this
    /// stays 0 unless one gets past those checks).
    pub seeds_rejected: u64,
}

fn report_filter() -> String {
    "report".into()
}

/// The inertial navigator's measurement counters in `{prefix}/status` (`filter.navigator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavigatorStatusMsg {
    /// The sea's pseudo-measurements (along, across, level) applied and gated out.
    pub sea_updates: u64,
    pub sea_rejected: u64,
    /// GNSS velocities applied and gated out.
    pub gnss_velocity_updates: u64,
    pub gnss_velocity_rejected: u64,
    /// Times the mean track started again at the roll centre: after GNSS aiding, or when the
    /// hull was farther from it than the waves explain (a speed or current the sea's states
    /// did not follow).
    #[serde(default)]
    pub track_resets: u64,
}

/// Queue counters in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QueueStatus {
    pub capacity: usize,
    pub drops: u64,
    pub max_depth: u64,
    /// Times the filter thread woke to take what was queued (with `filter_thread.batch_reads`,
    /// about once a publication; otherwise about once a read).
    pub wakeups: u64,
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

/// The daemon's zenoh connections in `{prefix}/status`, as a look four times a second sees them:
/// whether the shore router (or a boat router) is connected, and how often it came and went.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ZenohStatus {
    /// Routers connected now.
    pub routers: u64,
    /// Peers connected now (local consumers in peer mode; clients are not counted).
    pub peers: u64,
    /// Times the session went from no router to at least one (the first connection counts).
    pub router_connects: u64,
    /// Times it went from at least one router to none.
    pub router_losses: u64,
    /// The `connect` endpoints off this host that run without the telemetry link's settings
    /// (capped send buffer, downsampling, short lease): over a slow link their samples queue.
    pub connects_without_link_settings: Vec<String>,
}

/// The warm-start state file in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StateStatus {
    /// The state directory (null: no state kept).
    pub dir: Option<String>,
    /// The filter was handed the file's bias at this start.
    pub loaded: bool,
    /// Age of the loaded file at the start, s.
    pub loaded_age_s: Option<f64>,
    /// The clock that age came from: "boot" (written in this boot: the monotonic clock),
    /// "wall_clock", or "unknown" (the clock was not synchronised at the write, or is not
    /// now: the file was taken as old as `state.max_age_h` allows). Absent from older daemons.
    pub loaded_age_from: Option<String>,
    /// Whether the kernel holds the host's wall clock synchronised (null: cannot tell).
    pub clock_synced: Option<bool>,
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
    /// Writing the open segment's `run.mcap` now (`[record] mcap`).
    pub mcap: bool,
    /// MCAP writes that failed; each ends that segment's MCAP (the raw capture goes on).
    pub mcap_errors: u64,
}

/// The GNSS aiding in `{prefix}/status` (docs/interface.md §2.3).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GnssStatus {
    /// Where reports come from: `gpsd`, `serial` or `none`.
    pub source: String,
    /// What the filter's turn term used at the latest frame: `gnss` (the receiver's speed),
    /// `configured` (`estimator.speed_mps`) or `none`. `gnss` is "aided".
    pub aiding: String,
    /// The fix the receiver last stated: `none`, `2d`, `3d` (null before any).
    pub fix: Option<String>,
    /// The latest valid speed over ground, m/s, and course over ground, deg (null before any).
    pub speed_mps: Option<f64>,
    pub track_deg: Option<f64>,
    /// Reports whose speed was used; reports saying there is no fix; times the aiding lapsed
    /// from GNSS to the fallback (an outage, a lost fix).
    pub speeds_used: u64,
    pub no_fix: u64,
    pub lapses: u64,
    /// Reports whose speed no hull can have (beyond `gnss_max_speed_mps` or a jump beyond
    /// `gnss_max_accel_mps2`): speed, course and climb not used. Absent from older daemons.
    #[serde(default)]
    pub speeds_refused: u64,
    /// Host UTC when the latest timed report arrived minus the UTC of its fix, s: the
    /// receiver's (and gpsd's) latency plus the host clock's error against GNSS time. Every
    /// `time_unix_s` the daemon publishes is host time; a second or more here says that clock
    /// is off. Null before a report with a time.
    #[serde(default)]
    pub fix_delay_s: Option<f64>,
    /// The receiver's satellites used and HDOP (GGA, gpsd SKY), and vertical speed (gpsd TPV
    /// `climb`), m/s, as last stated (null before).
    #[serde(default)]
    pub satellites: Option<u32>,
    #[serde(default)]
    pub hdop: Option<f64>,
    #[serde(default)]
    pub climb_mps: Option<f64>,
    /// The speed error the receiver states (gpsd TPV `eps`, 95 %), m/s: shown, not used
    /// (gpsd derives it from assumed range errors, often far above the real one).
    #[serde(default)]
    pub speed_err_mps: Option<f64>,
}

/// `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusMsg {
    pub time_unix_s: f64,
    pub imu_time_s: f64,
    pub uptime_s: f64,
    pub health: Health,
    /// Why health is `degraded` beyond the filter's own status: "imu_rate_low: …",
    /// "imu_rate_high: …", "imu_undecodable: …" (empty otherwise).
    #[serde(default)]
    pub health_reasons: Vec<String>,
    pub imu: SensorStatus,
    pub compass: SensorStatus,
    /// The GNSS stream: its reports (`frames`), checksum errors, bad input (malformed lines,
    /// bad fields; not the other sentences and gpsd classes a receiver sends), port state.
    /// Absent from older daemons.
    #[serde(default)]
    pub gnss: SensorStatus,
    #[serde(default)]
    pub aiding: GnssStatus,
    pub filter: FilterStatusMsg,
    pub queue: QueueStatus,
    #[serde(default)]
    pub publish: PublishStatus,
    /// Absent from older daemons.
    #[serde(default)]
    pub zenoh: ZenohStatus,
    #[serde(default)]
    pub state: StateStatus,
    #[serde(default)]
    pub record: RecordStatus,
    /// The byte-stream outputs (NMEA 0183, TSS1, Signal K), one entry per sink; empty when
    /// none is configured.
    #[serde(default)]
    pub outputs: Vec<OutputStatus>,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

/// One byte-stream output's sink in `{prefix}/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OutputStatus {
    /// `nmea0183`, `tss1` or `signalk`.
    pub profile: String,
    /// Where: `udp HOST:PORT`, `tcp HOST:PORT` (a server) or `serial PATH BAUD`.
    pub sink: String,
    /// Open now (a TCP server listening, a serial port open).
    pub open: bool,
    pub opens: u64,
    /// Frames (sentences, strings, deltas) and bytes written (to at least one TCP client).
    pub frames: u64,
    pub bytes: u64,
    /// Frames dropped: the sink not open, a full socket or line, a TCP client too far behind
    /// (counted once per client).
    pub dropped: u64,
    /// Failures opening or writing (each logged when it changes).
    pub errors: u64,
    /// TCP only: clients connected now, and clients refused beyond the limit.
    pub clients: u64,
    pub refused: u64,
    pub last_error: String,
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
    pub st: FilterState,
    /// IMU and compass port open.
    pub imu: bool,
    pub cmp: bool,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`. Absent from older daemons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

/// How far the heave can be trusted: `status` of `{prefix}/motion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeaveState {
    /// Just started or restarted, or the filter still tuning in: the heave may carry the
    /// start's transient.
    #[default]
    Settling,
    /// Settled, on an attitude the filter vouches for.
    Valid,
    /// The attitude it rests on is not trusted (re-initialising, degraded): not vouched for.
    Invalid,
    /// A word this build does not know (from a newer daemon): read, never sent.
    #[serde(other)]
    Unknown,
}

impl HeaveState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Settling => "settling",
            Self::Valid => "valid",
            Self::Invalid => "invalid",
            Self::Unknown => "unknown",
        }
    }
}

/// `{prefix}/motion`: heave (**positive up**) at the reference point and the output points,
/// and the sea's periods and amplitudes, at the attitude rate (docs/model.md §15).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionMsg {
    pub imu_time_s: f64,
    pub time_unix_s: f64,
    /// Heave of the reference point (the roll/pitch centre), m, positive up.
    pub heave_m: f64,
    /// Its rate, m/s, positive up.
    pub heave_velocity_mps: f64,
    /// Zero up-crossing periods over the window, s (null: fewer than three cycles in it): of the
    /// sea's vertical velocity (the median; null too for a sea too faint to claim one), and of
    /// roll and pitch (the mean).
    pub heave_period_s: Option<f64>,
    pub roll_period_s: Option<f64>,
    pub pitch_period_s: Option<f64>,
    /// 4 × the heave's standard deviation over the window, m.
    pub significant_heave_m: f64,
    /// Mean roll over the window, deg (starboard down positive).
    pub heel_deg: f64,
    /// Mean greatest roll of a cycle to port and to starboard, from upright, deg (positive;
    /// IEC 61162-1 HRM's roll amplitudes; null: no cycle yet).
    pub roll_amplitude_port_deg: Option<f64>,
    pub roll_amplitude_starboard_deg: Option<f64>,
    /// Heave of each configured output point (`estimator.heave.points_m`), m, positive up.
    pub points_heave_m: Vec<f64>,
    /// Delayed heave: the smoothed heave of the frame `delay_s` before this one
    /// (`imu_time_s − delay_s`), m, positive up; null while not ready, when the real-time
    /// heave was not valid then, or with delayed heave off (`delay_s` 0).
    pub delayed_heave_m: Option<f64>,
    pub delay_s: f64,
    pub status: HeaveState,
    /// The publishing session's zenoh id (the daemon's), as `attituded monitor` compares it with
    /// the id in the liveliness token `{prefix}/alive/<zid>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zid: Option<String>,
}

#[cfg(test)]
impl MotionMsg {
    /// A motion message for the output profiles' tests: heave `heave_m` at `imu_time_s` with
    /// `status`, every other field empty or zero.
    pub(crate) fn at(imu_time_s: f64, heave_m: f64, status: HeaveState) -> Self {
        Self {
            imu_time_s,
            time_unix_s: 0.0,
            heave_m,
            heave_velocity_mps: 0.0,
            heave_period_s: None,
            roll_period_s: None,
            pitch_period_s: None,
            significant_heave_m: 0.0,
            heel_deg: 0.0,
            roll_amplitude_port_deg: None,
            roll_amplitude_starboard_deg: None,
            points_heave_m: Vec::new(),
            delayed_heave_m: None,
            delay_s: 0.0,
            status,
            zid: None,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    //! Today's JSON for fixed messages, byte for byte: a renamed field, a changed enum word or
    //! a changed rounding fails here.

    use super::*;

    /// The attitude `crate::to_wire`'s tests make of their estimate, too.
    pub(crate) fn attitude(status: FilterState) -> AttitudeMsg {
        AttitudeMsg {
            imu_time_s: 123.456789,
            time_unix_s: UTC,
            roll_deg: -1.2345678,
            pitch_deg: 2.3456789,
            yaw_deg: 359.987654,
            rate_dps: [0.1, -0.25, 3.0],
            std_deg: [0.0123456, 0.0234567, 0.3456789],
            status,
            zid: None,
        }
    }

    pub(crate) fn gyro_bias() -> GyroBiasMsg {
        GyroBiasMsg {
            imu_time_s: 123.456789,
            time_unix_s: UTC,
            bias_dps: [0.00123456, -0.00234567, 0.0345678],
            std_dps: [0.0001, 0.0002, 0.0003],
            converged: true,
            zid: None,
        }
    }

    /// Telemetry rounds what it carries (`TelemetryMsg::new`): these are the estimate's values
    /// rounded, as f64 arithmetic gives them.
    pub(crate) fn telemetry() -> TelemetryMsg {
        TelemetryMsg {
            t: 123.46000000000001,
            utc: 1700000000.1200001,
            rpy: [-1.23, 2.35, 359.99],
            sd: [0.012, 0.023, 0.34600000000000003],
            b: [0.0012000000000000001, -0.0023, 0.0346],
            st: FilterState::Converging,
            imu: true,
            cmp: false,
            zid: None,
        }
    }

    pub(crate) const UTC: f64 = 1_700_000_000.123456;
    const ZID: &str = "a1b2c3d4e5f60718";

    fn json<T: Serialize>(m: &T) -> String {
        serde_json::to_string(m).unwrap()
    }

    #[test]
    fn attitude_json_is_pinned() {
        let m = AttitudeMsg {
            zid: Some(ZID.into()),
            ..attitude(FilterState::Converged)
        };
        assert_eq!(
            json(&m),
            r#"{"imu_time_s":123.456789,"time_unix_s":1700000000.123456,"roll_deg":-1.2345678,"pitch_deg":2.3456789,"yaw_deg":359.987654,"rate_dps":[0.1,-0.25,3.0],"std_deg":[0.0123456,0.0234567,0.3456789],"status":"converged","zid":"a1b2c3d4e5f60718"}"#
        );
        assert_eq!(
            json(&attitude(FilterState::Degraded)),
            r#"{"imu_time_s":123.456789,"time_unix_s":1700000000.123456,"roll_deg":-1.2345678,"pitch_deg":2.3456789,"yaw_deg":359.987654,"rate_dps":[0.1,-0.25,3.0],"std_deg":[0.0123456,0.0234567,0.3456789],"status":"degraded"}"#
        );
    }

    #[test]
    fn gyro_bias_json_is_pinned() {
        let m = GyroBiasMsg {
            zid: Some(ZID.into()),
            ..gyro_bias()
        };
        assert_eq!(
            json(&m),
            r#"{"imu_time_s":123.456789,"time_unix_s":1700000000.123456,"bias_dps":[0.00123456,-0.00234567,0.0345678],"std_dps":[0.0001,0.0002,0.0003],"converged":true,"zid":"a1b2c3d4e5f60718"}"#
        );
    }

    #[test]
    fn telemetry_json_is_pinned() {
        let m = TelemetryMsg {
            zid: Some(ZID.into()),
            ..telemetry()
        };
        assert_eq!(
            json(&m),
            r#"{"t":123.46000000000001,"utc":1700000000.1200001,"rpy":[-1.23,2.35,359.99],"sd":[0.012,0.023,0.34600000000000003],"b":[0.0012000000000000001,-0.0023,0.0346],"st":"converging","imu":true,"cmp":false,"zid":"a1b2c3d4e5f60718"}"#
        );
    }

    #[test]
    fn motion_json_is_pinned() {
        let m = MotionMsg {
            imu_time_s: 123.456789,
            time_unix_s: UTC,
            heave_m: -0.25,
            heave_velocity_mps: 0.125,
            heave_period_s: Some(8.5),
            roll_period_s: Some(6.25),
            pitch_period_s: None,
            significant_heave_m: 1.5,
            heel_deg: -1.75,
            roll_amplitude_port_deg: Some(3.5),
            roll_amplitude_starboard_deg: None,
            points_heave_m: vec![-0.375],
            delayed_heave_m: Some(0.0625),
            delay_s: 90.0,
            status: HeaveState::Settling,
            zid: Some(ZID.into()),
        };
        assert_eq!(
            json(&m),
            r#"{"imu_time_s":123.456789,"time_unix_s":1700000000.123456,"heave_m":-0.25,"heave_velocity_mps":0.125,"heave_period_s":8.5,"roll_period_s":6.25,"pitch_period_s":null,"significant_heave_m":1.5,"heel_deg":-1.75,"roll_amplitude_port_deg":3.5,"roll_amplitude_starboard_deg":null,"points_heave_m":[-0.375],"delayed_heave_m":0.0625,"delay_s":90.0,"status":"settling","zid":"a1b2c3d4e5f60718"}"#
        );
        for (h, w) in [
            (HeaveState::Settling, "settling"),
            (HeaveState::Valid, "valid"),
            (HeaveState::Invalid, "invalid"),
        ] {
            assert_eq!((json(&h), h.as_str()), (format!("\"{w}\""), w));
            assert_eq!(serde_json::from_str::<HeaveState>(&json(&h)).unwrap(), h);
        }
        assert_eq!(
            serde_json::from_str::<HeaveState>("\"drifting\"").unwrap(),
            HeaveState::Unknown
        );
    }

    #[test]
    fn status_json_is_pinned() {
        let m = StatusMsg {
            time_unix_s: UTC,
            imu_time_s: 123.456789,
            uptime_s: 130.5,
            health: Health::Degraded,
            health_reasons: vec!["imu_rate_low: 500.0 Hz of 1000 Hz".into()],
            imu: SensorStatus {
                port: "/dev/ttyUSB0".into(),
                state: PortState::Open,
                frames: 123456,
                rate_hz: 999.5,
                checksum_errors: 1,
                bad_input: 2,
                seq_gaps: 3,
                frames_lost: 4,
                non_finite: 5,
                last_sample_age_s: Some(0.001),
                opens: 1,
                losses: 0,
                last_error: String::new(),
                nominal_rate_hz: Some(1000.0),
                undecodable: false,
                undecodable_s: 0.0,
                wrap_gaps: 6,
                time_unresolved: 7,
                other: 0,
                sources: Vec::new(),
                source_switches: 0,
                declination_deg: None,
                declination_source: None,
                long_sentences: 0,
            },
            compass: SensorStatus {
                port: "/dev/ttyUSB1".into(),
                state: PortState::Lost,
                frames: 1234,
                rate_hz: 0.0,
                last_sample_age_s: None,
                opens: 2,
                losses: 1,
                last_error: "read: EOF".into(),
                sources: vec![
                    SourceStatus {
                        name: "HEHDT".into(),
                        selected: true,
                        used: 1234,
                        ignored: 0,
                        mean_difference_deg: None,
                        disagrees: false,
                    },
                    SourceStatus {
                        name: "HCHDM".into(),
                        selected: false,
                        used: 0,
                        ignored: 617,
                        mean_difference_deg: Some(-4.5),
                        disagrees: true,
                    },
                ],
                source_switches: 1,
                declination_deg: Some(-7.3),
                declination_source: Some("wmm2025".into()),
                ..SensorStatus::default()
            },
            gnss: SensorStatus {
                port: "gpsd://127.0.0.1:2947".into(),
                state: PortState::Open,
                frames: 600,
                rate_hz: 5.0,
                checksum_errors: 1,
                bad_input: 2,
                last_sample_age_s: Some(0.1),
                opens: 1,
                ..SensorStatus::default()
            },
            aiding: GnssStatus {
                source: "gpsd".into(),
                aiding: "gnss".into(),
                fix: Some("3d".into()),
                speed_mps: Some(1.5),
                track_deg: Some(30.25),
                speeds_used: 590,
                no_fix: 10,
                lapses: 1,
                speeds_refused: 2,
                fix_delay_s: Some(0.25),
                satellites: Some(12),
                hdop: Some(0.9),
                climb_mps: Some(-0.1),
                speed_err_mps: Some(0.4),
            },
            filter: FilterStatusMsg {
                kind: "report".into(),
                status: FilterState::Converged,
                converged: true,
                accel_updates: 10,
                accel_rejected: 11,
                compass_updates: 12,
                compass_rejected: 13,
                reinitializations: 14,
                numerical_reinitializations: 15,
                carried_bias_starts: 16,
                warm_starts: 17,
                warm_start_rejected: 18,
                gyro_out_of_range: 19,
                gyro_step_rejected: 20,
                gyro_step_accepted: 21,
                accel_out_of_range: 22,
                accel_contradictions: 23,
                compass_contradictions: 24,
                gyro_invalid_frames: 25,
                accel_invalid_frames: 26,
                long_gaps: 27,
                compass_untimed: 28,
                deviation: None,
                deviation_learner: Some(DeviationLearnerStatusMsg {
                    headings_used: 34,
                    headings_rejected: 35,
                    headings_unreferenced: 36,
                    courses_used: 37,
                    courses_rejected: 38,
                    nonfinite_inputs: 39,
                    reference_breaks: 40,
                    numerical_resets: 41,
                    seeds_rejected: 42,
                }),
                navigator: Some(NavigatorStatusMsg {
                    sea_updates: 29,
                    sea_rejected: 30,
                    gnss_velocity_updates: 31,
                    gnss_velocity_rejected: 32,
                    track_resets: 33,
                }),
            },
            queue: QueueStatus {
                capacity: 4096,
                drops: 1,
                max_depth: 2,
                wakeups: 9,
            },
            publish: PublishStatus {
                capacity: 256,
                drops: 3,
                max_depth: 4,
                put_failures: 5,
                queries: 6,
                queries_dropped: 7,
            },
            zenoh: ZenohStatus {
                routers: 1,
                peers: 2,
                router_connects: 3,
                router_losses: 2,
                connects_without_link_settings: vec!["tcp/10.0.0.2:7447".into()],
            },
            state: StateStatus {
                dir: Some("/var/lib/attituded".into()),
                loaded: false,
                loaded_age_s: None,
                loaded_age_from: None,
                clock_synced: Some(true),
                cold_start_reason: Some("no_file".into()),
                cold_start_detail: Some("no state file yet".into()),
                cold_starts: 0,
                writes: 2,
                write_errors: 0,
                last_write_age_s: Some(12.5),
            },
            record: RecordStatus::default(),
            outputs: vec![OutputStatus {
                profile: "nmea0183".into(),
                sink: "udp 127.0.0.1:10110".into(),
                open: true,
                opens: 1,
                frames: 30,
                bytes: 900,
                dropped: 1,
                errors: 0,
                clients: 0,
                refused: 0,
                last_error: String::new(),
            }],
            zid: Some(ZID.into()),
        };
        assert_eq!(
            json(&m),
            r#"{"time_unix_s":1700000000.123456,"imu_time_s":123.456789,"uptime_s":130.5,"health":"degraded","health_reasons":["imu_rate_low: 500.0 Hz of 1000 Hz"],"imu":{"port":"/dev/ttyUSB0","state":"open","frames":123456,"rate_hz":999.5,"checksum_errors":1,"bad_input":2,"seq_gaps":3,"frames_lost":4,"non_finite":5,"last_sample_age_s":0.001,"opens":1,"losses":0,"last_error":"","nominal_rate_hz":1000.0,"undecodable":false,"undecodable_s":0.0,"wrap_gaps":6,"time_unresolved":7,"other":0,"sources":[],"source_switches":0,"declination_deg":null,"declination_source":null,"long_sentences":0},"compass":{"port":"/dev/ttyUSB1","state":"lost","frames":1234,"rate_hz":0.0,"checksum_errors":0,"bad_input":0,"seq_gaps":0,"frames_lost":0,"non_finite":0,"last_sample_age_s":null,"opens":2,"losses":1,"last_error":"read: EOF","nominal_rate_hz":null,"undecodable":false,"undecodable_s":0.0,"wrap_gaps":0,"time_unresolved":0,"other":0,"sources":[{"name":"HEHDT","selected":true,"used":1234,"ignored":0,"mean_difference_deg":null,"disagrees":false},{"name":"HCHDM","selected":false,"used":0,"ignored":617,"mean_difference_deg":-4.5,"disagrees":true}],"source_switches":1,"declination_deg":-7.3,"declination_source":"wmm2025","long_sentences":0},"gnss":{"port":"gpsd://127.0.0.1:2947","state":"open","frames":600,"rate_hz":5.0,"checksum_errors":1,"bad_input":2,"seq_gaps":0,"frames_lost":0,"non_finite":0,"last_sample_age_s":0.1,"opens":1,"losses":0,"last_error":"","nominal_rate_hz":null,"undecodable":false,"undecodable_s":0.0,"wrap_gaps":0,"time_unresolved":0,"other":0,"sources":[],"source_switches":0,"declination_deg":null,"declination_source":null,"long_sentences":0},"aiding":{"source":"gpsd","aiding":"gnss","fix":"3d","speed_mps":1.5,"track_deg":30.25,"speeds_used":590,"no_fix":10,"lapses":1,"speeds_refused":2,"fix_delay_s":0.25,"satellites":12,"hdop":0.9,"climb_mps":-0.1,"speed_err_mps":0.4},"filter":{"kind":"report","status":"converged","converged":true,"accel_updates":10,"accel_rejected":11,"compass_updates":12,"compass_rejected":13,"reinitializations":14,"numerical_reinitializations":15,"carried_bias_starts":16,"warm_starts":17,"warm_start_rejected":18,"gyro_out_of_range":19,"gyro_step_rejected":20,"gyro_step_accepted":21,"accel_out_of_range":22,"accel_contradictions":23,"compass_contradictions":24,"gyro_invalid_frames":25,"accel_invalid_frames":26,"long_gaps":27,"compass_untimed":28,"deviation":null,"deviation_learner":{"headings_used":34,"headings_rejected":35,"headings_unreferenced":36,"courses_used":37,"courses_rejected":38,"nonfinite_inputs":39,"reference_breaks":40,"numerical_resets":41,"seeds_rejected":42},"navigator":{"sea_updates":29,"sea_rejected":30,"gnss_velocity_updates":31,"gnss_velocity_rejected":32,"track_resets":33}},"queue":{"capacity":4096,"drops":1,"max_depth":2,"wakeups":9},"publish":{"capacity":256,"drops":3,"max_depth":4,"put_failures":5,"queries":6,"queries_dropped":7},"zenoh":{"routers":1,"peers":2,"router_connects":3,"router_losses":2,"connects_without_link_settings":["tcp/10.0.0.2:7447"]},"state":{"dir":"/var/lib/attituded","loaded":false,"loaded_age_s":null,"loaded_age_from":null,"clock_synced":true,"cold_start_reason":"no_file","cold_start_detail":"no state file yet","cold_starts":0,"writes":2,"write_errors":0,"last_write_age_s":12.5},"record":{"dir":null,"segments":0,"bytes":0,"write_errors":0,"episodes":0,"chunks_lost":0,"recording":false,"mcap":false,"mcap_errors":0},"outputs":[{"profile":"nmea0183","sink":"udp 127.0.0.1:10110","open":true,"opens":1,"frames":30,"bytes":900,"dropped":1,"errors":0,"clients":0,"refused":0,"last_error":""}],"zid":"a1b2c3d4e5f60718"}"#
        );
        let opening = SensorStatus {
            state: PortState::Opening,
            ..SensorStatus::default()
        };
        assert_eq!(
            json(&opening),
            r#"{"port":"","state":"opening","frames":0,"rate_hz":0.0,"checksum_errors":0,"bad_input":0,"seq_gaps":0,"frames_lost":0,"non_finite":0,"last_sample_age_s":null,"opens":0,"losses":0,"last_error":"","nominal_rate_hz":null,"undecodable":false,"undecodable_s":0.0,"wrap_gaps":0,"time_unresolved":0,"other":0,"sources":[],"source_switches":0,"declination_deg":null,"declination_source":null,"long_sentences":0}"#
        );
    }

    #[test]
    fn enum_words_round_trip_and_an_unknown_word_reads_as_unknown() {
        let words = |v: &[&str]| v.iter().map(|w| format!("\"{w}\"")).collect::<Vec<_>>();
        let filter = [
            FilterState::Initializing,
            FilterState::Converging,
            FilterState::Converged,
            FilterState::Degraded,
        ];
        let health = [
            Health::Ok,
            Health::Initializing,
            Health::Converging,
            Health::Degraded,
        ];
        let port = [PortState::Opening, PortState::Open, PortState::Lost];
        let sent: Vec<String> = filter.iter().map(json).collect();
        assert_eq!(
            sent,
            words(&["initializing", "converging", "converged", "degraded"])
        );
        let sent: Vec<String> = health.iter().map(json).collect();
        assert_eq!(
            sent,
            words(&["ok", "initializing", "converging", "degraded"])
        );
        let sent: Vec<String> = port.iter().map(json).collect();
        assert_eq!(sent, words(&["opening", "open", "lost"]));
        for f in filter {
            assert_eq!(json(&f), format!("\"{}\"", f.as_str()));
            assert_eq!(serde_json::from_str::<FilterState>(&json(&f)).unwrap(), f);
        }
        for h in health {
            assert_eq!(json(&h), format!("\"{}\"", h.as_str()));
            assert_eq!(serde_json::from_str::<Health>(&json(&h)).unwrap(), h);
        }
        for p in port {
            assert_eq!(json(&p), format!("\"{}\"", p.as_str()));
            assert_eq!(serde_json::from_str::<PortState>(&json(&p)).unwrap(), p);
        }
        let newer = "\"coasting\"";
        assert_eq!(
            serde_json::from_str::<FilterState>(newer).unwrap(),
            FilterState::Unknown
        );
        assert_eq!(
            serde_json::from_str::<Health>(newer).unwrap(),
            Health::Unknown
        );
        assert_eq!(
            serde_json::from_str::<PortState>(newer).unwrap(),
            PortState::Unknown
        );
    }
}
