//! Offline replay: a capture's byte streams through the same framers and estimator the daemon
//! runs, in arrival order, as fast as the CPU allows; and the accuracy figures against truth.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::estimator::{Estimate, EstimatorStats};
use crate::filter::status::FilterStatus;
use crate::pipeline::{Event, Grid, Pipeline};
use crate::protocol::compass::CompassStats;
use crate::protocol::gnss::GnssStats;
use crate::protocol::kvh::KvhStats;
use crate::stream::TruthRow;
use crate::stream::capture::Capture;

/// Times at which the bias error is reported, s (60, 120 and 300 s after start; 300 s is the source report's
/// evaluation time, docs/source-report.md §3.5).
pub const CHECKPOINTS_S: [f64; 3] = [60.0, 120.0, 300.0];
/// The source report's target bias error (docs/source-report.md §3.5), deg/s.
pub const TARGET_DPS: f64 = 0.05;
/// Attitude RMS is taken from this time on, after the start-up transient, s.
pub const RMS_FROM_S: f64 = 30.0;

/// What a replay produced.
#[derive(Clone, Debug, Default)]
pub struct ReplayRun {
    /// Estimates sampled at the requested rate (IMU time).
    pub estimates: Vec<Estimate>,
    pub frames: u64,
    pub kvh: KvhStats,
    pub compass: CompassStats,
    pub gnss: GnssStats,
    pub estimator: EstimatorStats,
    pub imu_errors: u64,
    pub compass_errors: u64,
    pub gnss_errors: u64,
}

/// Replays `capture` through `pipeline`, sampling an estimate every `1 / sample_rate_hz`
/// seconds of IMU time.
pub fn run(capture: &Capture, mut pipeline: Pipeline, sample_rate_hz: f64) -> ReplayRun {
    run_through(capture, &mut pipeline, sample_rate_hz)
}

/// `run`, leaving the pipeline to the caller (what its estimator learnt: a deviation
/// curve, a bias for the state file).
pub fn run_through(capture: &Capture, pipeline: &mut Pipeline, sample_rate_hz: f64) -> ReplayRun {
    let mut out = ReplayRun::default();
    // Sample k is taken at the first frame at or after k·period (half a frame of slack), as
    // the daemon publishes.
    let slack = 0.5 / pipeline.estimator.config().imu_rate_hz;
    let mut grid = Grid::new(sample_rate_hz);
    let (mut imu_errors, mut compass_errors, mut gnss_errors) = (0u64, 0u64, 0u64);
    for (row, bytes) in capture.chunks() {
        pipeline.push(row.port, bytes, row.t_s, |e| match e {
            Event::Frame(est) => {
                if grid.due(est.imu_time_s(), slack) {
                    if let Some(e) = est.estimate() {
                        out.estimates.push(e);
                    }
                }
            }
            Event::ImuError(_) => imu_errors += 1,
            Event::CompassError(_) => compass_errors += 1,
            Event::GnssError(_) => gnss_errors += 1,
            // The choice is in `pipeline.heading_sources`.
            Event::HeadingSource { .. } | Event::GnssSource { .. } | Event::Declination { .. } => {}
        });
    }
    out.frames = pipeline.imu.stats().frames;
    out.kvh = *pipeline.imu.stats();
    out.compass = *pipeline.compass.stats();
    out.gnss = *pipeline.gnss.stats();
    out.gnss_errors = gnss_errors;
    out.estimator = pipeline.estimator.stats();
    out.imu_errors = imu_errors;
    out.compass_errors = compass_errors;
    out
}

/// Accuracy of a run against truth (estimate minus truth).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Accuracy {
    /// Bias error per axis at each checkpoint within the run, deg/s.
    pub bias_err_dps: BTreeMap<String, [f64; 3]>,
    /// First time after which every axis stays within `TARGET_DPS` to the end, s.
    #[serde(rename = "reach_0.05_s")]
    pub reach_s: Option<f64>,
    /// Roll, pitch, yaw RMS error from `RMS_FROM_S` on, deg.
    pub att_rms_deg: [f64; 3],
    /// Share of samples from `RMS_FROM_S` on with every attitude axis within its own 3σ.
    pub att_within_3sigma: f64,
    /// The same for the three biases.
    pub bias_within_3sigma: f64,
    /// Bias error per axis at the last sample, deg/s (NaN with no samples).
    pub bias_err_end_dps: [f64; 3],
    /// Bias RMS error per axis from `RMS_FROM_S` on, deg/s.
    pub bias_rms_dps: [f64; 3],
    /// Attitude RMS error over the mean published σ, per axis, from `RMS_FROM_S` on: an
    /// honest σ gives about 1 (NaN with no samples).
    pub att_err_over_sigma: [f64; 3],
    /// The same for the biases.
    pub bias_err_over_sigma: [f64; 3],
    /// Samples whose status was `converged` while some bias error exceeded `TARGET_DPS`.
    pub converged_over_target: u64,
    /// Samples matched to truth from `RMS_FROM_S` on.
    pub samples: u64,
}

