//! The sea-state sweep: a grid of simulated trials (seas from harbour to rough, the
//! installation told to the estimator or not, FOG or MEMS gyro, several seeds), each replayed
//! offline through the same pipeline as `attituded replay`, scored against truth, and set
//! out as a Markdown table, a summary line and a JSON line. Pure computation (the runner
//! uses threads, no files); `attituded sweep` prints it.

use serde::Serialize;

use crate::estimator::{EstimatorConfig, FilterKind, InsConfig};
use crate::filter::NoiseParams;
use crate::pipeline::Pipeline;
use crate::replay::{self, Accuracy, TARGET_DPS};
use crate::settings::ReplaySettings;
use crate::stream::capture::Capture;
use crate::tools::sim::{GyroClass, Sea, SeaState, SimConfig, Simulator};

/// Share of samples that must lie within 3σ for a trial to pass.
pub const WITHIN_3SIGMA_MIN: f64 = 0.95;
/// Estimate sampling rate of the replays, Hz.
pub const SAMPLE_RATE_HZ: f64 = 100.0;

/// One point of the sea grid: a label and its sea (None: the default trial, docs/source-report.md §3.7).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SeaPoint {
    pub label: &'static str,
    pub sea: Option<Sea>,
}

/// The full grid's seas: the named sea states plus short chop, long swell and a steep
/// short sea, spanning mean |roll rate| 5-40 deg/s, peak periods 1-8 s, heave 0-3 m/s², and
/// hulls that follow 0-70 % of the wave slope ("flat" and the default trial: none).
pub fn seas() -> Vec<SeaPoint> {
    let named = |s: SeaState| SeaPoint {
        label: s.as_str(),
        sea: s.sea(),
    };
    vec![
        named(SeaState::Calm),
        SeaPoint {
            label: "flat",
            sea: Some(Sea::new((5.0, 4.0), (2.0, 4.0), (0.3, 6.0), (0.0, 4.0))),
        },
        named(SeaState::Seed),
        SeaPoint {
            label: "chop",
            sea: Some(Sea::new((15.0, 1.0), (8.0, 1.0), (1.5, 2.0), (1.0, 1.0)).following(0.3)),
        },
        SeaPoint {
            label: "swell",
            sea: Some(Sea::new((5.0, 8.0), (3.0, 7.0), (0.5, 8.0), (0.5, 8.0)).following(0.7)),
        },
        named(SeaState::Moderate),
        SeaPoint {
            label: "steep",
            sea: Some(Sea::new((30.0, 1.2), (15.0, 1.2), (3.0, 2.0), (2.5, 1.5)).following(0.5)),
        },
        named(SeaState::Beam),
        named(SeaState::Rough),
    ]
}

/// The short grid's seas: harbour, the default trial ("seed"), moderate and rough.
pub fn short_seas() -> Vec<SeaPoint> {
    let all = seas();
    ["calm", "seed", "moderate", "rough"]
        .iter()
        .filter_map(|l| all.iter().find(|p| p.label == *l).copied())
        .collect()
}

/// One trial of the grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Trial {
    pub sea: SeaPoint,
    pub seed: u64,
    /// Whether the estimator is told the installation (lever arm and speed).
    pub told: bool,
    /// Whether the boat carries a GNSS receiver (`GNSS_RATE_HZ`) whose speed aids the filter.
    pub gnss: bool,
    pub gyro: GyroClass,
    pub duration_s: f64,
    /// What every trial of the grid changes from the default boat.
    pub boat: BoatChanges,
    /// Whether the estimator learns the compass deviation (`learn_deviation`).
    pub learn_deviation: bool,
    /// The filter behind the estimate (`[estimator] filter`).
    pub filter: FilterKind,
}

/// Changes to the simulated boat that every trial of a grid shares (`attituded sweep
/// --speed-variation`, `--compass-deviation`, `--compass-lag`, `--gnss-outage`,
/// `--gnss-latency`, `--gnss-antenna`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BoatChanges {
    /// Speed change around the speed: amplitude m/s, period s (`SimConfig::speed_at`).
    pub speed_variation: Option<(f64, f64)>,
    /// The compass's unreported deviation A, B, C, deg.
    pub compass_deviation_deg: Option<[f64; 3]>,
    /// The compass's lag, s.
    pub compass_lag_s: Option<f64>,
    /// The receiver (in the trials with one) is silent from START for LEN, s.
    pub gnss_outage: Option<(f64, f64)>,
    /// The receiver's lines are this late, s (the estimator is not told).
    pub gnss_latency_s: Option<f64>,
    /// The receiver's antenna, body axes from the roll centre, m (told where the
    /// installation is).
    pub gnss_antenna_m: Option<[f64; 3]>,
}

