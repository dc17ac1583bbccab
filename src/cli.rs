//! Command-line flags and subcommands (SPEC §5).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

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
    /// Simulate the seed's sea trial and write the two byte streams, timeline and truth.
    Simulate(SimulateArgs),
    /// Replay a capture offline through the parsers and the filter, as fast as possible.
    Replay(ReplayArgs),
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
