//! `attituded simulate`: a simulated sea trial (the default trial by default, docs/source-report.md §3.7, or a named sea state,
//! a TOML file and flags) written as a capture directory, with its achieved statistics.

use anyhow::{Context, Result};

use attituded::settings::ReplaySettings;
use attituded::stream::capture::{CaptureWriter, ESTIMATOR_FILE};
use attituded::tools::sim::config::MEAN_ABS_OVER_RMS;
use attituded::tools::sim::stats::{asked, format_table, motion_stats};
use attituded::tools::sim::{SimConfig, SimEvent, Simulator};

use crate::cli::{SeaArgs, SimulateArgs};

/// The sim's trial as a `SimConfig`: the defaults, or `--sea-state`, or `--sea FILE`, then
/// every flag given on top.
pub fn config_from_args(a: &SimulateArgs) -> Result<SimConfig> {
    let mut cfg = match (&a.sea, a.sea_state) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("simulate: reading --sea {}", path.display()))?;
            SimConfig::from_toml(&text)
                .map_err(|e| anyhow::anyhow!("simulate: --sea {}: {e}", path.display()))?
        }
        (None, Some(state)) => state.config(),
        (None, None) => SimConfig::default(),
    };
    set(&mut cfg.duration_s, a.duration);
    set(&mut cfg.seed, a.seed);
    set(&mut cfg.imu_rate_hz, a.rate);
    set(&mut cfg.imu_format, a.format);
    if let Some(lat) = a.latitude {
        cfg.latitude_deg = Some(lat);
    }
    if a.no_earth_rate {
        cfg.latitude_deg = None;
    }
    apply_sea_flags(&mut cfg, &a.sea_flags)?;
    let f = &a.faults;
    let faults = &mut cfg.faults;
    if f.compass_dropout.is_some() {
        faults.compass_dropout = f.compass_dropout;
    }
    set(&mut faults.corrupt_prob, f.corrupt_prob);
    set(&mut faults.lost_frame_prob, f.lost_prob);
    if f.imu_outage.is_some() {
        faults.imu_outage = f.imu_outage;
    }
    if f.garbage_every.is_some() {
        faults.garbage_every_s = f.garbage_every;
    }
    if f.gyro_spike.is_some() {
        faults.gyro_spike = f.gyro_spike;
    }
    if f.gnss_outage.is_some() {
        faults.gnss_outage = f.gnss_outage;
    }
    if f.gnss_no_fix.is_some() {
        faults.gnss_no_fix = f.gnss_no_fix;
    }
    if f.gnss_false_speed.is_some() {
        faults.gnss_false_speed = f.gnss_false_speed;
    }
    if f.compass_disturbance.is_some() {
        faults.compass_disturbance = f.compass_disturbance;
    }
    if let Some((start, length)) = f.host_stall {
        faults.host_stall = Some(attituded::tools::sim::HostStall::new(start, length));
    }
    Ok(cfg)
}

fn set<T>(slot: &mut T, v: Option<T>) {
    if let Some(v) = v {
        *slot = v;
    }
}

