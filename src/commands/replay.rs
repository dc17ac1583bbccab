//! `attituded replay DIR`: a capture through the parsers and the filter, as fast as possible,
//! with a human summary and, last, one JSON line of figures.

use std::fmt::Write as _;
use std::time::Instant;

use anyhow::{Context, Result};

use attituded::daemon::config::Config;
use attituded::replay::{self, Accuracy};
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::stream::{PerPort, Port};

use crate::cli::ReplayArgs;

/// The settings to replay `capture` (read from `dir`) with: `--config FILE` when given, else
/// the capture's own estimator.toml, else the built-in defaults.
pub fn capture_settings(
    config: Option<&std::path::Path>,
    capture: &Capture,
    dir: &std::path::Path,
) -> Result<ReplaySettings> {
    Ok(match (config, &capture.estimator_toml) {
        (Some(path), _) => settings_file(path)?,
        (None, Some(text)) => ReplaySettings::parse(text)
            .map_err(|e| anyhow::anyhow!("{}/estimator.toml: {e}", dir.display()))?,
        (None, None) => ReplaySettings::default(),
    })
}

/// Top-level keys only a capture's estimator.toml has.
const SETTINGS_ONLY_KEYS: [&str; 9] = [
    "imu_format",
    "compass_deviation_deg",
    "compass_declination_deg",
    "compass_source",
    "compass_failover_s",
    "gnss_receiver",
    "gnss_heading_offset_deg",
    "gnss_heading_std_deg",
    "gnss_heading_latency_s",
];

/// `--config FILE`: a daemon's configuration (its `[estimator]`, IMU format and compass
/// corrections, checked as the daemon checks them), or a capture's estimator.toml. A file
/// with only an `[estimator]` section means the same either way.
fn settings_file(path: &std::path::Path) -> Result<ReplaySettings> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("--config {}", path.display()))?;
    let daemon_layout = text.parse::<toml::Table>().is_ok_and(|t| {
        !t.keys().any(|k| SETTINGS_ONLY_KEYS.contains(&k.as_str()))
            && t.keys().any(|k| k != "estimator")
    });
    if daemon_layout {
        return Ok(Config::parse_replay_settings(
            &text,
            &path.display().to_string(),
        )?);
    }
    ReplaySettings::parse(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e} (--config takes a daemon's configuration or a capture's estimator.toml)",
            path.display()
        )
    })
}