impl BoatChanges {
    fn apply(&self, cfg: &mut SimConfig) {
        if let Some((a, p)) = self.speed_variation {
            cfg.speed_variation_mps = a;
            cfg.speed_period_s = p;
        }
        if let Some(d) = self.compass_deviation_deg {
            cfg.compass_uncompensated_deg = d;
        }
        if let Some(l) = self.compass_lag_s {
            cfg.compass_lag_s = l;
        }
        if self.gnss_outage.is_some() {
            cfg.faults.gnss_outage = self.gnss_outage;
        }
        if let Some(l) = self.gnss_latency_s {
            cfg.gnss_latency_s = l;
        }
        if let Some(r) = self.gnss_antenna_m {
            cfg.gnss_antenna_m = r;
        }
    }
}

impl Trial {
    /// The simulated trial.
    pub fn sim_config(&self) -> SimConfig {
        let mut cfg = SimConfig {
            seed: self.seed,
            duration_s: self.duration_s,
            ..SimConfig::default()
        };
        if let Some(sea) = self.sea.sea {
            sea.apply(&mut cfg);
        }
        self.gyro.apply(&mut cfg);
        if self.gnss {
            cfg.gnss_rate_hz = GNSS_RATE_HZ;
        }
        self.boat.apply(&mut cfg);
        cfg
    }

    /// What the estimator is told: the matching settings, or those without the lever arm
    /// and speed.
    pub fn settings(&self, cfg: &SimConfig) -> ReplaySettings {
        let mut s = ReplaySettings::for_simulation(cfg);
        if !self.told {
            s.estimator.lever_arm_m = [0.0; 3];
            s.estimator.gnss_antenna_m = None;
            s.estimator.speed_mps = None;
        }
        s.estimator.learn_deviation = self.learn_deviation;
        s.estimator.filter = self.filter;
        // The sweep scores attitude and bias, which heave leaves as they are
        // (`heave_leaves_the_attitude_and_the_bias_as_they_were`): not computed here.
        s.estimator.heave.enabled = false;
        s
    }
}

/// GNSS epochs per second in the trials with a receiver (a common survey receiver's rate).
pub const GNSS_RATE_HZ: f64 = 5.0;

/// The installations a grid compares: (told, gnss).
pub const INSTALLATIONS: [(bool, bool); 2] = [(true, false), (false, false)];
/// The aiding grid's: the installation told, not told, and not told but with GNSS.
pub const AIDING_INSTALLATIONS: [(bool, bool); 3] = [(true, false), (false, false), (false, true)];

/// The grid: every sea × told (yes, no) × gyro (FOG, MEMS) × `seeds` seeds (1, 2, ...).
pub fn grid(seas: &[SeaPoint], seeds: u32, duration_s: f64) -> Vec<Trial> {
    grid_of(seas, &INSTALLATIONS, seeds, duration_s)
}

/// The grid over the given installations (told, gnss).
pub fn grid_of(
    seas: &[SeaPoint],
    installations: &[(bool, bool)],
    seeds: u32,
    duration_s: f64,
) -> Vec<Trial> {
    let mut out = Vec::new();
    for sea in seas {
        for &(told, gnss) in installations {
            for gyro in [GyroClass::Fog, GyroClass::Mems] {
                for seed in 1..=u64::from(seeds) {
                    out.push(Trial {
                        sea: *sea,
                        seed,
                        told,
                        gnss,
                        gyro,
                        duration_s,
                        boat: BoatChanges::default(),
                        learn_deviation: EstimatorConfig::default().learn_deviation,
                        filter: FilterKind::default(),
                    });
                }
            }
        }
    }
    out
}

/// The short grid (one seed unless asked): 4 seas × 2 × 2.
pub fn short_grid(seeds: u32, duration_s: f64) -> Vec<Trial> {
    grid(&short_seas(), seeds, duration_s)
}

