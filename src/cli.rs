//! Command-line flags and subcommands (SPEC §5).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use attituded::protocol::kvh::ImuFormat;

#[derive(Debug, Parser)]
#[command(
    name = "attituded",
    version,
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
    /// Simulate the seed's sea trial and write the two byte streams, timeline and truth.
    Simulate(SimulateArgs),
    /// Replay a capture offline through the parsers and the filter, as fast as possible.
    Replay(ReplayArgs),
    /// A live terminal view of a running daemon, local or remote (q or Ctrl-C quits).
    Monitor(MonitorArgs),
    /// Plot a capture's (or an estimates CSV's) bias estimates with ±σ bands, truth when
    /// known, and the roll/pitch/yaw traces into one SVG or PNG.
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

/// The flags of SPEC §5 that override the configuration file.
#[derive(Debug, Args, Default)]
pub struct OverrideArgs {
    /// IMU serial port.
    #[arg(long)]
    pub imu_port: Option<PathBuf>,
    /// IMU frame format.
    #[arg(long)]
    pub imu_format: Option<ImuFormat>,
    /// Nominal IMU rate, Hz.
    #[arg(long)]
    pub imu_rate: Option<f64>,
    /// Compass serial port.
    #[arg(long)]
    pub compass_port: Option<PathBuf>,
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
}

impl OverrideArgs {
    pub fn to_overrides(&self) -> attituded::daemon::config::Overrides {
        attituded::daemon::config::Overrides {
            imu_port: self.imu_port.clone(),
            imu_format: self.imu_format,
            imu_rate_hz: self.imu_rate,
            compass_port: self.compass_port.clone(),
            vehicle: self.vehicle.clone(),
            latitude_deg: self.latitude,
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            no_multicast_scouting: self.no_multicast_scouting,
            record_dir: self.record.clone(),
            state_dir: self.state_dir.clone(),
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
    /// Only feed the pseudo-terminals (run `attituded run --config config/attituded.toml`
    /// against them yourself).
    #[arg(long)]
    pub no_daemon: bool,
    /// Zenoh endpoint for the daemon (default: a free port on 127.0.0.1).
    #[arg(short = 'l', long = "listen")]
    pub listen: Option<String>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Length of the trial, s.
    #[arg(long, default_value_t = 300.0)]
    pub duration: f64,
    /// Random seed (waves, noise, faults).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// IMU output rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// IMU frame format.
    #[arg(long, default_value = "a")]
    pub format: ImuFormat,
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Latitude for the Earth rate, deg.
    #[arg(long, default_value_t = 34.7)]
    pub latitude: f64,
    /// Leave the Earth rate out of the gyro.
    #[arg(long)]
    pub no_earth_rate: bool,
    #[command(flatten)]
    pub faults: FaultArgs,
}

#[derive(Debug, Args)]
pub struct FaultArgs {
    /// Compass silent: START,LENGTH in s.
    #[arg(long, value_parser = parse_pair_f64)]
    pub compass_dropout: Option<(f64, f64)>,
    /// Probability that an IMU frame has a corrupted byte.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt_prob: f64,
    /// Probability that an IMU frame is lost.
    #[arg(long, default_value_t = 0.0)]
    pub lost_prob: f64,
    /// IMU outage: START_S,FRAMES.
    #[arg(long, value_parser = parse_outage)]
    pub imu_outage: Option<(f64, u32)>,
    /// A garbage burst on both ports every S seconds.
    #[arg(long)]
    pub garbage_every: Option<f64>,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Capture directory (from `simulate` or a recording).
    pub dir: PathBuf,
    /// Write the sampled estimates as CSV.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Settings TOML (imu_format, compass corrections, [estimator]); default: the capture's
    /// own estimator.toml, else built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Estimate sampling rate for the CSV and the accuracy figures, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub sample_rate: f64,
    /// Instead of computing, feed the capture into two pseudo-terminals at its recorded
    /// timing (like gpsfake), for `attituded run` to read.
    #[arg(long)]
    pub pty: bool,
    /// With --pty: playback speed (1 = recorded timing).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// With --pty: also link the ptys as DIR/imu and DIR/compass.
    #[arg(long)]
    pub link_dir: Option<PathBuf>,
    /// With --pty: seconds to wait before feeding, so the daemon can open the ports (an open
    /// flushes what was written before).
    #[arg(long, default_value_t = 3.0)]
    pub start_after: f64,
}

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Zenoh endpoint of the daemon (repeatable), e.g. tcp/192.168.1.10:7447.
    #[arg(short = 'e', long = "connect")]
    pub connect: Vec<String>,
    /// Zenoh session mode (client: through a router).
    #[arg(long, value_enum, default_value_t = SessionMode::Peer)]
    pub mode: SessionMode,
    /// Disable zenoh multicast scouting.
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
    /// Print one snapshot once attitude and status are in (or at --timeout) and exit.
    #[arg(long)]
    pub once: bool,
    /// With --once: how long to wait, s.
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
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
    /// Settings TOML for the replay, as for `replay` (default: the capture's estimator.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Estimate sampling rate of the replay, Hz.
    #[arg(long, default_value_t = 20.0)]
    pub sample_rate: f64,
    /// Figure title (default: names LOG).
    #[arg(long)]
    pub title: Option<String>,
}

fn parse_pair_f64(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: want A,B"))?;
    let a = a.trim().parse::<f64>().map_err(|e| format!("{a:?}: {e}"))?;
    let b = b.trim().parse::<f64>().map_err(|e| format!("{b:?}: {e}"))?;
    Ok((a, b))
}

fn parse_outage(s: &str) -> Result<(f64, u32), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: want START_S,FRAMES"))?;
    let a = a.trim().parse::<f64>().map_err(|e| format!("{a:?}: {e}"))?;
    let b = b.trim().parse::<u32>().map_err(|e| format!("{b:?}: {e}"))?;
    Ok((a, b))
}