impl Accuracy {
    /// The checkpoints' bias errors in time order (the map's keys sort as text: "120" < "60").
    pub fn bias_err_by_time(&self) -> Vec<(f64, [f64; 3])> {
        let mut v: Vec<(f64, [f64; 3])> = self
            .bias_err_dps
            .iter()
            .filter_map(|(t, e)| t.parse::<f64>().ok().map(|t| (t, *e)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }
}

/// Estimate minus truth of roll, pitch and yaw (yaw wrapped to [−180, 180)), deg.
pub fn attitude_error(e: &Estimate, t: &TruthRow) -> [f64; 3] {
    [
        e.roll_deg - t.roll_deg,
        e.pitch_deg - t.pitch_deg,
        (e.yaw_deg - t.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
    ]
}

/// Matches estimates to truth rows by IMU time and computes the figures.
pub fn accuracy(estimates: &[Estimate], truth: &[TruthRow]) -> Accuracy {
    let mut acc = Accuracy::default();
    if truth.is_empty() || estimates.is_empty() {
        return acc;
    }
    let mut pairs = Vec::with_capacity(estimates.len());
    let mut ti = 0;
    for e in estimates {
        while ti + 1 < truth.len() && truth[ti + 1].t_s <= e.imu_time_s + 1e-6 {
            ti += 1;
        }
        if (truth[ti].t_s - e.imu_time_s).abs() < 1e-3 {
            pairs.push((e, &truth[ti]));
        }
    }
    let bias_err = |e: &Estimate, t: &TruthRow| -> [f64; 3] {
        std::array::from_fn(|i| e.bias_dps[i] - t.bias_dps[i])
    };
    for cp in CHECKPOINTS_S {
        if let Some((e, t)) = pairs.iter().find(|(e, _)| e.imu_time_s + 1e-6 >= cp) {
            acc.bias_err_dps.insert(format!("{cp:.0}"), bias_err(e, t));
        }
    }
    let mut reach = None;
    for (e, t) in &pairs {
        let ok = bias_err(e, t).iter().all(|v| v.abs() <= TARGET_DPS);
        match (ok, reach) {
            (true, None) => reach = Some(e.imu_time_s),
            (false, _) => reach = None,
            _ => {}
        }
    }
    acc.reach_s = reach;
    acc.bias_err_end_dps = [f64::NAN; 3];
    acc.att_err_over_sigma = [f64::NAN; 3];
    acc.bias_err_over_sigma = [f64::NAN; 3];
    if let Some((e, t)) = pairs.last() {
        acc.bias_err_end_dps = bias_err(e, t);
    }
    acc.converged_over_target = pairs
        .iter()
        .filter(|(e, t)| {
            e.status == FilterStatus::Converged
                && bias_err(e, t).iter().any(|v| v.abs() > TARGET_DPS)
        })
        .count() as u64;
    let (mut sq, mut n) = ([0.0f64; 3], 0usize);
    let (mut bias_sq, mut att_sigma, mut bias_sigma) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    let (mut att_ok, mut bias_ok) = (0usize, 0usize);
    for (e, t) in pairs.iter().filter(|(e, _)| e.imu_time_s >= RMS_FROM_S) {
        let err = attitude_error(e, t);
        let b = bias_err(e, t);
        for i in 0..3 {
            sq[i] += err[i] * err[i];
            bias_sq[i] += b[i] * b[i];
            att_sigma[i] += e.std_deg[i];
            bias_sigma[i] += e.bias_std_dps[i];
        }
        att_ok += usize::from((0..3).all(|i| err[i].abs() <= 3.0 * e.std_deg[i]));
        bias_ok += usize::from((0..3).all(|i| b[i].abs() <= 3.0 * e.bias_std_dps[i]));
        n += 1;
    }
    acc.samples = n as u64;
    if n > 0 {
        let nf = n as f64;
        acc.att_rms_deg = sq.map(|s| (s / nf).sqrt());
        acc.bias_rms_dps = bias_sq.map(|s| (s / nf).sqrt());
        acc.att_err_over_sigma = std::array::from_fn(|i| acc.att_rms_deg[i] / (att_sigma[i] / nf));
        acc.bias_err_over_sigma =
            std::array::from_fn(|i| acc.bias_rms_dps[i] / (bias_sigma[i] / nf));
    }
    if n > 0 {
        acc.att_within_3sigma = att_ok as f64 / n as f64;
        acc.bias_within_3sigma = bias_ok as f64 / n as f64;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_come_in_time_order() {
        let mut a = Accuracy::default();
        for t in ["120", "300", "60"] {
            a.bias_err_dps
                .insert(t.to_string(), [t.parse().unwrap(); 3]);
        }
        let times: Vec<f64> = a.bias_err_by_time().iter().map(|(t, _)| *t).collect();
        assert_eq!(times, [60.0, 120.0, 300.0]);
        assert_eq!(a.bias_err_by_time()[2].1, [300.0; 3]);
    }

    fn truth(t_s: f64) -> TruthRow {
        TruthRow {
            t_s,
            roll_deg: 1.0,
            pitch_deg: -2.0,
            yaw_deg: 359.5,
            rate_dps: [0.0; 3],
            bias_dps: [0.5, -0.7, 0.9],
            heave_m: 0.0,
            heave_velocity_mps: 0.0,
        }
    }

    /// An estimate at `t_s` off truth by `att` (deg) and `bias` (deg/s), publishing σ.
    fn estimate(t_s: f64, att: f64, bias: f64, std: f64, bias_std: f64) -> Estimate {
        let t = truth(t_s);
        Estimate {
            imu_time_s: t_s,
            roll_deg: t.roll_deg + att,
            pitch_deg: t.pitch_deg - att,
            yaw_deg: (t.yaw_deg + att).rem_euclid(360.0),
            rate_dps: [0.0; 3],
            std_deg: [std; 3],
            bias_dps: std::array::from_fn(|i| t.bias_dps[i] + bias),
            bias_std_dps: [bias_std; 3],
            status: FilterStatus::Converged,
            converged: true,
        }
    }

    #[test]
    fn honest_sigma_ratio_end_error_and_converged_count() {
        // From 0 to 100 s at 10 Hz: attitude errors alternate ±0.1° with σ 0.1 (ratio 1,
        // all within 3σ); bias error 0.01 with σ 0.04 (ratio 0.25) until 80 s, then 0.08
        // with σ 0.02 (outside 3σ, over the target, while "converged").
        let (mut est, mut tru) = (Vec::new(), Vec::new());
        for k in 0..=1000 {
            let t = k as f64 * 0.1;
            let att = if k % 2 == 0 { 0.1 } else { -0.1 };
            let (b, bs) = if t < 80.0 { (0.01, 0.04) } else { (0.08, 0.02) };
            est.push(estimate(t, att, b, 0.1, bs));
            tru.push(truth(t));
        }
        let acc = accuracy(&est, &tru);
        assert_eq!(acc.samples, 701);
        for i in 0..3 {
            assert!((acc.att_err_over_sigma[i] - 1.0).abs() < 1e-9, "{acc:?}");
            assert!((acc.bias_err_end_dps[i] - 0.08).abs() < 1e-9, "{acc:?}");
        }
        // 30-80 s: 500 samples of 0.01; 80-100 s: 201 of 0.08.
        let rms = ((500.0 * 1e-4 + 201.0 * 0.0064) / 701.0f64).sqrt();
        let sigma = (500.0 * 0.04 + 201.0 * 0.02) / 701.0;
        assert!((acc.bias_rms_dps[1] - rms).abs() < 1e-9, "{acc:?}");
        assert!((acc.bias_err_over_sigma[2] - rms / sigma).abs() < 1e-9);
        assert_eq!(acc.converged_over_target, 201);
        assert!((acc.att_within_3sigma - 1.0).abs() < 1e-12);
        assert!((acc.bias_within_3sigma - 500.0 / 701.0).abs() < 1e-12);
        assert_eq!(acc.reach_s, None);
    }

    #[test]
    fn no_samples_gives_nan_ratios_not_zeros() {
        let tru: Vec<_> = (0..10).map(|k| truth(k as f64)).collect();
        let est: Vec<_> = (0..10)
            .map(|k| estimate(k as f64, 0.0, 0.0, 0.1, 0.01))
            .collect();
        let acc = accuracy(&est, &tru);
        assert_eq!(acc.samples, 0);
        assert!(acc.att_err_over_sigma.iter().all(|v| v.is_nan()));
        assert_eq!(acc.bias_err_end_dps, [0.0; 3]);
        assert_eq!(acc.converged_over_target, 0);
    }
}
