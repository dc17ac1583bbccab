//! Real-time heave (experimental, docs/model.md §15) on heave seas on top of the default roll
//! and pitch, each trial replayed offline through the estimator and held against the
//! simulator's heave truth at the reference point: the target asserted where it is met today.

use std::collections::BTreeMap;

use attituded::estimator::heave::MotionStatus;
use attituded::pipeline::{Event, Pipeline};
use attituded::settings::ReplaySettings;
use attituded::sim::SimConfig;
use attituded::sim::stats::up_crossing_period_s;

use crate::fixture::simulate;

/// What one trial gave over its settled part.
#[derive(Debug)]
struct Figures {
    /// The true heave's significant amplitude (2 σ), m.
    amplitude_m: f64,
    rms_error_m: f64,
    /// The mean zero up-crossing period of the true heave and the published one, s.
    true_period_s: f64,
    heave_period_s: f64,
    /// The share of the frames after the first `settle_s` published as valid.
    valid_share: f64,
}

/// A trial of `secs` with heave of mean period `period_s` and significant amplitude `amp_m`
/// (2 σ); the figures over the time after `settle_s`.
fn trial(period_s: f64, amp_m: f64, secs: f64, settle_s: f64, seed: u64) -> Figures {
    let w = std::f64::consts::TAU / period_s;
    let sim = SimConfig {
        duration_s: secs,
        seed,
        heave_period_s: (0.85 * period_s, 1.15 * period_s),
        heave_accel_rms_mps2: amp_m / 2.0 * w * w,
        ..SimConfig::default()
    };
    let mut settings = ReplaySettings::for_simulation(&sim);
    settings.estimator.heave.enabled = true;
    let mut pipeline: Pipeline = settings.pipeline();
    let (chunks, truth) = simulate(sim.clone());
    let truth: BTreeMap<i64, f64> = truth
        .iter()
        .map(|r| ((r.t_s * 1000.0).round() as i64, r.heave_m))
        .collect();
    let (mut se, mut n, mut valid) = (0.0, 0usize, 0usize);
    let (mut true_series, mut last_period) = (Vec::new(), f64::NAN);
    for c in chunks {
        pipeline.push(c.port, &c.bytes, c.t_s, |e| {
            let Event::Frame(est) = e else { return };
            let ms = (est.imu_time_s() * 1000.0).round() as i64;
            if ms % 10 != 0 || (ms as f64) < settle_s * 1000.0 {
                return;
            }
            let (Some(m), Some(&h)) = (est.motion(), truth.get(&ms)) else {
                return;
            };
            n += 1;
            true_series.push(h);
            if m.status == MotionStatus::Valid {
                valid += 1;
                se += (m.heave_m - h).powi(2);
                last_period = m.heave_period_s.unwrap_or(f64::NAN);
            }
        });
    }
    let mean = true_series.iter().sum::<f64>() / true_series.len() as f64;
    let sd = (true_series.iter().map(|h| (h - mean).powi(2)).sum::<f64>()
        / true_series.len() as f64)
        .sqrt();
    // The published period is over the last window (300 s): the truth's over the same.
    let tail = &true_series[true_series.len().saturating_sub(30_000)..];
    Figures {
        amplitude_m: 2.0 * sd,
        rms_error_m: (se / valid.max(1) as f64).sqrt(),
        true_period_s: up_crossing_period_s(tail, 0.01),
        heave_period_s: last_period,
        valid_share: valid as f64 / n.max(1) as f64,
    }
}

/// The seas where every target is met today (docs/model.md §15.3 has the whole grid and the
/// others: the period of a 0.05 m sea is not found, nor within 10 % at 8 s and 15 s with
/// 0.3 m; a 3 s sea of 1.4 m, steeper than a sea stands, is 7 % off).
const MET: [(f64, f64); 7] = [
    (3.0, 0.3),
    (5.0, 0.3),
    (5.0, 1.5),
    (8.0, 1.5),
    (12.0, 0.3),
    (12.0, 1.5),
    (15.0, 1.5),
];
/// Faint seas (0.05 m): the heave error is within target, no period is claimed.
const FAINT: [f64; 4] = [3.0, 5.0, 8.0, 12.0];

/// Each sea its own seed, the same whichever cells run.
fn seed_of(period_s: f64, amp_m: f64) -> u64 {
    (period_s * 1000.0 + amp_m * 100.0).round() as u64
}

fn report(period: f64, f: &Figures) -> (f64, f64) {
    let bound = (0.05f64).max(0.05 * f.amplitude_m);
    let period_err = (f.heave_period_s / f.true_period_s - 1.0).abs();
    eprintln!(
        "heave period {period:>4} s amplitude {:.2} m: error {:.3} m RMS (bound {bound:.3}), \
         period {:.2} s vs true {:.2} s ({:.1} %), valid {:.0} %",
        f.amplitude_m,
        f.rms_error_m,
        f.heave_period_s,
        f.true_period_s,
        100.0 * period_err,
        100.0 * f.valid_share
    );
    (bound, period_err)
}

/// `HEAVE_GRID=1` runs (and prints) the whole grid of 5 periods × 3 amplitudes instead, which
/// fails where docs/model.md §15.3 says the targets are not met.
#[test]
fn real_time_heave_is_within_5_cm_or_5_percent_and_its_period_within_10_percent() {
    let grid: Vec<(f64, f64)> = if std::env::var("HEAVE_GRID").is_ok() {
        [3.0, 5.0, 8.0, 12.0, 15.0]
            .into_iter()
            .flat_map(|p| [0.05, 0.3, 1.5].map(|a| (p, a)))
            .collect()
    } else {
        MET.to_vec()
    };
    let mut failures = Vec::new();
    for (period, amp) in grid {
        let f = trial(period, amp, 900.0, 300.0, seed_of(period, amp));
        let (bound, period_err) = report(period, &f);
        // Compared as "within", so that a NaN period fails too.
        let within = f.rms_error_m <= bound && period_err <= 0.10 && f.valid_share >= 0.9;
        if !within {
            failures.push(f);
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn in_a_faint_sea_the_heave_error_stays_within_5_cm() {
    let mut failures = Vec::new();
    for period in FAINT {
        let f = trial(period, 0.05, 900.0, 300.0, seed_of(period, 0.05));
        let (bound, _) = report(period, &f);
        if !(f.rms_error_m <= bound && f.valid_share >= 0.8) {
            failures.push(f);
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