/// The full grid (3 seeds unless asked): 9 seas × 2 × 2.
pub fn full_grid(seeds: u32, duration_s: f64) -> Vec<Trial> {
    grid(&seas(), seeds, duration_s)
}

/// What one trial gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialResult {
    pub trial: Trial,
    pub reinitializations: u64,
    /// Times the accelerometer or the compass contradicted the attitude (status `degraded`
    /// for a second each): expected 0 on a healthy sensor set.
    pub contradictions: u64,
    pub accuracy: Accuracy,
    pub pass: bool,
    /// Why it failed (empty when it passed).
    pub failures: Vec<String>,
}

/// Simulates, replays and scores one trial.
pub fn run_trial(trial: &Trial) -> TrialResult {
    run_trial_with(trial, &Tuning::default())
}

/// `run_trial` with some of the estimator's parameters set by `tuning` (a tuning to try):
/// each key given replaces the trial's own value.
pub fn run_trial_with(trial: &Trial, tuning: &Tuning) -> TrialResult {
    let cfg = trial.sim_config();
    let mut settings = trial.settings(&cfg);
    tuning.apply(&mut settings.estimator);
    let capture = Capture::from_events(Simulator::new(cfg));
    let pipeline = Pipeline::new(
        settings.imu_format,
        settings.compass_correction(),
        settings.estimator,
    );
    let run = replay::run(&capture, pipeline, SAMPLE_RATE_HZ);
    let accuracy = replay::accuracy(&run.estimates, &capture.truth);
    let reinitializations = run.estimator.reinitializations;
    let contradictions = run.estimator.accel_contradictions + run.estimator.compass_contradictions;
    let failures = judge(reinitializations, &accuracy);
    TrialResult {
        trial: *trial,
        reinitializations,
        contradictions,
        pass: failures.is_empty(),
        accuracy,
        failures,
    }
}

/// The pass rules: no re-initialisation; every axis's bias error within `TARGET_DPS` at the
/// end; attitude and bias within 3σ on at least `WITHIN_3SIGMA_MIN` of the samples.
pub fn judge(reinitializations: u64, a: &Accuracy) -> Vec<String> {
    let mut out = Vec::new();
    if reinitializations > 0 {
        out.push(format!("{reinitializations} re-initialisations"));
    }
    if !a.bias_err_end_dps.iter().all(|e| e.abs() <= TARGET_DPS) {
        out.push(format!("end bias error over {TARGET_DPS} deg/s"));
    }
    if a.att_within_3sigma.is_nan() || a.att_within_3sigma < WITHIN_3SIGMA_MIN {
        out.push("attitude outside 3σ".into());
    }
    if a.bias_within_3sigma.is_nan() || a.bias_within_3sigma < WITHIN_3SIGMA_MIN {
        out.push("bias outside 3σ".into());
    }
    out
}

/// Runs `trials` on `threads` workers (at least one), results in grid order.
pub fn run_all(trials: &[Trial], threads: usize) -> Vec<TrialResult> {
    run_all_with(trials, threads, &Tuning::default())
}

/// Estimator keys to set on every trial (`sweep --noise`, `--ins`): `[estimator.noise]` and
/// `[estimator.ins]` keys, as parsed TOML, each checked on the defaults when parsed.
#[derive(Clone, Debug, Default)]
pub struct Tuning {
    noise: toml::Table,
    ins: toml::Table,
}

impl Tuning {
    /// Adds the `[estimator.noise]` keys of `text`; unknown keys and bad values are refused
    /// with their name.
    pub fn with_noise(mut self, text: &str) -> Result<Self, String> {
        self.noise = toml::from_str(text).map_err(|e| e.to_string())?;
        overlay(&self.noise, &NoiseParams::default(), NoiseParams::validate)?;
        Ok(self)
    }

    /// Adds the `[estimator.ins]` keys of `text`, checked as `with_noise`'s.
    pub fn with_ins(mut self, text: &str) -> Result<Self, String> {
        self.ins = toml::from_str(text).map_err(|e| e.to_string())?;
        overlay(&self.ins, &InsConfig::default(), InsConfig::validate)?;
        Ok(self)
    }

