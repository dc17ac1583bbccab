//! `attituded report LOG --out FILE.svg|.png`: the bias estimates with their ±σ bands (and the
//! truth when the capture has it) and the attitude traces, drawn into one image.
//!
//! LOG is a capture directory (replayed here, with settings chosen as `replay` chooses them) or
//! an estimates CSV from `attituded replay DIR --out FILE` (no truth then). The figure itself
//! is built and drawn by the library's `report` module; this file only loads and writes.

use std::path::Path;

use anyhow::{Context, Result};

use attituded::replay;
use attituded::stream::capture::Capture;
use attituded::tools::report::{self, Figure, Format, Sample};
use attituded::tools::sim::TruthRow;

use crate::cli::ReportArgs;

pub fn run(args: &ReportArgs) -> Result<()> {
    // Check the output name before the (slower) replay.
    let format = Format::from_path(&args.out).context("report")?;
    if args.heave {
        return heave(args, format);
    }
    if !(args.sample_rate.is_finite() && args.sample_rate > 0.0) {
        anyhow::bail!(
            "report: --sample-rate {}: want a positive rate",
            args.sample_rate
        );
    }
    let (samples, truth) = if args.log.is_dir() {
        load_capture(args)?
    } else {
        let text = std::fs::read_to_string(&args.log)
            .with_context(|| format!("report: {}", args.log.display()))?;
        let samples = report::parse_estimates_csv(&text)
            .with_context(|| format!("report: {}", args.log.display()))?;
        (samples, Vec::new())
    };
    let fig =
        Figure::new(&samples, &truth).with_context(|| format!("report: {}", args.log.display()))?;
    let title = args.title.clone().unwrap_or_else(|| {
        format!(
            "attituded: gyro-bias estimates and attitude, {}",
            args.log.display()
        )
    });
    let bytes = report::render(&fig, &title, report::DEFAULT_SIZE, format)
        .with_context(|| format!("report: {}", args.out.display()))?;
    std::fs::write(&args.out, &bytes).with_context(|| format!("report: {}", args.out.display()))?;
    let finals: Vec<String> = fig
        .bias
        .iter()
        .map(|p| format!("{} {:+.4} ± {:.4}", p.axis, p.final_value, p.final_std))
        .collect();
    println!(
        "report: wrote {} ({} bytes, {} estimates over {:.1} s{}); final bias {} deg/s",
        args.out.display(),
        bytes.len(),
        samples.len(),
        fig.t_range_s.1 - fig.t_range_s.0,
        if fig.has_truth { ", with truth" } else { "" },
        finals.join(", ")
    );
    Ok(())
}

/// Replays a capture directory at `--sample-rate`.
fn load_capture(args: &ReportArgs) -> Result<(Vec<Sample>, Vec<TruthRow>)> {
    let dir: &Path = &args.log;
    let capture = Capture::load(dir)?;
    let settings = super::replay::capture_settings(args.config.as_deref(), &capture, dir)?;
    let run = replay::run(&capture, settings.pipeline(), args.sample_rate);
    let samples = run.estimates.iter().map(Sample::from).collect();
    Ok((samples, capture.truth))
}

/// How long the heave figure spans, s.
const HEAVE_SPAN_S: f64 = 60.0;

/// `--heave`: replays the capture with heave on and draws a minute of it.
fn heave(args: &ReportArgs, format: Format) -> Result<()> {
    use attituded::estimator::heave::MotionStatus;
    use attituded::pipeline::Event;
    use attituded::tools::report_heave::{self, HeavePoint};

    let dir: &Path = &args.log;
    anyhow::ensure!(
        dir.is_dir(),
        "report --heave: {} is not a capture directory (the heave needs the sensors' bytes)",
        dir.display()
    );
    let capture = Capture::load(dir)?;
    let mut settings = super::replay::capture_settings(args.config.as_deref(), &capture, dir)?;
    settings.estimator.heave.enabled = true;
    let mut delay_s = settings.estimator.heave.delayed_s;
    let mut pipeline = settings.pipeline();
    // Every 10 ms of IMU time: the real-time heave, and the delayed heave of `delay_s` before
    // (as the estimate states it).
    let (mut real_time, mut delayed) = (Vec::new(), std::collections::BTreeMap::new());
    for (row, bytes) in capture.chunks() {
        pipeline.push(row.port, bytes, row.t_s, |e| {
            let Event::Frame(est) = e else { return };
            let ms = (est.imu_time_s() * 1000.0).round() as i64;
            let Some(m) = est.motion().filter(|_| ms % 10 == 0) else {
                return;
            };
            let valid = m.status == MotionStatus::Valid;
            real_time.push((ms, valid.then_some(m.heave_m)));
            delay_s = m.delay_s;
            if let Some(d) = m.delayed_heave_m {
                delayed.insert(ms - (m.delay_s * 1000.0).round() as i64, d);
            }
        });
    }
    let truth: std::collections::BTreeMap<i64, f64> = capture
        .truth
        .iter()
        .filter(|r| r.heave_m.is_finite())
        .map(|r| ((r.t_s * 1000.0).round() as i64, r.heave_m))
        .collect();
    let last_delayed = delayed.keys().next_back().copied();
    let from_ms = match (args.heave_from, last_delayed) {
        (Some(s), _) => (s * 1000.0).round() as i64,
        (None, Some(last)) => last - (HEAVE_SPAN_S * 1000.0) as i64,
        (None, None) => anyhow::bail!(
            "report --heave: {}: no delayed heave in the capture (the heave never became \
             valid, or the capture is shorter than its settling and the {delay_s} s delay)",
            dir.display()
        ),
    };
    let to_ms = from_ms + (HEAVE_SPAN_S * 1000.0) as i64;
    let points: Vec<HeavePoint> = real_time
        .iter()
        .filter(|(ms, _)| (from_ms..=to_ms).contains(ms))
        .map(|&(ms, rt)| HeavePoint {
            t_s: ms as f64 / 1000.0,
            truth_m: truth.get(&ms).copied(),
            real_time_m: rt,
            delayed_m: delayed.get(&ms).copied(),
        })
        .collect();
    anyhow::ensure!(
        !points.is_empty(),
        "report --heave: nothing between {:.1} and {:.1} s of IMU time",
        from_ms as f64 / 1000.0,
        to_ms as f64 / 1000.0
    );
    let title = args.title.clone().unwrap_or_else(|| {
        format!(
            "attituded: heave, real time and {delay_s:.0} s delayed, {}",
            dir.display()
        )
    });
    let bytes = report_heave::render(&points, &title, format)
        .with_context(|| format!("report: {}", args.out.display()))?;
    std::fs::write(&args.out, &bytes).with_context(|| format!("report: {}", args.out.display()))?;
    let (rt, n_rt) = report_heave::rms_error(&points, |p| p.real_time_m);
    let (d, n_d) = report_heave::rms_error(&points, |p| p.delayed_m);
    println!(
        "report: wrote {} ({} bytes): heave {:.1}-{:.1} s; against the truth: real time {} , delayed {}",
        args.out.display(),
        bytes.len(),
        from_ms as f64 / 1000.0,
        to_ms as f64 / 1000.0,
        if n_rt > 0 {
            format!("{:.1} cm RMS", 100.0 * rt)
        } else {
            "-".into()
        },
        if n_d > 0 {
            format!("{:.1} cm RMS", 100.0 * d)
        } else {
            "-".into()
        },
    );
    Ok(())
}
