//! Command-line flags and subcommands (docs/interface.md §4).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use attituded::protocol::kvh::ImuFormat;
use attituded::tools::sim::{CompassSentence, GyroClass, SeaState};

/// The version and the git commit the binary was built from (`build.rs`).
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (",
    env!("ATTITUDED_COMMIT"),
    ")"
);

#[derive(Debug, Parser)]
#[command(
    name = "attituded",
    version = VERSION,
    about = "Attitude and gyro-bias estimator for small unmanned marine vehicles"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the service: read the serial ports, estimate, publish over zenoh.
    Run(RunArgs),
    /// The whole system on a simulated sea trial: simulator → pseudo-terminals → daemon →
    /// zenoh → a live line, and the errors against truth at the end.
    Demo(DemoArgs),
    /// Simulate a sea trial (by default the source report's, docs/source-report.md §3.7) and write the two byte streams, timeline
    /// and truth.
    Simulate(Box<SimulateArgs>),
    /// Run a grid of simulated sea states through the offline replay and print, per trial,
    /// bias and attitude errors and how honest the published σ is.
    Sweep(SweepArgs),
    /// Replay a capture offline through the parsers and the filter, as fast as possible.
    Replay(ReplayArgs),
    /// A live terminal view of a running daemon, local or remote (q or Ctrl-C quits).
    Monitor(MonitorArgs),
    /// Convert a capture (from `simulate` or a recording) to an MCAP file for Foxglove or
    /// PlotJuggler: the estimates, the filter's counters and the raw sensor samples.
    Export(ExportArgs),
    /// Plot a capture's (or an estimates CSV's) bias estimates with ±1σ bands, truth when
    /// known, and the attitude (with truth: its error against truth inside ±1σ) into one SVG
    /// or PNG.
    Report(ReportArgs),
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Configuration file (default: /etc/attituded/attituded.toml when it exists).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

/// The flags (docs/interface.md §4.1) that override the configuration file.
#[derive(Debug, Args, Default)]
pub struct OverrideArgs {
    /// IMU serial port.
    #[arg(long)]
    pub imu_port: Option<PathBuf>,
    /// IMU frame format.
    #[arg(long, value_parser = imu_format_values())]
    pub imu_format: Option<ImuFormat>,
    /// Nominal IMU rate, Hz.
    #[arg(long)]
    pub imu_rate: Option<f64>,
    /// Compass serial port.
    #[arg(long)]
    pub compass_port: Option<PathBuf>,
    /// GNSS receiver on this serial port (NMEA 0183), instead of gpsd.
    #[arg(long, conflicts_with_all = ["gpsd", "no_gnss"])]
    pub gnss_port: Option<PathBuf>,
    /// Read the GNSS receiver through gpsd at HOST:PORT (the default source, at
    /// 127.0.0.1:2947).
    #[arg(long, value_name = "HOST:PORT", conflicts_with = "no_gnss")]
    pub gpsd: Option<String>,
    /// No GNSS: the filter runs unaided.
    #[arg(long)]
    pub no_gnss: bool,
    /// Vehicle id (key prefix umv/<ID>/nav).
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Latitude, deg (Earth-rate removal).
    #[arg(long, allow_negative_numbers = true)]
    pub latitude: Option<f64>,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447.
    #[arg(short = 'l', long = "listen")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable).
    #[arg(short = 'e', long = "connect")]
    pub connect: Vec<String>,
    /// Disable zenoh multicast scouting.
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Record both ports' raw bytes with arrival times under DIR (segments, size-bounded).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Keep the learnt gyro bias in DIR across restarts (warm start); default: the config's
    /// `[state] dir`, else systemd's $STATE_DIRECTORY, else none.
    #[arg(long)]
    pub state_dir: Option<PathBuf>,
    /// NMEA 0183 out (HDT, ROT, XDR) as UDP datagrams to HOST:PORT, e.g. 127.0.0.1:10110
    /// for OpenCPN or a Signal K server; `[outputs.nmea0183]` has the rest.
    #[arg(long, value_name = "HOST:PORT")]
    pub nmea_udp: Option<String>,
}