    /// Sets the keys on `cfg` (a set that does not fit it leaves that part as it was).
    pub fn apply(&self, cfg: &mut EstimatorConfig) {
        if let Ok(n) = overlay(&self.noise, &cfg.noise, NoiseParams::validate) {
            cfg.noise = n;
        }
        if let Ok(i) = overlay(&self.ins, &cfg.ins, InsConfig::validate) {
            cfg.ins = i;
        }
    }
}

/// `base` with the keys of `keys` set, checked by `validate`.
fn overlay<T, E: std::fmt::Display>(
    keys: &toml::Table,
    base: &T,
    validate: impl Fn(&T) -> Result<(), E>,
) -> Result<T, String>
where
    T: Serialize + serde::de::DeserializeOwned,
{
    let mut table = toml::Table::try_from(base).map_err(|e| e.to_string())?;
    for (k, v) in keys {
        table.insert(k.clone(), v.clone());
    }
    let t: T = table
        .try_into()
        .map_err(|e: toml::de::Error| e.to_string())?;
    validate(&t).map_err(|e| e.to_string())?;
    Ok(t)
}

/// `run_all` with the keys of `tuning` set on every trial.
pub fn run_all_with(trials: &[Trial], threads: usize, tuning: &Tuning) -> Vec<TrialResult> {
    par_map(trials, threads, |t| run_trial_with(t, tuning))
}

/// `f` of every item on `threads` threads (at least one), the results in the items' order.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect()
}

fn f3(v: &[f64; 3], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join("/")
}

/// The Markdown table, one row per trial.
pub fn markdown(results: &[TrialResult]) -> String {
    let mut out = String::from(
        "| sea | seed | told | gnss | gyro | reinit | \\|bias err\\| end r/p/y deg/s | att RMS r/p/y deg \
         | att in 3σ | bias in 3σ | att RMS/σ r/p/y | bias RMS/σ r/p/y | conv. & bias > 0.05 | result |\n\
         |---|---:|:-:|:-:|---|---:|---|---|---:|---:|---|---|---:|---|\n",
    );
    for r in results {
        let a = &r.accuracy;
        let t = &r.trial;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {} | {} | {} | {} |\n",
            t.sea.label,
            t.seed,
            if t.told { "y" } else { "n" },
            if t.gnss { "y" } else { "n" },
            t.gyro.as_str(),
            r.reinitializations,
            f3(&a.bias_err_end_dps.map(f64::abs), 4),
            f3(&a.att_rms_deg, 3),
            a.att_within_3sigma,
            a.bias_within_3sigma,
            f3(&a.att_err_over_sigma, 2),
            f3(&a.bias_err_over_sigma, 2),
            a.converged_over_target,
            if r.pass {
                "PASS".to_owned()
            } else {
                format!("FAIL ({})", r.failures.join("; "))
            },
        ));
    }
    out
}