pub fn run(args: &ReplayArgs) -> Result<()> {
    let capture = Capture::load(&args.dir)?;
    if args.pty {
        return run_pty(args, &capture);
    }
    let settings = capture_settings(args.config.as_deref(), &capture, &args.dir)?;
    let pipeline = settings.pipeline();
    let started = Instant::now();
    let run = replay::run(&capture, pipeline, args.sample_rate);
    let elapsed = started.elapsed().as_secs_f64();
    let frames_per_s = run.frames as f64 / elapsed.max(1e-9);

    if let Some(path) = &args.out {
        let mut csv = String::from(
            "imu_time_s,roll_deg,pitch_deg,yaw_deg,p_dps,q_dps,r_dps,std_roll_deg,std_pitch_deg,std_yaw_deg,bias_r_dps,bias_p_dps,bias_y_dps,bias_std_r_dps,bias_std_p_dps,bias_std_y_dps,status\n",
        );
        for e in &run.estimates {
            let _ = writeln!(
                csv,
                "{:.4},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
                e.imu_time_s,
                e.roll_deg,
                e.pitch_deg,
                e.yaw_deg,
                e.rate_dps[0],
                e.rate_dps[1],
                e.rate_dps[2],
                e.std_deg[0],
                e.std_deg[1],
                e.std_deg[2],
                e.bias_dps[0],
                e.bias_dps[1],
                e.bias_dps[2],
                e.bias_std_dps[0],
                e.bias_std_dps[1],
                e.bias_std_dps[2],
                e.status.as_str()
            );
        }
        std::fs::write(path, csv).with_context(|| format!("replay: {}", path.display()))?;
    }

    println!(
        "replayed {} IMU frames in {:.3} s ({:.2} M frames/s){}",
        run.frames,
        elapsed,
        frames_per_s / 1e6,
        if capture.truncated {
            " [capture cut short: replayed up to the cut]"
        } else {
            ""
        }
    );
    for cut in &capture.cuts {
        println!("{cut}");
    }
    println!(
        "imu: {} crc errors, {} garbage bytes, {} non-finite, {} sequence gaps ({} frames lost; \
         {} longer than the counter's period, {} with IMU time unresolved)",
        run.kvh.crc_errors,
        run.kvh.garbage_bytes,
        run.kvh.non_finite,
        run.estimator.seq_gaps,
        run.estimator.frames_lost,
        run.estimator.wrap_gaps,
        run.estimator.time_unresolved
    );
    println!(
        "compass: {} headings, {} checksum errors, {} bad headings, {} other sentences, {} malformed",
        run.compass.sentences,
        run.compass.checksum_errors,
        run.compass.bad_heading,
        run.compass.other_sentences,
        run.compass.malformed
    );
    if run.gnss.lines() == 0 {
        println!("gnss: no lines in the capture (the filter ran on its configured speed alone)");
    } else {
        println!(
            "gnss: {} reports, {} checksum errors, {} bad fields, {} other sentences, {} malformed",
            run.gnss.reports,
            run.gnss.checksum_errors,
            run.gnss.bad_fields,
            run.gnss.other,
            run.gnss.malformed
        );
    }
    println!(
        "filter: {} accel updates ({} rejected), {} compass updates ({} rejected, {} untimed), \
         {} long IMU gaps coasted, {} re-initialisations",
        run.estimator.accel_updates,
        run.estimator.accel_rejected,
        run.estimator.compass_updates,
        run.estimator.compass_rejected,
        run.estimator.compass_untimed,
        run.estimator.long_gaps,
        run.estimator.reinitializations
    );
    if let Some(e) = run.estimates.last() {
        println!(
            "final (t = {:.1} s, {}): roll {:.2} pitch {:.2} yaw {:.2} deg, bias [{:+.4}, {:+.4}, {:+.4}] ± [{:.4}, {:.4}, {:.4}] deg/s",
            e.imu_time_s,
            e.status.as_str(),
            e.roll_deg,
            e.pitch_deg,
            e.yaw_deg,
            e.bias_dps[0],
            e.bias_dps[1],
            e.bias_dps[2],
            e.bias_std_dps[0],
            e.bias_std_dps[1],
            e.bias_std_dps[2]
        );
    }
    let acc = if capture.truth.is_empty() {
        None
    } else {
        Some(replay::accuracy(&run.estimates, &capture.truth))
    };
    if let Some(a) = &acc {
        print_accuracy(a);
    }
    let json = serde_json::json!({
        "bias_err_dps": acc.as_ref().map(|a| &a.bias_err_dps),
        "reach_0.05_s": acc.as_ref().and_then(|a| a.reach_s),
        "att_rms_deg": acc.as_ref().map(|a| a.att_rms_deg),
        "within_3sigma": acc.as_ref().map(|a| [a.att_within_3sigma, a.bias_within_3sigma]),
        "frames": run.frames,
        "frames_per_s": frames_per_s.round(),
        "bias_err_end_dps": acc.as_ref().map(|a| a.bias_err_end_dps),
        "bias_rms_dps": acc.as_ref().map(|a| a.bias_rms_dps),
        "att_err_over_sigma": acc.as_ref().map(|a| a.att_err_over_sigma),
        "bias_err_over_sigma": acc.as_ref().map(|a| a.bias_err_over_sigma),
        "converged_over_target": acc.as_ref().map(|a| a.converged_over_target),
        "reinitializations": run.estimator.reinitializations,
    });
    println!("{json}");
    Ok(())
}

