//! Offline replay: a capture's byte streams through the same framers and estimator the daemon
//! runs, in arrival order, as fast as the CPU allows; and the accuracy figures against truth.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::capture::Capture;
use crate::estimator::{Estimate, EstimatorStats};
use crate::pipeline::{Event, Pipeline};
use crate::protocol::compass::CompassStats;
use crate::protocol::kvh::KvhStats;
use crate::sim::{Port, TruthRow};

/// Times at which the bias error is reported, s (the 60/120/300 s).
pub const CHECKPOINTS_S: [f64; 3] = [60.0, 120.0, 300.0];
/// The seed's target bias error, deg/s.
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
    pub estimator: EstimatorStats,
    pub imu_errors: u64,
    pub compass_errors: u64,
}

/// Replays `capture` through `pipeline`, sampling an estimate every `1 / sample_rate_hz`
/// seconds of IMU time.
pub fn run(capture: &Capture, mut pipeline: Pipeline, sample_rate_hz: f64) -> ReplayRun {
    let mut out = ReplayRun::default();
    let period = 1.0 / sample_rate_hz;
    // Sample k is taken at the first frame at or after k·period (half a frame of slack).
    let slack = 0.5 / pipeline.estimator.config().imu_rate_hz;
    let mut next_sample = 0.0f64;
    let (mut imu_errors, mut compass_errors) = (0u64, 0u64);
    for (row, bytes) in capture.chunks() {
        match row.port {
            Port::Imu => pipeline.imu_bytes(bytes, row.t_s, |e| match e {
                Event::Frame(est) => {
                    let t = est.imu_time_s();
                    if t + slack >= next_sample {
                        if let Some(e) = est.estimate() {
                            out.estimates.push(e);
                        }
                        next_sample = ((t + slack) / period).floor() * period + period;
                    }
                }
                Event::ImuError(_) => imu_errors += 1,
                Event::CompassError(_) => compass_errors += 1,
            }),
            Port::Compass => pipeline.compass_bytes(bytes, row.t_s, |e| {
                if let Event::CompassError(_) = e {
                    compass_errors += 1;
                }
            }),
        }
    }
    out.frames = pipeline.kvh.stats().frames;
    out.kvh = *pipeline.kvh.stats();
    out.compass = *pipeline.compass.stats();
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
    let (mut sq, mut n) = ([0.0f64; 3], 0usize);
    let (mut att_ok, mut bias_ok) = (0usize, 0usize);
    for (e, t) in pairs.iter().filter(|(e, _)| e.imu_time_s >= RMS_FROM_S) {
        let err = [
            e.roll_deg - t.roll_deg,
            e.pitch_deg - t.pitch_deg,
            (e.yaw_deg - t.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
        ];
        for i in 0..3 {
            sq[i] += err[i] * err[i];
        }
        let b = bias_err(e, t);
        att_ok += usize::from((0..3).all(|i| err[i].abs() <= 3.0 * e.std_deg[i]));
        bias_ok += usize::from((0..3).all(|i| b[i].abs() <= 3.0 * e.bias_std_dps[i]));
        n += 1;
    }
    if n > 0 {
        acc.att_rms_deg = sq.map(|s| (s / n as f64).sqrt());
    }
    if n > 0 {
        acc.att_within_3sigma = att_ok as f64 / n as f64;
        acc.bias_within_3sigma = bias_ok as f64 / n as f64;
    }
    acc
}