impl OverrideArgs {
    pub fn to_overrides(&self) -> attituded::daemon::config::Overrides {
        attituded::daemon::config::Overrides {
            imu_port: self.imu_port.clone(),
            imu_format: self.imu_format,
            imu_rate_hz: self.imu_rate,
            compass_port: self.compass_port.clone(),
            gnss_port: self.gnss_port.clone(),
            gpsd: self.gpsd.clone(),
            no_gnss: self.no_gnss,
            vehicle: self.vehicle.clone(),
            latitude_deg: self.latitude,
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            no_multicast_scouting: self.no_multicast_scouting,
            record_dir: self.record.clone(),
            state_dir: self.state_dir.clone(),
            nmea_udp: self.nmea_udp.clone(),
        }
    }
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Length of the simulated trial, s of IMU time.
    #[arg(long, default_value_t = 120.0)]
    pub duration: f64,
    /// Playback speed (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Random seed of the trial.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where the pseudo-terminals are linked as `imu` and `compass`.
    #[arg(long, default_value = "/tmp/attituded-demo")]
    pub link_dir: PathBuf,
    /// Only feed the pseudo-terminals (run `attituded run --config config/attituded.toml
    /// --imu-port DIR/imu --compass-port DIR/compass --gnss-port DIR/gnss` against them
    /// yourself; it prints the command). The feed ends after --duration / --speed s whether
    /// or not anything reads; what no reader takes is dropped, as a UART drops it, and said.
    #[arg(long)]
    pub no_daemon: bool,
    /// No simulated GNSS receiver: the filter runs unaided, on the configured speed alone
    /// (by default a 5 Hz receiver on DIR/gnss aids it).
    #[arg(long)]
    pub no_gnss: bool,
    /// Zenoh endpoint for the daemon (default: tcp/127.0.0.1:7447, where `attituded monitor`
    /// looks, or a free port on 127.0.0.1 when that one is taken).
    #[arg(short = 'l', long = "listen")]
    pub listen: Option<String>,
    /// The daemon also sends NMEA 0183 (HDT, ROT, XDR) as UDP datagrams to HOST:PORT, e.g.
    /// 127.0.0.1:10110 for OpenCPN.
    #[arg(long, value_name = "HOST:PORT")]
    pub nmea_udp: Option<String>,
    /// The daemon records the run under DIR, as `run --record` does with `[record] mcap`
    /// on: the raw capture and run.mcap (for Foxglove) per segment.
    #[arg(long, value_name = "DIR", conflicts_with = "no_daemon")]
    pub record: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Output directory (created; one that exists and is not empty is refused without --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite the capture files in an --out directory that is not empty.
    #[arg(long)]
    pub force: bool,
    /// A whole trial as TOML (SimConfig keys; missing keys take the defaults); the flags
    /// below override it.
    #[arg(long, conflicts_with = "sea_state")]
    pub sea: Option<PathBuf>,
    /// A named sea: calm, seed (the default trial), moderate, rough, beam.
    #[arg(long)]
    pub sea_state: Option<SeaState>,
    /// Length of the trial, s [default: 300].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Random seed (waves, noise, faults) [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// IMU output rate, Hz [default: 1000].
    #[arg(long)]
    pub rate: Option<f64>,
    /// IMU frame format [default: a].
    #[arg(long, value_parser = imu_format_values())]
    pub format: Option<ImuFormat>,
    /// Latitude for the Earth rate, deg [default: 34.7].
    #[arg(long, allow_negative_numbers = true)]
    pub latitude: Option<f64>,
    /// Leave the Earth rate out of the gyro.
    #[arg(long)]
    pub no_earth_rate: bool,
    #[command(flatten)]
    pub sea_flags: SeaArgs,
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Sea state and sensor realism for `simulate` (each overrides --sea / --sea-state).
#[derive(Debug, Args, Default)]
pub struct SeaArgs {
    /// Mean |roll rate| of the waves, deg/s (RMS = mean / 0.80).
    #[arg(long, conflicts_with = "roll_rate_rms_dps")]
    pub roll_rate_mean_dps: Option<f64>,
    /// RMS roll rate of the waves, deg/s.
    #[arg(long)]
    pub roll_rate_rms_dps: Option<f64>,
    /// Roll period: PEAK (spread by --wave-spread) or MIN,MAX, s.
    #[arg(long, value_parser = parse_period)]
    pub roll_period_s: Option<Period>,
    /// Mean |pitch rate| of the waves, deg/s.
    #[arg(long, conflicts_with = "pitch_rate_rms_dps")]
    pub pitch_rate_mean_dps: Option<f64>,
    /// RMS pitch rate of the waves, deg/s.
    #[arg(long)]
    pub pitch_rate_rms_dps: Option<f64>,
    /// Pitch period: PEAK or MIN,MAX, s.
    #[arg(long, value_parser = parse_period)]
    pub pitch_period_s: Option<Period>,
    /// RMS yaw rate of the waves (on top of the track), deg/s.
    #[arg(long)]
    pub yaw_rate_rms_dps: Option<f64>,
    /// Yaw wave period: PEAK or MIN,MAX, s.
    #[arg(long, value_parser = parse_period)]
    pub yaw_period_s: Option<Period>,
    /// RMS heave acceleration, m/s².
    #[arg(long)]
    pub heave_rms_mps2: Option<f64>,
    /// Heave period: PEAK or MIN,MAX, s.
    #[arg(long, value_parser = parse_period)]
    pub heave_period_s: Option<Period>,
    /// How far the hull follows the wave surface, 0-1: horizontal orbital acceleration that
    /// tilts the accelerometer's vertical by this share of the wave roll and pitch.
    #[arg(long)]
    pub wave_following: Option<f64>,
    /// Relative spread of a period given as PEAK: periods in PEAK × (1 ± SPREAD).
    #[arg(long, default_value_t = 0.25)]
    pub wave_spread: f64,
    /// Unreported compass deviation curve A,B,C (deg): reading off by A + B sin ψ + C cos ψ.
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub compass_deviation: Option<[f64; 3]>,
    /// Heading sentence the compass sends: hdg, hdt or hdm.
    #[arg(long)]
    pub compass_sentence: Option<CompassSentence>,
    /// Compass delay from heading instant to arrival, s.
    #[arg(long)]
    pub compass_lag_s: Option<f64>,
    /// Compass white heading noise, deg.
    #[arg(long)]
    pub compass_noise_deg: Option<f64>,
    /// Magnetic variation, deg (E positive).
    #[arg(long, allow_negative_numbers = true)]
    pub compass_variation_deg: Option<f64>,
    /// Gyro class preset: fog (the source report's) or mems (ARW and bias instability).
    #[arg(long)]
    pub gyro: Option<GyroClass>,
    /// Gyro angle random walk, deg/√h.
    #[arg(long)]
    pub gyro_arw_deg_rt_h: Option<f64>,
    /// Gyro bias instability: Gauss-Markov σ, deg/s.
    #[arg(long)]
    pub gyro_bias_instability_dps: Option<f64>,
    /// Correlation time of the bias instability, s.
    #[arg(long)]
    pub gyro_bias_tau_s: Option<f64>,
    /// Gyro bias rate random walk, deg/s per √s.
    #[arg(long)]
    pub gyro_bias_rw_dps_rt_s: Option<f64>,
    /// Constant gyro biases X,Y,Z at t = 0, deg/s.
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub gyro_bias_dps: Option<[f64; 3]>,
    /// Boat speed, m/s.
    #[arg(long)]
    pub speed_mps: Option<f64>,
    /// Speed change around the speed: AMPLITUDE,PERIOD (m/s, s), V = speed + A sin(2π t / P).
    #[arg(long, value_parser = parse_pair_f64)]
    pub speed_variation: Option<(f64, f64)>,
    /// A GNSS receiver sending RMC, VTG and GGA this many times a second [default: none].
    #[arg(long)]
    pub gnss_rate: Option<f64>,
    /// GNSS receiver latency, fix instant to arrival, s [default: 0.15].
    #[arg(long)]
    pub gnss_latency_s: Option<f64>,
    /// GNSS antenna X,Y,Z, body axes from the roll centre, m (0,0,-2.5: a 2.5 m mast)
    /// [default: 0,0,0].
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub gnss_antenna_m: Option<[f64; 3]>,
    /// GNSS velocity noise per horizontal axis, m/s [default: 0.05].
    #[arg(long)]
    pub gnss_speed_noise_mps: Option<f64>,
    /// Length of each straight leg, s.
    #[arg(long)]
    pub leg_s: Option<f64>,
    /// Mean yaw rate through each 180° turn, deg/s.
    #[arg(long, conflicts_with = "turn_radius_m")]
    pub turn_rate_dps: Option<f64>,
    /// Turn radius, m (turn rate = speed / radius).
    #[arg(long)]
    pub turn_radius_m: Option<f64>,
    /// IMU lever arm X,Y,Z from the roll centre, m.
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub lever_arm_m: Option<[f64; 3]>,
}

/// A wave period flag: one peak period or an explicit range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Period {
    Peak(f64),
    Range(f64, f64),
}

impl Period {
    pub fn range(self, spread: f64) -> (f64, f64) {
        match self {
            Self::Peak(p) => attituded::tools::sim::config::period_range(p, spread),
            Self::Range(lo, hi) => (lo, hi),
        }
    }
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The small grid (a minute or so on two cores) instead of the full one.
    #[arg(long)]
    pub short: bool,
    /// Seeds per grid point [default: 1 with --short, 3 otherwise].
    #[arg(long)]
    pub seeds: Option<u32>,
    /// Length of each trial, s.
    #[arg(long, default_value_t = 300.0)]
    pub duration: f64,
    /// Worker threads [default: the available cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also write the Markdown table to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A TOML file of `[estimator.noise]` keys to try instead of the defaults (a tuning).
    #[arg(long)]
    pub noise: Option<PathBuf>,
    /// A TOML file of `[estimator.ins]` keys to try instead of the defaults (a tuning of
    /// the navigator).
    #[arg(long)]
    pub ins: Option<PathBuf>,
    /// Compare the installation told, not told, and not told with a GNSS receiver (5 Hz)
    /// instead of told and not told.
    #[arg(long)]
    pub gnss: bool,
    /// Every trial's boat changes speed: AMPLITUDE,PERIOD (m/s, s).
    #[arg(long, value_parser = parse_pair_f64)]
    pub speed_variation: Option<(f64, f64)>,
    /// Every trial's compass has this unreported deviation A,B,C, deg.
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub compass_deviation: Option<[f64; 3]>,
    /// Every trial's compass lags by this much, s.
    #[arg(long)]
    pub compass_lag: Option<f64>,
    /// The receiver of the trials with one (`--gnss`) is silent: START,LEN (s).
    #[arg(long, value_parser = parse_pair_f64)]
    pub gnss_outage: Option<(f64, f64)>,
    /// The receiver's lines are this late, s (the estimator is not told) [default: 0.15].
    #[arg(long)]
    pub gnss_latency: Option<f64>,
    /// The receiver's antenna X,Y,Z, body axes from the roll centre, m (0,0,-2.5: a 2.5 m
    /// mast); told to the estimator where the installation is [default: 0,0,0].
    #[arg(long, value_parser = parse_triple, allow_negative_numbers = true)]
    pub gnss_antenna: Option<[f64; 3]>,
    /// The estimator does not learn the compass deviation and lag
    /// (`estimator.learn_deviation = false`).
    #[arg(long)]
    pub no_learn_deviation: bool,
    /// The filter every trial runs: report (the source report's EKF) or ins (the inertial
    /// navigator, the default).
    #[arg(long, default_value = "ins", value_parser = parse_filter)]
    pub filter: attituded::estimator::FilterKind,
    /// Warm-start trials instead: each trial replayed cold, from a right state file and from
    /// files whose gyro bias is off by each of these errors (deg/s, comma-separated) on each
    /// axis in turn; prints what a warm start cost and whether it ever vouched for a wrong
    /// attitude. The estimator's defaults only: not with `--noise` or `--ins`.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        conflicts_with_all = ["noise", "ins"]
    )]
    pub warm_file: Option<Vec<f64>>,
    /// Also print every trial's results as one JSON line, last (for scripts; it is tens of kB).
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct FaultArgs {
    /// Compass silent: START,LENGTH in s.
    #[arg(long, value_parser = parse_pair_f64)]
    pub compass_dropout: Option<(f64, f64)>,
    /// Probability that an IMU frame has a corrupted byte [default: 0].
    #[arg(long)]
    pub corrupt_prob: Option<f64>,
    /// Probability that an IMU frame is lost [default: 0].
    #[arg(long)]
    pub lost_prob: Option<f64>,
    /// IMU outage: START_S,FRAMES.
    #[arg(long, value_parser = parse_outage)]
    pub imu_outage: Option<(f64, u32)>,
    /// A garbage burst on both ports every S seconds.
    #[arg(long)]
    pub garbage_every: Option<f64>,
    /// Absurd gyro readings in otherwise valid frames: START_S,FRAMES,AXIS,RATE_RPS
    /// (AXIS 0-2; e.g. 100,1,0,1e38).
    #[arg(long, value_parser = parse_spike)]
    pub gyro_spike: Option<attituded::tools::sim::GyroSpike>,
    /// The reader stopped (a host stall): START,LENGTH in s; each port's buffer (20,672 bytes,
    /// a pty's) keeps what fits and loses the rest, and the reader resumes on the backlog.
    #[arg(long, value_parser = parse_pair_f64)]
    pub host_stall: Option<(f64, f64)>,
    /// GNSS receiver silent: START,LENGTH in s.
    #[arg(long, value_parser = parse_pair_f64)]
    pub gnss_outage: Option<(f64, f64)>,
    /// GNSS receiver without a fix (its sentences say so): START,LENGTH in s.
    #[arg(long, value_parser = parse_pair_f64)]
    pub gnss_no_fix: Option<(f64, f64)>,
    /// GNSS receiver reporting a false speed over ground with a valid fix:
    /// START,LENGTH,SPEED in s, s, m/s (e.g. 100,10,257 for 500 kn).
    #[arg(long, value_parser = parse_triple_f64)]
    pub gnss_false_speed: Option<(f64, f64, f64)>,
    /// The compass reads DEG off, with valid sentences (a magnetic disturbance):
    /// START,LENGTH,DEG in s, s, deg (e.g. 150,60,8).
    #[arg(long, value_parser = parse_triple_f64, allow_negative_numbers = true)]
    pub compass_disturbance: Option<(f64, f64, f64)>,
}