/// The Markdown table of the grid's classes (installation told or not, GNSS or not, gyro),
/// one row each over its seas and seeds: the worst and the mean of max(roll, pitch) RMS, the
/// mean yaw RMS, the least share of samples with every attitude axis within 3σ, the largest
/// end |bias error| and the trials that failed.
pub fn class_table(results: &[TrialResult]) -> String {
    let mut out = String::from(
        "| class | trials | r/p RMS worst | r/p RMS mean | yaw RMS mean | att in 3σ least | \
         \\|bias err\\| end max | fail |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let mut classes: Vec<(bool, bool, GyroClass)> = Vec::new();
    for r in results {
        let k = (r.trial.told, r.trial.gnss, r.trial.gyro);
        if !classes.contains(&k) {
            classes.push(k);
        }
    }
    for (told, gnss, gyro) in classes {
        let rs: Vec<&TrialResult> = results
            .iter()
            .filter(|r| (r.trial.told, r.trial.gnss, r.trial.gyro) == (told, gnss, gyro))
            .collect();
        let n = rs.len() as f64;
        let rp: Vec<f64> = rs
            .iter()
            .map(|r| r.accuracy.att_rms_deg[0].max(r.accuracy.att_rms_deg[1]))
            .collect();
        let yaw = rs.iter().map(|r| r.accuracy.att_rms_deg[2]).sum::<f64>() / n;
        let within = rs
            .iter()
            .map(|r| r.accuracy.att_within_3sigma)
            .fold(f64::INFINITY, f64::min);
        let bias = rs
            .iter()
            .flat_map(|r| r.accuracy.bias_err_end_dps.map(f64::abs))
            .fold(0.0, f64::max);
        out.push_str(&format!(
            "| {}{}, {} | {} | {:.3} | {:.3} | {:.3} | {:.2} | {:.4} | {} |\n",
            if told { "described" } else { "not described" },
            if gnss { " + GNSS" } else { "" },
            gyro.as_str(),
            rs.len(),
            rp.iter().copied().fold(0.0, f64::max),
            rp.iter().sum::<f64>() / n,
            yaw,
            within,
            bias,
            rs.iter().filter(|r| !r.pass).count(),
        ));
    }
    out
}

/// "N trials: P pass, F fail".
pub fn summary(results: &[TrialResult]) -> String {
    let pass = results.iter().filter(|r| r.pass).count();
    format!(
        "{} trials: {} PASS, {} FAIL",
        results.len(),
        pass,
        results.len() - pass
    )
}

/// One JSON line: counts and every trial's figures.
pub fn json(results: &[TrialResult]) -> serde_json::Value {
    let pass = results.iter().filter(|r| r.pass).count();
    serde_json::json!({
        "trials": results.len(),
        "pass": pass,
        "fail": results.len() - pass,
        "results": results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tuning_sets_its_keys_and_refuses_a_bad_one_by_name() {
        let t = Tuning::default()
            .with_noise("compass_noise_std_deg = 2.5")
            .unwrap()
            .with_ins("speed_rw_mps_rt_s = 0.1")
            .unwrap();
        let mut cfg = EstimatorConfig::default();
        t.apply(&mut cfg);
        assert_eq!(cfg.ins.speed_rw_mps_rt_s, 0.1);
        assert_eq!(cfg.noise.compass_noise_std_deg, 2.5);
        let unknown = Tuning::default().with_ins("speed_rw = 0.1").unwrap_err();
        assert!(unknown.contains("speed_rw"), "{unknown}");
        let range = Tuning::default()
            .with_ins("speed_rw_mps_rt_s = 50.0")
            .unwrap_err();
        assert!(range.contains("speed_rw_mps_rt_s"), "{range}");
    }

    #[test]
    fn grid_spans_the_asked_ranges_and_every_combination() {
        let g = full_grid(2, 300.0);
        assert_eq!(g.len(), seas().len() * 2 * 2 * 2);
        let cfgs: Vec<SimConfig> = g.iter().map(Trial::sim_config).collect();
        for c in &cfgs {
            c.validate().unwrap_or_else(|e| panic!("{e}"));
        }
        let means: Vec<f64> = cfgs
            .iter()
            .map(|c| c.roll_rate_rms_dps * crate::tools::sim::config::MEAN_ABS_OVER_RMS)
            .collect();
        let (lo, hi) = means
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(lo <= 5.0 + 1e-9 && hi >= 40.0 - 1e-9, "{lo} {hi}");
        let heave_max = cfgs
            .iter()
            .map(|c| c.heave_accel_rms_mps2)
            .fold(0.0, f64::max);
        assert!(heave_max >= 3.0 && cfgs.iter().any(|c| c.heave_accel_rms_mps2 == 0.0));
        assert!(g.iter().any(|t| !t.told) && g.iter().any(|t| t.gyro == GyroClass::Mems));
        let untold = g
            .iter()
            .find(|t| !t.told)
            .map(|t| t.settings(&t.sim_config()));
        assert!(untold.is_some_and(|s| s.estimator.speed_mps.is_none()));
        assert_eq!(short_grid(1, 300.0).len(), 16);
    }

    #[test]
    fn judge_names_each_failure() {
        let good = Accuracy {
            bias_err_end_dps: [0.01, -0.02, 0.0],
            att_within_3sigma: 0.99,
            bias_within_3sigma: 0.96,
            ..Accuracy::default()
        };
        assert!(judge(0, &good).is_empty());
        let bad = Accuracy {
            bias_err_end_dps: [0.01, -0.06, f64::NAN],
            att_within_3sigma: 0.9,
            bias_within_3sigma: f64::NAN,
            ..good.clone()
        };
        let f = judge(2, &bad);
        assert_eq!(f.len(), 4, "{f:?}");
    }
}
