//! `attituded simulate`: the seed's sea trial written as a capture directory.

use anyhow::{Context, Result};

use attituded::capture::{CaptureWriter, ESTIMATOR_FILE};
use attituded::settings::ReplaySettings;
use attituded::sim::stats::{asked, format_table, motion_stats};
use attituded::sim::{Faults, SimConfig, SimEvent, Simulator};

use crate::cli::SimulateArgs;

/// The sim's trial as a `SimConfig`.
pub fn config_from_args(a: &SimulateArgs) -> SimConfig {
    SimConfig {
        duration_s: a.duration,
        seed: a.seed,
        imu_rate_hz: a.rate,
        imu_format: a.format,
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        faults: Faults {
            compass_dropout: a.faults.compass_dropout,
            corrupt_prob: a.faults.corrupt_prob,
            lost_frame_prob: a.faults.lost_prob,
            imu_outage: a.faults.imu_outage,
            garbage_every_s: a.faults.garbage_every,
        },
        ..SimConfig::default()
    }
}

/// The replay settings that match a simulated trial (what the boat's config would say).
pub fn matching_settings(cfg: &SimConfig) -> ReplaySettings {
    ReplaySettings::for_simulation(cfg)
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    let cfg = config_from_args(args);
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("simulate: {e}"))?;
    let mut w = CaptureWriter::create(&args.out, true)?;
    w.side_file(ESTIMATOR_FILE, &matching_settings(&cfg).to_toml())?;
    let sim = Simulator::new(cfg.clone());
    let stats = motion_stats(sim.motion(), cfg.duration_s, 200.0);
    let (mut imu_bytes, mut compass_bytes) = (0usize, 0usize);
    for ev in sim {
        match ev {
            SimEvent::Chunk(c) => {
                match c.port {
                    attituded::sim::Port::Imu => imu_bytes += c.bytes.len(),
                    attituded::sim::Port::Compass => compass_bytes += c.bytes.len(),
                }
                w.chunk(c.t_s, c.port, &c.bytes)?;
            }
            SimEvent::Truth(t) => w.truth(&t)?,
        }
    }
    w.flush()
        .with_context(|| format!("simulate: writing {}", args.out.display()))?;
    println!(
        "simulated {:.0} s (seed {}): {} IMU bytes, {} compass bytes -> {}",
        cfg.duration_s,
        cfg.seed,
        imu_bytes,
        compass_bytes,
        args.out.display()
    );
    print!("{}", format_table(&stats, &asked(&cfg)));
    Ok(())
}
