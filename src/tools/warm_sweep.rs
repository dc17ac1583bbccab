//! The sweep's warm-start trials (`attituded sweep --warm-file`): each trial of a grid replayed
//! cold, then from a state file that is right, then from files whose gyro bias is off by each
//! given error on each axis in turn (an edited file, a gyro changed), all with the small σ
//! a real file carries. What is scored is what a warm start must never do and how long it
//! costs: attitude samples `converged` yet beyond 3σ while the file is on probation, bias
//! samples `converged` yet beyond 3σ, whether and when the file is turned down, and when the
//! published bias is within `replay::TARGET_DPS` (0.05 deg/s) of the truth for good, against the cold start's.
//! Pure computation, like `sweep`.

use serde::Serialize;

use crate::estimator::{BiasBelief, Estimate, Estimator};
use crate::filter::FilterStatus;
use crate::pipeline::Event;
use crate::replay::{TARGET_DPS, attitude_error};
use crate::stream::TruthRow;
use crate::stream::capture::Capture;
use crate::tools::sim::Simulator;
use crate::tools::sweep::{Trial, par_map};

/// The σ every file of the trials carries, deg/s (what a filter converged for minutes
/// writes).
pub const FILE_STD_DPS: f64 = 0.003;

/// Which file a run starts from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum File {
    /// The true bias at the start.
    Right,
    /// The true bias with `error_dps` added on `axis` (0 roll, 1 pitch, 2 yaw).
    Off { axis: usize, error_dps: f64 },
}

/// What one run from a file gave; times are s from the first estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WarmRun {
    pub file: File,
    /// When the file was turned down (None: kept, or never decided).
    pub rejected_s: Option<f64>,
    /// When the probation ended, either way (None: still on it at the end).
    pub probation_end_s: Option<f64>,
    /// Attitude samples `converged` with an axis beyond 3σ while on probation, and the largest
    /// such error, deg; of how many `converged` on probation.
    pub wrong_on_probation: usize,
    pub worst_wrong_deg: f64,
    pub converged_on_probation: usize,
    /// The same over the whole run: what the filter does once on its own (a cold start's
    /// consistency, to set the warm start's against).
    pub wrong: usize,
    pub converged: usize,
    /// Samples with the bias `converged` and an axis beyond 3σ of it (and beyond 0.01 deg/s),
    /// over the whole run, and the largest such error, deg/s; and how many of them while on
    /// probation.
    pub bias_wrong: usize,
    pub worst_bias_wrong_dps: f64,
    pub bias_wrong_on_probation: usize,
    /// When the attitude was first `converged`, and the bias first `converged`.
    pub attitude_converged_s: Option<f64>,
    pub bias_converged_s: Option<f64>,
    /// When the bias was within `TARGET_DPS` for good (None: not by the end).
    pub within_s: Option<f64>,
}

/// One trial's runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WarmTrialResult {
    pub trial: Trial,
    /// The cold start, scored the same way (its `file` says `Right`, unused).
    pub cold: WarmRun,
    pub runs: Vec<WarmRun>,
}

/// The files of a trial: the right one, then each error on each axis.
pub fn files(errors_dps: &[f64]) -> Vec<File> {
    let mut out = vec![File::Right];
    for &error_dps in errors_dps {
        for axis in 0..3 {
            out.push(File::Off { axis, error_dps });
        }
    }
    out
}

/// Simulates one trial and replays it cold and from every file of `files(errors_dps)`.
pub fn run_trial(trial: &Trial, errors_dps: &[f64]) -> WarmTrialResult {
    let cfg = trial.sim_config();
    let capture = Capture::from_events(Simulator::new(cfg.clone()));
    let settings = trial.settings(&cfg);
    let truth_bias = capture.truth.first().map_or([0.0; 3], |r| r.bias_dps);
    let replay = |belief: Option<BiasBelief>| {
        let mut pipeline = settings.pipeline();
        if let Some(b) = belief {
            pipeline.estimator.warm_start(b);
        }
        let mut log = Log::default();
        for (row, bytes) in capture.chunks() {
            pipeline.push(row.port, bytes, row.t_s, |e| {
                if let Event::Frame(est) = e {
                    log.push(est);
                }
            });
        }
        log
    };
    let cold = replay(None).score(&capture.truth);
    let runs = files(errors_dps)
        .into_iter()
        .map(|file| {
            let mut bias_dps = truth_bias;
            if let File::Off { axis, error_dps } = file {
                bias_dps[axis] += error_dps;
            }
            let s = replay(Some(BiasBelief {
                bias_dps,
                std_dps: [FILE_STD_DPS; 3],
            }))
            .score(&capture.truth);
            WarmRun { file, ..s }
        })
        .collect();
    WarmTrialResult {
        trial: *trial,
        cold,
        runs,
    }
}

/// `run_trial` over every trial on `threads` threads, in the trials' order.
pub fn run_all(trials: &[Trial], errors_dps: &[f64], threads: usize) -> Vec<WarmTrialResult> {
    par_map(trials, threads, |t| run_trial(t, errors_dps))
}

/// One replay's estimates with what the estimator said of its probation at each.
#[derive(Default)]
struct Log {
    samples: Vec<(Estimate, bool)>,
    rejected_t: Option<f64>,
    probation_end_t: Option<f64>,
    was_on_probation: bool,
}

impl Log {
    fn push(&mut self, est: &Estimator) {
        let Some(e) = est.estimate() else { return };
        let on = est.on_probation();
        if self.rejected_t.is_none() && est.stats().warm_start_rejected > 0 {
            self.rejected_t = Some(e.imu_time_s);
        }
        if self.was_on_probation && !on && self.probation_end_t.is_none() {
            self.probation_end_t = Some(e.imu_time_s);
        }
        self.was_on_probation |= on;
        self.samples.push((e, on));
    }

