//! `attituded export DIR --mcap FILE`: a capture through the replay's estimator into an MCAP
//! file (`attituded::export`), with a line per topic of what went in.

use std::io::BufWriter;
use std::time::Instant;

use anyhow::{Context, Result};

use attituded::export::{self, ExportRates};
use attituded::stream::capture::Capture;

use crate::cli::ExportArgs;
use crate::commands::replay::capture_settings;

pub fn run(args: &ExportArgs) -> Result<()> {
    let capture = Capture::load(&args.dir)?;
    let settings = capture_settings(args.config.as_deref(), &capture, &args.dir)?;
    for (what, hz) in [
        ("--attitude-rate", args.attitude_rate),
        ("--bias-rate", args.bias_rate),
    ] {
        anyhow::ensure!(
            hz.is_finite() && hz > 0.0,
            "{what} {hz}: a rate is a positive number of Hz"
        );
    }
    let rates = ExportRates {
        attitude_hz: args.attitude_rate,
        bias_hz: args.bias_rate,
        raw_imu_every: args.raw_imu_every,
    };
    let file = std::fs::File::create(&args.mcap)
        .with_context(|| format!("--mcap {}", args.mcap.display()))?;
    let started = Instant::now();
    let written = export::export(&capture, &settings, rates, BufWriter::new(file))
        .with_context(|| format!("--mcap {}", args.mcap.display()))?;
    let bytes = std::fs::metadata(&args.mcap).map_or(0, |m| m.len());
    println!(
        "wrote {} ({:.1} MB) in {:.1} s{}",
        args.mcap.display(),
        bytes as f64 / 1e6,
        started.elapsed().as_secs_f64(),
        if capture.truncated {
            " [capture cut short: exported up to the cut]"
        } else {
            ""
        }
    );
    for (topic, n) in &written.messages {
        println!("  {topic:<15} {n:>8} messages");
    }
    let e = written.raw_errors;
    if e.imu + e.compass + e.gnss > 0 {
        println!(
            "  not decoded: {} IMU frames, {} compass lines, {} GNSS lines",
            e.imu, e.compass, e.gnss
        );
    }
    Ok(())
}