/// The sea-state and sensor flags on top of `cfg`. A wave flag turns on the scaling of the
/// waves to their RMS over the trial, so the achieved figures are the asked ones.
fn apply_sea_flags(cfg: &mut SimConfig, s: &SeaArgs) -> Result<()> {
    if !(s.wave_spread.is_finite() && (0.0..1.0).contains(&s.wave_spread)) {
        anyhow::bail!(
            "simulate: --wave-spread {}: must be in [0, 1)",
            s.wave_spread
        );
    }
    let spread = s.wave_spread;
    let mean = |v: Option<f64>| v.map(|m| m / MEAN_ABS_OVER_RMS);
    let waves = [
        s.roll_rate_mean_dps,
        s.roll_rate_rms_dps,
        s.pitch_rate_mean_dps,
        s.pitch_rate_rms_dps,
        s.yaw_rate_rms_dps,
        s.heave_rms_mps2,
    ]
    .iter()
    .any(Option::is_some)
        || [
            s.roll_period_s,
            s.pitch_period_s,
            s.yaw_period_s,
            s.heave_period_s,
        ]
        .iter()
        .any(Option::is_some);
    if waves {
        cfg.wave_rms_over_trial = true;
    }
    set(&mut cfg.roll_rate_rms_dps, mean(s.roll_rate_mean_dps));
    set(&mut cfg.roll_rate_rms_dps, s.roll_rate_rms_dps);
    set(&mut cfg.pitch_rate_rms_dps, mean(s.pitch_rate_mean_dps));
    set(&mut cfg.pitch_rate_rms_dps, s.pitch_rate_rms_dps);
    set(&mut cfg.yaw_rate_rms_dps, s.yaw_rate_rms_dps);
    set(&mut cfg.heave_accel_rms_mps2, s.heave_rms_mps2);
    set(
        &mut cfg.roll_period_s,
        s.roll_period_s.map(|p| p.range(spread)),
    );
    set(
        &mut cfg.pitch_period_s,
        s.pitch_period_s.map(|p| p.range(spread)),
    );
    set(
        &mut cfg.yaw_period_s,
        s.yaw_period_s.map(|p| p.range(spread)),
    );
    set(
        &mut cfg.heave_period_s,
        s.heave_period_s.map(|p| p.range(spread)),
    );
    set(&mut cfg.wave_following, s.wave_following);
    set(&mut cfg.compass_uncompensated_deg, s.compass_deviation);
    set(&mut cfg.compass_sentence, s.compass_sentence);
    set(&mut cfg.compass_lag_s, s.compass_lag_s);
    set(&mut cfg.compass_noise_deg, s.compass_noise_deg);
    set(&mut cfg.compass_variation_deg, s.compass_variation_deg);
    if let Some(class) = s.gyro {
        class.apply(cfg);
    }
    set(&mut cfg.gyro_arw_deg_rt_h, s.gyro_arw_deg_rt_h);
    set(&mut cfg.gyro_bias_gm_dps, s.gyro_bias_instability_dps);
    set(&mut cfg.gyro_bias_gm_tau_s, s.gyro_bias_tau_s);
    set(&mut cfg.gyro_bias_rw_dps_rt_s, s.gyro_bias_rw_dps_rt_s);
    set(&mut cfg.gyro_bias_dps, s.gyro_bias_dps);
    set(&mut cfg.speed_mps, s.speed_mps);
    if let Some((amplitude, period)) = s.speed_variation {
        cfg.speed_variation_mps = amplitude;
        cfg.speed_period_s = period;
    }
    set(&mut cfg.gnss_rate_hz, s.gnss_rate);
    set(&mut cfg.gnss_latency_s, s.gnss_latency_s);
    set(&mut cfg.gnss_antenna_m, s.gnss_antenna_m);
    set(&mut cfg.gnss_speed_noise_mps, s.gnss_speed_noise_mps);
    set(&mut cfg.leg_s, s.leg_s);
    if s.turn_rate_dps.is_some() {
        cfg.turn_rate_dps = s.turn_rate_dps;
        cfg.turn_radius_m = None;
    }
    if s.turn_radius_m.is_some() {
        cfg.turn_radius_m = s.turn_radius_m;
        cfg.turn_rate_dps = None;
    }
    set(&mut cfg.lever_arm_m, s.lever_arm_m);
    Ok(())
}

/// A file, or a directory with anything in it (a previous capture, a recording).
fn holds_anything(path: &std::path::Path) -> bool {
    match std::fs::read_dir(path) {
        Ok(mut entries) => entries.next().is_some(),
        Err(_) => path.exists(),
    }
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    let cfg = config_from_args(args)?;
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("simulate: {e}"))?;
    if !args.force && holds_anything(&args.out) {
        anyhow::bail!(
            "simulate: --out {}: exists and is not empty; --force overwrites the capture files in it",
            args.out.display()
        );
    }
    let mut w = CaptureWriter::create(&args.out, true)?;
    w.side_file(
        ESTIMATOR_FILE,
        &ReplaySettings::for_simulation(&cfg).to_toml(),
    )?;
    let sim = Simulator::new(cfg.clone());
    let stats = motion_stats(sim.motion(), cfg.duration_s, 200.0);
    let mut bytes = attituded::stream::PerPort::<usize>::default();
    for ev in sim {
        match ev {
            SimEvent::Chunk(c) => {
                bytes[c.port] += c.bytes.len();
                w.chunk(c.t_s, c.port, &c.bytes)?;
            }
            SimEvent::Truth(t) => w.truth(&t)?,
        }
    }
    w.flush()
        .with_context(|| format!("simulate: writing {}", args.out.display()))?;
    println!(
        "simulated {:.0} s (seed {}, {} sentences): {} IMU bytes, {} compass bytes, {} GNSS bytes -> {}",
        cfg.duration_s,
        cfg.seed,
        cfg.compass_sentence.as_str(),
        bytes[attituded::tools::sim::Port::Imu],
        bytes[attituded::tools::sim::Port::Compass],
        bytes[attituded::tools::sim::Port::Gnss],
        args.out.display()
    );
    print!("{}", format_table(&stats, &asked(&cfg)));
    Ok(())
}