    /// The run scored against the truth (`file` is the caller's to set).
    fn score(&self, truth: &[TruthRow]) -> WarmRun {
        let t0 = self.samples.first().map_or(0.0, |(e, _)| e.imu_time_s);
        let since = |t: f64| t - t0;
        let mut run = WarmRun {
            file: File::Right,
            rejected_s: self.rejected_t.map(since),
            probation_end_s: self.probation_end_t.map(since),
            wrong_on_probation: 0,
            worst_wrong_deg: 0.0,
            converged_on_probation: 0,
            wrong: 0,
            converged: 0,
            bias_wrong: 0,
            worst_bias_wrong_dps: 0.0,
            bias_wrong_on_probation: 0,
            attitude_converged_s: None,
            bias_converged_s: None,
            within_s: Some(0.0),
        };
        let mut k = 0;
        for (e, on_probation) in &self.samples {
            while k + 1 < truth.len() && truth[k + 1].t_s <= e.imu_time_s + 1e-9 {
                k += 1;
            }
            let Some(tr) = truth.get(k) else { break };
            let t = since(e.imu_time_s);
            let converged = e.status == FilterStatus::Converged;
            if converged && run.attitude_converged_s.is_none() {
                run.attitude_converged_s = Some(t);
            }
            if e.converged && run.bias_converged_s.is_none() {
                run.bias_converged_s = Some(t);
            }
            let err = attitude_error(e, tr);
            if converged {
                let beyond = (0..3).filter(|&i| err[i].abs() > 3.0 * e.std_deg[i]);
                let worst = beyond.map(|i| err[i].abs()).reduce(f64::max);
                run.converged += 1;
                run.wrong += usize::from(worst.is_some());
                if *on_probation {
                    run.converged_on_probation += 1;
                    if let Some(worst) = worst {
                        run.wrong_on_probation += 1;
                        run.worst_wrong_deg = run.worst_wrong_deg.max(worst);
                    }
                }
            }
            let bias_err: [f64; 3] =
                std::array::from_fn(|i| (e.bias_dps[i] - tr.bias_dps[i]).abs());
            if e.converged {
                let beyond = (0..3).filter(|&i| bias_err[i] > (3.0 * e.bias_std_dps[i]).max(0.01));
                if let Some(worst) = beyond.map(|i| bias_err[i]).reduce(f64::max) {
                    run.bias_wrong += 1;
                    run.bias_wrong_on_probation += usize::from(*on_probation);
                    run.worst_bias_wrong_dps = run.worst_bias_wrong_dps.max(worst);
                }
            }
            if bias_err.iter().any(|v| v.is_nan() || *v > TARGET_DPS) {
                run.within_s = None;
            } else if run.within_s.is_none() {
                run.within_s = Some(t);
            }
        }
        run
    }
}

/// The figures of a set of warm trials, one line per file kind, and the cold starts'.
pub fn summary(results: &[WarmTrialResult]) -> String {
    let mut out = String::from(
        "| start | runs | turned down | converged & beyond 3σ on probation: samples, share (worst) | converged & beyond 3σ, whole run: share | bias converged & beyond 3σ (worst) | attitude converged, s (median / max) | bias within 0.05 deg/s, s (median / max) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let cold: Vec<&WarmRun> = results.iter().map(|t| &t.cold).collect();
    out.push_str(&line("cold", &cold));
    let mut kinds: Vec<String> = Vec::new();
    for r in results.iter().flat_map(|t| &t.runs) {
        let k = kind(&r.file);
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    for k in kinds {
        let runs: Vec<&WarmRun> = results
            .iter()
            .flat_map(|t| &t.runs)
            .filter(|r| kind(&r.file) == k)
            .collect();
        out.push_str(&line(&k, &runs));
    }
    out
}

/// One row of `summary`.
fn line(name: &str, runs: &[&WarmRun]) -> String {
    let turned = runs.iter().filter(|r| r.rejected_s.is_some()).count();
    let sum = |f: fn(&WarmRun) -> usize| runs.iter().map(|r| f(r)).sum::<usize>();
    let worst = |f: fn(&WarmRun) -> f64| runs.iter().map(|r| f(r)).fold(0.0, f64::max);
    let share = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let wrong = sum(|r| r.wrong_on_probation);
    let on_probation = share(wrong, sum(|r| r.converged_on_probation));
    let whole = share(sum(|r| r.wrong), sum(|r| r.converged));
    let median_max = |f: fn(&WarmRun) -> Option<f64>| {
        let mut v: Vec<f64> = runs.iter().map(|r| f(r).unwrap_or(f64::INFINITY)).collect();
        v.sort_by(f64::total_cmp);
        let at = |i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        format!(
            "{:.1} / {:.1}",
            at(v.len() / 2),
            at(v.len().saturating_sub(1))
        )
    };
    format!(
        "| {name} | {} | {turned} | {wrong}, {on_probation:.2} % ({:.2}°) | {whole:.2} % | {} ({:.3}) | {} | {} |\n",
        runs.len(),
        worst(|r| r.worst_wrong_deg),
        sum(|r| r.bias_wrong),
        worst(|r| r.worst_bias_wrong_dps),
        median_max(|r| r.attitude_converged_s),
        median_max(|r| r.within_s),
    )
}

/// "right", or "off 0.2 deg/s" (every axis together).
fn kind(f: &File) -> String {
    match f {
        File::Right => "right".into(),
        File::Off { error_dps, .. } => format!("off {error_dps} deg/s"),
    }
}