fn parse_spike(s: &str) -> Result<attituded::tools::sim::GyroSpike, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [start, frames, axis, rate] = parts[..] else {
        return Err(format!("{s:?}: want START_S,FRAMES,AXIS,RATE_RPS"));
    };
    let spike = attituded::tools::sim::GyroSpike {
        start_s: start.parse().map_err(|e| format!("{start:?}: {e}"))?,
        frames: frames.parse().map_err(|e| format!("{frames:?}: {e}"))?,
        axis: axis.parse().map_err(|e| format!("{axis:?}: {e}"))?,
        rate_rps: rate.parse().map_err(|e| format!("{rate:?}: {e}"))?,
    };
    if spike.axis > 2 || !spike.start_s.is_finite() {
        return Err(format!("{s:?}: AXIS is 0, 1 or 2 and START_S finite"));
    }
    Ok(spike)
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Capture directory (from `simulate` or a recording).
    pub dir: PathBuf,
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE")]
    pub mcap: PathBuf,
    /// As `replay --config`: a daemon's configuration or a capture's estimator.toml; default:
    /// the capture's own estimator.toml, else built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Rate of /attitude, /tf and /motion, Hz of IMU time.
    #[arg(long, default_value_t = 100.0)]
    pub attitude_rate: f64,
    /// Rate of /gyro_bias and /status/filter, Hz of IMU time.
    #[arg(long, default_value_t = 1.0)]
    pub bias_rate: f64,
    /// Keep one IMU frame in N on /raw/imu (1: every frame).
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub raw_imu_every: u64,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Capture directory (from `simulate` or a recording).
    pub dir: PathBuf,
    /// Write the sampled estimates as CSV.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A daemon's configuration file (its [estimator], imu.format and compass corrections)
    /// or a capture's estimator.toml (imu_format, compass corrections, [estimator]); default:
    /// the capture's own estimator.toml, else built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Estimate sampling rate for the CSV and the accuracy figures, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub sample_rate: f64,
    /// Instead of computing, feed the capture into three pseudo-terminals (IMU, compass,
    /// GNSS) at its recorded timing (like gpsfake), for `attituded run` to read.
    #[arg(long)]
    pub pty: bool,
    /// With --pty: playback speed (1 = recorded timing).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// With --pty: also link the ptys as DIR/imu, DIR/compass and DIR/gnss.
    #[arg(long)]
    pub link_dir: Option<PathBuf>,
    /// With --pty: seconds to wait before feeding, so the daemon can open the ports (an open
    /// flushes what was written before).
    #[arg(long, default_value_t = 3.0)]
    pub start_after: f64,
}

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Zenoh endpoint of the daemon (repeatable), e.g. tcp/192.168.1.10:7447 [default:
    /// tcp/127.0.0.1:7447, where a daemon listens by default, unless --zenoh-config is given].
    #[arg(short = 'e', long = "connect")]
    pub connect: Vec<String>,
    /// Zenoh session mode (client: through a router).
    #[arg(long, value_enum, default_value_t = SessionMode::Peer)]
    pub mode: SessionMode,
    /// Also look for daemons by zenoh multicast scouting (224.0.0.224:7446), for daemons
    /// configured with `multicast_scouting = true`.
    #[arg(long, conflicts_with = "no_multicast_scouting")]
    pub multicast_scouting: bool,
    /// No multicast scouting (the default; kept for scripts that say so).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Vehicle id (key prefix umv/<ID>/nav).
    #[arg(long, conflicts_with = "prefix")]
    pub vehicle: Option<String>,
    /// Key prefix [default: umv/umv1/nav].
    #[arg(long)]
    pub prefix: Option<String>,
    /// A zenoh JSON5 configuration file (TLS, credentials); the flags above override it.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Print one snapshot once attitude and status are in (or at --timeout) and exit: 0 when
    /// the attitude is current, 3 when it is STALE (by its own stamp) or the daemon's token is
    /// absent, 1 when nothing came.
    #[arg(long)]
    pub once: bool,
    /// With --once: how long to wait, s.
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
}