fn print_accuracy(a: &Accuracy) {
    for (t, e) in a.bias_err_by_time() {
        println!(
            "bias error at {t:>3} s: roll {:+.4}  pitch {:+.4}  yaw {:+.4} deg/s",
            e[0], e[1], e[2]
        );
    }
    match a.reach_s {
        Some(t) => println!("all axes within 0.05 deg/s from {t:.1} s on"),
        None => println!("bias error not within 0.05 deg/s on all axes by the end"),
    }
    println!(
        "attitude RMS error (from {:.0} s): roll {:.3}  pitch {:.3}  yaw {:.3} deg; within own 3σ: attitude {:.1} %, bias {:.1} %",
        attituded::replay::RMS_FROM_S,
        a.att_rms_deg[0],
        a.att_rms_deg[1],
        a.att_rms_deg[2],
        100.0 * a.att_within_3sigma,
        100.0 * a.bias_within_3sigma
    );
    println!(
        "RMS error / mean σ: attitude {:.2} {:.2} {:.2}, bias {:.2} {:.2} {:.2}; converged with a bias error over 0.05 deg/s: {} samples",
        a.att_err_over_sigma[0],
        a.att_err_over_sigma[1],
        a.att_err_over_sigma[2],
        a.bias_err_over_sigma[0],
        a.bias_err_over_sigma[1],
        a.bias_err_over_sigma[2],
        a.converged_over_target
    );
}

/// `replay --pty`: the capture's chunks into three ptys (IMU, compass, GNSS) at recorded
/// timing × speed.
fn run_pty(args: &ReplayArgs, capture: &Capture) -> Result<()> {
    use attituded::stream::pty::{self, Pty};
    anyhow::ensure!(
        args.speed.is_finite() && args.speed > 0.0,
        "replay: --speed {}: must be > 0",
        args.speed
    );
    let ptys =
        PerPort::try_from_fn(|_| Pty::open()).context("replay: opening a pseudo-terminal")?;
    for (p, t) in ptys.iter() {
        println!("{p} pty: {}", t.path().display());
    }
    if let Some(dir) = &args.link_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("replay: {}", dir.display()))?;
        for (p, t) in ptys.iter() {
            pty::link(t.path(), &dir.join(p.as_str()))
                .with_context(|| format!("replay: linking {}/{p}", dir.display()))?;
        }
        let names: Vec<_> = Port::ALL
            .iter()
            .map(|p| format!("{}/{p}", dir.display()))
            .collect();
        println!("linked as {}", names.join(", "));
    }
    let span = match (capture.timeline.first(), capture.timeline.last()) {
        (Some(a), Some(b)) => b.t_s - a.t_s,
        _ => 0.0,
    };
    println!(
        "feeding {} chunks ({:.1} s recorded) at {}x in {:.1} s{}",
        capture.timeline.len(),
        span,
        args.speed,
        args.start_after,
        if capture.truncated {
            " [capture cut short: up to the cut]"
        } else {
            ""
        }
    );
    for cut in &capture.cuts {
        println!("{cut}");
    }
    let _ = std::io::Write::flush(&mut std::io::stdout());
    std::thread::sleep(std::time::Duration::from_secs_f64(
        args.start_after.max(0.0),
    ));
    let chunks = capture
        .chunks()
        .map(|(row, bytes)| attituded::stream::Chunk {
            t_s: row.t_s,
            port: row.port,
            bytes: bytes.to_vec(),
        });
    let stop = std::sync::atomic::AtomicBool::new(false);
    let outs = ptys.map(|_, t| t.master());
    let stats = attituded::stream::feeder::feed(chunks, &outs, args.speed, &stop, |_, _| {})
        .context("replay: writing to the pseudo-terminals")?;
    println!(
        "done: {} IMU bytes, {} compass bytes, {} GNSS bytes",
        stats.bytes[Port::Imu],
        stats.bytes[Port::Compass],
        stats.bytes[Port::Gnss]
    );
    Ok(())
}