impl MonitorArgs {
    /// The endpoints to connect to: the `-e` ones, else (without a `--zenoh-config` file,
    /// which then says) the endpoint a daemon listens on by default.
    pub fn endpoints(&self) -> Vec<String> {
        if self.connect.is_empty() && self.zenoh_config.is_none() {
            vec![attituded::daemon::config::DEFAULT_LISTEN.to_string()]
        } else {
            self.connect.clone()
        }
    }
}

/// Zenoh session modes that make sense for a viewer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SessionMode {
    Peer,
    Client,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Capture directory (replayed), or an estimates CSV from `replay --out`.
    pub log: PathBuf,
    /// Image to write: .svg or .png.
    #[arg(long)]
    pub out: PathBuf,
    /// A daemon's configuration file or a capture's estimator.toml, as for `replay` (default:
    /// the capture's estimator.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Estimate sampling rate of the replay, Hz.
    #[arg(long, default_value_t = 20.0)]
    pub sample_rate: f64,
    /// Figure title (default: names LOG).
    #[arg(long)]
    pub title: Option<String>,
    /// Draw a minute of heave instead (truth, real-time and delayed heave): LOG is a capture,
    /// replayed with `[estimator.heave]` on.
    #[arg(long)]
    pub heave: bool,
    /// With --heave: the minute's start, IMU time s (default: the last minute that has
    /// delayed heave).
    #[arg(long, requires = "heave")]
    pub heave_from: Option<f64>,
}

/// The IMU formats, listed with `--help` and in the error for another value.
fn imu_format_values() -> impl clap::builder::TypedValueParser<Value = ImuFormat> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new("a").help("KVH format A: 36-byte frames, temperature as i16"),
        PossibleValue::new("c").help("KVH format C: 38-byte frames, temperature as f32"),
    ])
    .try_map(|s| s.parse::<ImuFormat>())
}

fn parse_pair_f64(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: want A,B"))?;
    let a = a.trim().parse::<f64>().map_err(|e| format!("{a:?}: {e}"))?;
    let b = b.trim().parse::<f64>().map_err(|e| format!("{b:?}: {e}"))?;
    Ok((a, b))
}

fn parse_triple_f64(s: &str) -> Result<(f64, f64, f64), String> {
    let (a, rest) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: want A,B,C"))?;
    let (b, c) = parse_pair_f64(rest)?;
    let a = a.trim().parse::<f64>().map_err(|e| format!("{a:?}: {e}"))?;
    Ok((a, b, c))
}

fn parse_outage(s: &str) -> Result<(f64, u32), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: want START_S,FRAMES"))?;
    let a = a.trim().parse::<f64>().map_err(|e| format!("{a:?}: {e}"))?;
    let b = b.trim().parse::<u32>().map_err(|e| format!("{b:?}: {e}"))?;
    Ok((a, b))
}

fn parse_period(s: &str) -> Result<Period, String> {
    match s.split_once(',') {
        Some(_) => parse_pair_f64(s).map(|(a, b)| Period::Range(a, b)),
        None => s
            .trim()
            .parse::<f64>()
            .map(Period::Peak)
            .map_err(|e| format!("{s:?}: {e} (want PEAK or MIN,MAX)")),
    }
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("{s:?}: want three numbers A,B,C"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}"))?;
    }
    Ok(out)
}

/// `report` or `ins`.
fn parse_filter(s: &str) -> Result<attituded::estimator::FilterKind, String> {
    match s {
        "report" => Ok(attituded::estimator::FilterKind::Report),
        "ins" => Ok(attituded::estimator::FilterKind::Ins),
        other => Err(format!("{other:?}: expected report or ins")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `attituded monitor` with no flags connects where a daemon with no configuration listens.
    #[test]
    fn the_monitors_default_endpoint_is_the_daemons_default_listen() {
        let cli = Cli::try_parse_from(["attituded", "monitor"]).unwrap();
        let Command::Monitor(m) = cli.command else {
            panic!("not the monitor")
        };
        let daemon = attituded::daemon::config::Config::default();
        assert_eq!(m.endpoints(), daemon.zenoh.listen);
        assert!(!m.multicast_scouting);
        let cli = Cli::try_parse_from(["attituded", "monitor", "-e", "tcp/10.0.0.1:7447"]).unwrap();
        let Command::Monitor(m) = cli.command else {
            panic!("not the monitor")
        };
        assert_eq!(m.endpoints(), ["tcp/10.0.0.1:7447"]);
        let cli =
            Cli::try_parse_from(["attituded", "monitor", "--zenoh-config", "z.json5"]).unwrap();
        let Command::Monitor(m) = cli.command else {
            panic!("not the monitor")
        };
        assert!(m.endpoints().is_empty(), "the file says where");
    }
}
