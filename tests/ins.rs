//! The inertial navigator (`[estimator] filter = "ins"`, docs/model.md §16) against the
//! truth, offline, on the cases where the report's filter was found wanting: a magnetic
//! compass with deviation and lag (yaw `converged` while wrong, the yaw bias taught the
//! compass's error), and an installation described not at all (roll and pitch worse than
//! the report's own method). Each case runs both filters on the same bytes.

use attituded::estimator::{BiasBelief, Estimator, EstimatorConfig, FilterKind};
use attituded::tools::sim::{CompassSentence, SimConfig};

use crate::common::{errors_from, matching_estimator};

/// The filter's figures on one capture.
struct Scored {
    acc: attituded::replay::Accuracy,
    /// Samples `converged` with an axis off by more than max(3σ, 2°), from 30 s on.
    converged_and_wrong: usize,
    /// Share of samples within 3σ, per axis, from 30 s on.
    within: [f64; 3],
    /// |yaw bias error| at the end, deg/s.
    yaw_bias_end: f64,
}

/// Simulates `sim` and replays it with `est` at 100 Hz of estimates: the run and the truth.
fn replay(
    sim: &SimConfig,
    est: EstimatorConfig,
) -> (
    attituded::replay::ReplayRun,
    Vec<attituded::tools::sim::TruthRow>,
) {
    replay_from(sim, est, None)
}

/// `replay`, the filter started from `warm` (a belief from the state file) where given.
fn replay_from(
    sim: &SimConfig,
    est: EstimatorConfig,
    warm: Option<BiasBelief>,
) -> (
    attituded::replay::ReplayRun,
    Vec<attituded::tools::sim::TruthRow>,
) {
    let (run, truth, _) = replay_prepared(sim, est, |e| {
        if let Some(b) = warm {
            e.warm_start(b);
        }
    });
    (run, truth)
}

/// `replay`, `prepare` handed the estimator before the first frame (what a state file would
/// give it): the run, the truth and the estimator at the end (what it learnt).
fn replay_prepared(
    sim: &SimConfig,
    est: EstimatorConfig,
    prepare: impl FnOnce(&mut Estimator),
) -> (
    attituded::replay::ReplayRun,
    Vec<attituded::tools::sim::TruthRow>,
    Estimator,
) {
    let capture = attituded::stream::capture::Capture::from_events(
        attituded::tools::sim::Simulator::new(sim.clone()),
    );
    let settings = attituded::settings::ReplaySettings {
        estimator: est,
        ..attituded::settings::ReplaySettings::for_simulation(sim)
    };
    let mut pipeline = settings.pipeline();
    prepare(&mut pipeline.estimator);
    let run = attituded::replay::run_through(&capture, &mut pipeline, 100.0);
    (run, capture.truth, pipeline.estimator)
}

fn score(sim: &SimConfig, est: EstimatorConfig) -> Scored {
    let (run, truth) = replay(sim, est);
    let acc = attituded::replay::accuracy(&run.estimates, &truth);
    let mut wrong = 0;
    let mut inside = [0usize; 3];
    let mut n = 0usize;
    for (e, err) in errors_from(&run.estimates, &truth, 30.0) {
        n += 1;
        let mut off = false;
        for i in 0..3 {
            let bound = 3.0 * e.std_deg[i];
            inside[i] += usize::from(err[i].abs() <= bound);
            off |= err[i].abs() > bound.max(2.0);
        }
        wrong += usize::from(off && e.converged);
    }
    Scored {
        converged_and_wrong: wrong,
        within: inside.map(|k| k as f64 / n.max(1) as f64),
        yaw_bias_end: acc.bias_err_end_dps[2].abs(),
        acc,
    }
}

fn with_filter(mut est: EstimatorConfig, filter: FilterKind) -> EstimatorConfig {
    est.filter = filter;
    est
}

/// `est` told nothing of the installation: no lever arm, antenna or speed.
fn nothing_described(mut est: EstimatorConfig) -> EstimatorConfig {
    est.lever_arm_m = [0.0; 3];
    est.gnss_antenna_m = None;
    est.speed_mps = None;
    est
}

/// The sweep's long swell (8 s waves, the hull following 70 % of the slope) on `seed`.
fn swell(seed: u64) -> SimConfig {
    let sea = attituded::tools::sweep::seas()
        .into_iter()
        .find(|p| p.label == "swell")
        .and_then(|p| p.sea)
        .expect("the sweep's swell");
    let mut sim = SimConfig {
        seed,
        ..SimConfig::default()
    };
    sea.apply(&mut sim);
    sim
}

/// The magnetic compass: ±3.6° of deviation it does not report (A 1°, B 3°, C −2°),
/// 0.5 s of lag and 1° of noise, sent as HDT; the installation described.
fn magnetic_compass(seed: u64) -> SimConfig {
    SimConfig {
        seed,
        compass_uncompensated_deg: [1.0, 3.0, -2.0],
        compass_lag_s: 0.5,
        compass_noise_deg: 1.0,
        compass_sentence: CompassSentence::Hdt,
        ..SimConfig::default()
    }
}

#[test]
fn a_compass_with_deviation_and_lag_never_makes_the_navigator_converged_and_wrong() {
    for seed in [1, 2] {
        let sim = magnetic_compass(seed);
        let est = matching_estimator(&sim);
        let ins = score(&sim, with_filter(est.clone(), FilterKind::Ins));
        let report = score(&sim, with_filter(est, FilterKind::Report));
        println!(
            "seed {seed}: ins {:?} wrong {} within {:?} yaw bias {:.4}; report {:?} wrong {} within {:?} yaw bias {:.4}",
            ins.acc.att_rms_deg,
            ins.converged_and_wrong,
            ins.within,
            ins.yaw_bias_end,
            report.acc.att_rms_deg,
            report.converged_and_wrong,
            report.within,
            report.yaw_bias_end
        );
        assert_eq!(ins.converged_and_wrong, 0, "seed {seed}");
        for (axis, w) in ins.within.iter().enumerate() {
            assert!(*w >= 0.95, "seed {seed}: axis {axis} within 3σ {w}");
        }
        assert!(
            ins.yaw_bias_end <= 0.005,
            "seed {seed}: yaw bias error {} deg/s",
            ins.yaw_bias_end
        );
        for e in ins.acc.bias_err_end_dps {
            assert!(
                e.abs() <= 0.005,
                "seed {seed}: {:?}",
                ins.acc.bias_err_end_dps
            );
        }
    }
}

#[test]
fn with_nothing_described_the_navigator_beats_the_report_filter_on_the_same_bytes() {
    for seed in [1, 2, 3] {
        let sim = SimConfig {
            seed,
            ..SimConfig::default()
        };
        // Ports only: no lever arm, no speed, no latitude.
        let mut est = matching_estimator(&sim);
        est.lever_arm_m = [0.0; 3];
        est.speed_mps = None;
        est.latitude_deg = None;
        let ins = score(&sim, with_filter(est.clone(), FilterKind::Ins));
        let report = score(&sim, with_filter(est, FilterKind::Report));
        let (a, b) = (ins.acc.att_rms_deg, report.acc.att_rms_deg);
        println!("seed {seed}: ins {a:?} report {b:?}");
        for axis in 0..2 {
            assert!(a[axis] <= 0.15, "seed {seed}: ins {a:?}");
            assert!(a[axis] <= b[axis], "seed {seed}: ins {a:?} report {b:?}");
        }
        assert_eq!(ins.converged_and_wrong, 0, "seed {seed}");
        assert_eq!(
            ins.acc.samples, report.acc.samples,
            "the same samples scored"
        );
    }
}

/// The sweep's long swell (8 s waves, the hull following 70 % of the slope: orbital
/// velocities about 1.4 m/s), described, no GNSS. The sea's pseudo-measurements hold the
/// roll centre on its mean track, so the tilt is taught by where the hull goes and not only
/// by how fast; and they leave the heading to the compass, which the orbit would otherwise
/// pull (before: roll RMS 0.22°, yaw 0.41°, on seed 1).
#[test]
fn in_a_long_swell_without_gnss_the_navigator_keeps_level_and_heading() {
    for seed in [1, 2] {
        let sim = swell(seed);
        let est = matching_estimator(&sim);
        let ins = score(&sim, with_filter(est.clone(), FilterKind::Ins));
        let report = score(&sim, with_filter(est, FilterKind::Report));
        let (a, b) = (ins.acc.att_rms_deg, report.acc.att_rms_deg);
        println!(
            "seed {seed}: ins {a:?} within {:?}, report {b:?}",
            ins.within
        );
        for axis in 0..2 {
            assert!(a[axis] <= 0.16, "seed {seed}: ins {a:?}");
            assert!(
                a[axis] < 0.5 * b[axis],
                "seed {seed}: ins {a:?} report {b:?}"
            );
        }
        assert!(a[2] <= 0.25, "seed {seed}: yaw {a:?}");
        assert!(
            ins.within.iter().all(|w| *w >= 0.95),
            "seed {seed}: {:?}",
            ins.within
        );
        assert_eq!(ins.converged_and_wrong, 0, "seed {seed}");
    }
}

/// With a receiver the status says GNSS aids the navigator, and its velocities are used.
#[test]
fn the_navigator_says_gnss_aids_it_and_uses_the_velocities() {
    let sim = SimConfig {
        seed: 4,
        duration_s: 60.0,
        gnss_rate_hz: 5.0,
        ..SimConfig::default()
    };
    let mut est = matching_estimator(&sim);
    est.filter = FilterKind::Ins;
    let capture = attituded::stream::capture::Capture::from_events(
        attituded::tools::sim::Simulator::new(sim.clone()),
    );
    let settings = attituded::settings::ReplaySettings {
        estimator: est,
        ..attituded::settings::ReplaySettings::for_simulation(&sim)
    };
    let mut pipeline = settings.pipeline();
    for (row, bytes) in capture.chunks() {
        pipeline.push(row.port, bytes, row.t_s, |_| {});
    }
    let e = &pipeline.estimator;
    assert_eq!(e.filter_kind(), FilterKind::Ins);
    assert_eq!(e.aiding(), attituded::estimator::Aiding::Gnss);
    let n = e.navigator_stats().expect("the navigator's counters");
    // 5 Hz for about 58 s after the start, RMC and VTG of an epoch counted once.
    assert!(n.gnss_velocity_updates > 250, "{n:?}");
    assert!(
        n.gnss_velocity_rejected * 20 < n.gnss_velocity_updates,
        "{n:?}"
    );
    assert!(n.sea_updates > 500, "{n:?}");
}

/// A receiver at 5 Hz whose lines are 0.15 s late, on a hull that follows the waves (its
/// orbital velocity in the GNSS velocity), nothing described (no lever arm, antenna, speed
/// or latency): the navigator learns the antenna and the age, and its roll and pitch reach
/// the GNSS-aided figure while its yaw is within 0.2°, and on the two seeds' mean within
/// 0.01° of the report filter's, which takes the compass alone, on the same bytes (one
/// seed's yaw moves by ±0.03° with the compass's noise: 0.117 against 0.097 on seed 1, 0.084
/// against 0.130 on seed 2).
#[test]
fn with_gnss_and_nothing_described_the_navigator_learns_antenna_and_age() {
    let mut yaw = [0.0; 2];
    for seed in [1, 2] {
        let mut sim = attituded::tools::sim::SeaState::Moderate.config();
        sim.seed = seed;
        sim.gnss_rate_hz = 5.0;
        sim.gnss_latency_s = 0.15;
        let est = nothing_described(matching_estimator(&sim));
        let ins = score(&sim, with_filter(est.clone(), FilterKind::Ins));
        let report = score(&sim, with_filter(est, FilterKind::Report));
        let (a, b) = (ins.acc.att_rms_deg, report.acc.att_rms_deg);
        println!(
            "seed {seed}: ins {a:?} within {:?}; report {b:?}",
            ins.within
        );
        for axis in 0..2 {
            assert!(a[axis] <= 0.03, "seed {seed}: ins {a:?}");
        }
        assert!(a[2] <= 0.2, "seed {seed}: yaw, ins {a:?}");
        yaw[0] += a[2] / 2.0;
        yaw[1] += b[2] / 2.0;
        assert_eq!(ins.converged_and_wrong, 0, "seed {seed}");
        for (axis, w) in ins.within.iter().enumerate() {
            assert!(*w >= 0.95, "seed {seed}: axis {axis} within 3σ {w}");
        }
    }
    assert!(
        yaw[0] <= yaw[1] + 0.01,
        "mean yaw RMS, ins {:.3}° report {:.3}°",
        yaw[0],
        yaw[1]
    );
}

/// Roll/pitch RMS and largest |error| (the worse axis, deg) of a run over [from, to) s of IMU
/// time.
fn window_errors(
    run: &attituded::replay::ReplayRun,
    truth: &[attituded::tools::sim::TruthRow],
    from: f64,
    to: f64,
) -> (f64, f64) {
    let (rms, peak) = tilt_window(run, truth, from, to);
    (rms[0].max(rms[1]), peak)
}

/// Roll and pitch RMS over [from, to) s (deg, per axis), and the largest |roll| or |pitch|
/// error there.
fn tilt_window(
    run: &attituded::replay::ReplayRun,
    truth: &[attituded::tools::sim::TruthRow],
    from: f64,
    to: f64,
) -> ([f64; 2], f64) {
    let (mut sum, mut n, mut peak) = ([0.0f64; 2], 0usize, 0.0f64);
    for (e, err) in errors_from(&run.estimates, truth, from) {
        if e.imu_time_s >= to {
            break;
        }
        for axis in 0..2 {
            sum[axis] += err[axis] * err[axis];
            peak = peak.max(err[axis].abs());
        }
        n += 1;
    }
    (sum.map(|s| (s / n.max(1) as f64).sqrt()), peak)
}

/// Over a whole run: samples whose attitude is `converged` with an axis off by more than its
/// 3σ (one count per axis), and the largest such converged error per axis, deg.
fn converged_beyond_3sigma(
    run: &attituded::replay::ReplayRun,
    truth: &[attituded::tools::sim::TruthRow],
) -> (usize, [f64; 3]) {
    let (mut beyond, mut worst) = (0usize, [0.0f64; 3]);
    for (e, err) in errors_from(&run.estimates, truth, 0.0) {
        if e.status == attituded::filter::FilterStatus::Converged {
            for i in 0..3 {
                worst[i] = worst[i].max(err[i].abs());
                beyond += usize::from(err[i].abs() > 3.0 * e.std_deg[i]);
            }
        }
    }
    (beyond, worst)
}

/// The outage: the receiver silent for 60 s (120-180 s), nothing described. Roll and
/// pitch stay within 0.05° through it, every sample (0.026° at worst here), and from 30 s after
/// it they are back within the aided figure of before it (with 0.01° of slack), on a
/// moderate sea and in the long swell.
#[test]
fn through_a_60_s_gnss_outage_the_navigator_stays_level_and_comes_back() {
    for (name, seed) in [("moderate", 1), ("moderate", 2), ("swell", 1)] {
        let mut sim = if name == "swell" {
            swell(seed)
        } else {
            attituded::tools::sim::SeaState::Moderate.config()
        };
        sim.seed = seed;
        sim.gnss_rate_hz = 5.0;
        sim.gnss_latency_s = 0.15;
        sim.faults.gnss_outage = Some((120.0, 60.0));
        let est = nothing_described(matching_estimator(&sim));
        let (run, truth) = replay(&sim, with_filter(est, FilterKind::Ins));
        let (before, _) = window_errors(&run, &truth, 60.0, 120.0);
        let (during, peak) = window_errors(&run, &truth, 120.0, 180.0);
        let (after, _) = window_errors(&run, &truth, 210.0, 300.0);
        println!(
            "{name} {seed}: before {before:.3} during {during:.3} (peak {peak:.3}) after {after:.3}"
        );
        assert!(during <= 0.05, "{name} {seed}: {during:.3}° in the outage");
        assert!(
            peak <= 0.05,
            "{name} {seed}: {peak:.3}° at worst in the outage"
        );
        assert!(
            after <= before + 0.01,
            "{name} {seed}: {after:.3}° after, {before:.3}° before"
        );
    }
}

/// With GNSS and nothing described (not the latitude either), the navigator's yaw is no worse
/// than the report's EKF on the same bytes, through a 60 s outage too: the receiver's velocity
/// does not teach the heading. Before, it pulled the yaw away from the compass's curve, to
/// 0.21° RMS on the receiver's capture and 0.60° across the outage (up to 1.3° off after it),
/// where the report's EKF has 0.17°.
#[test]
fn with_gnss_and_nothing_described_the_navigators_yaw_is_no_worse_than_the_reports() {
    for outage in [None, Some((120.0, 60.0))] {
        let mut sim = SimConfig {
            duration_s: 300.0,
            imu_rate_hz: 200.0,
            seed: 1,
            gnss_rate_hz: 5.0,
            ..SimConfig::default()
        };
        sim.faults.gnss_outage = outage;
        let mut est = nothing_described(matching_estimator(&sim));
        est.latitude_deg = None;
        let report = score(&sim, with_filter(est.clone(), FilterKind::Report));
        let ins = score(&sim, with_filter(est, FilterKind::Ins));
        let (r, n) = (report.acc.att_rms_deg, ins.acc.att_rms_deg);
        println!(
            "outage {outage:?}: report {r:.3?}, navigator {n:.3?}, within 3σ {:.3?}",
            ins.within
        );
        assert_eq!(ins.converged_and_wrong, 0, "{outage:?}");
        assert!(
            n[2] <= r[2],
            "{outage:?}: yaw {:.3}° against the report's {:.3}°",
            n[2],
            r[2]
        );
        assert!(
            n[0].max(n[1]) <= r[0].max(r[1]),
            "{outage:?}: {n:?} against {r:?}"
        );
    }
}

/// The first estimate whose attitude is `converged`, IMU time s (None: never).
fn first_converged_s(estimates: &[attituded::estimator::Estimate]) -> Option<f64> {
    estimates
        .iter()
        .find(|e| e.status == attituded::filter::FilterStatus::Converged)
        .map(|e| e.imu_time_s)
}

/// Started from the state file's bias, right within its σ, the navigator's attitude is
/// converged within 20 s of its start (its σ on probation covers the cold shadow's, so
/// once the shadow is within the status's σ limits) instead of after the half minute and
/// more a cold start takes, keeps the bias, and is at least as level as the cold start
/// over the first two minutes.
#[test]
fn a_right_warm_bias_starts_the_navigator_converged_and_is_kept() {
    for seed in [1, 2] {
        let sim = SimConfig {
            seed,
            duration_s: 120.0,
            ..SimConfig::default()
        };
        let est = with_filter(matching_estimator(&sim), FilterKind::Ins);
        let truth = sim.gyro_bias_dps;
        let belief = BiasBelief {
            bias_dps: [truth[0] + 0.002, truth[1] - 0.002, truth[2] + 0.003],
            std_dps: [0.005; 3],
        };
        let (warm, truth_rows) = replay_from(&sim, est.clone(), Some(belief));
        let (cold, _) = replay_from(&sim, est, None);
        let s = warm.estimator;
        assert_eq!(
            (s.warm_starts, s.warm_start_rejected),
            (1, 0),
            "seed {seed}: {s:?}"
        );
        let (w, c) = (
            first_converged_s(&warm.estimates),
            first_converged_s(&cold.estimates),
        );
        println!("seed {seed}: converged warm {w:?} cold {c:?}");
        let start = warm.estimates.first().map_or(f64::NAN, |e| e.imu_time_s);
        assert!(
            w.is_some_and(|w| w <= start + 20.0),
            "seed {seed}: {w:?} from {start}"
        );
        assert!(
            c.is_some_and(|c| w.is_some_and(|w| c > w + 5.0)),
            "seed {seed}: cold {c:?}, warm {w:?}"
        );
        let rms = |run| tilt_window(run, &truth_rows, 0.0, f64::INFINITY).0;
        let (rw, rc) = (rms(&warm), rms(&cold));
        println!("seed {seed}: roll/pitch RMS from the start warm {rw:?} cold {rc:?}");
        for axis in 0..2 {
            assert!(
                rw[axis] <= rc[axis] * 1.05,
                "seed {seed}: warm {rw:?} cold {rc:?}"
            );
        }
        let e = warm.estimates.last().expect("estimates");
        for axis in 0..3 {
            assert!(
                (e.bias_dps[axis] - truth[axis]).abs() <= 0.005,
                "seed {seed}: {:?} vs {truth:?}",
                e.bias_dps
            );
        }
    }
}

/// A state file whose bias is 0.2 deg/s wrong on one axis, with a small σ (an edited file, a
/// gyro changed): the attitude it spoils is never published with a σ that vouches for it
/// (the σ on probation covers the cold shadow's attitude and σ), nor the bias (its σ
/// covers the shadow's bias and σ), the shadow turns the bias down, on roll and on yaw
/// alike, and from then on the filter is the one a cold start gives. Both filters: before
/// the σ covered the disagreement, the report filter's roll was up to 2.7° off and beyond
/// its 3σ for 28 s, and the navigator's 2.0° off with σ 0.3°; before the bias σ covered
/// the shadow, `gyro_bias` was `converged` 0.2 deg/s off until the rejection.
#[test]
fn a_wrong_warm_bias_is_never_vouched_for_and_is_turned_down() {
    for (filter, axis, seed) in [
        (FilterKind::Ins, 0usize, 1u64),
        (FilterKind::Ins, 2, 2),
        (FilterKind::Report, 0, 3),
        (FilterKind::Report, 2, 4),
    ] {
        let sim = SimConfig {
            seed,
            duration_s: 180.0,
            ..SimConfig::default()
        };
        let est = with_filter(matching_estimator(&sim), filter);
        let truth = sim.gyro_bias_dps;
        let mut bias_dps = truth;
        bias_dps[axis] += 0.2;
        let belief = BiasBelief {
            bias_dps,
            std_dps: [0.003; 3],
        };
        let (run, truth_rows) = replay_from(&sim, est, Some(belief));
        let s = run.estimator;
        assert_eq!(
            (s.warm_starts, s.warm_start_rejected),
            (1, 1),
            "{filter:?} axis {axis}: {s:?}"
        );
        // Converged samples off by more than 3σ: the σ published while on probation covers
        // the shadow's disagreement, so not one, from the first frame.
        let (beyond, worst) = converged_beyond_3sigma(&run, &truth_rows);
        let late = tilt_window(&run, &truth_rows, 60.0, f64::INFINITY).0;
        println!(
            "{filter:?} axis {axis}: worst converged error {worst:?}, {beyond} beyond 3σ; RMS from 60 s {late:?}"
        );
        assert_eq!(beyond, 0, "{filter:?} axis {axis}");
        // Nor is the bias `converged` while beyond its 3σ (and 0.01 deg/s).
        let bias_wrong = run
            .estimates
            .iter()
            .filter(|e| {
                e.converged
                    && (0..3).any(|i| {
                        (e.bias_dps[i] - truth[i]).abs() > (3.0 * e.bias_std_dps[i]).max(0.01)
                    })
            })
            .count();
        assert_eq!(bias_wrong, 0, "{filter:?} axis {axis}");
        assert!(
            late.iter().all(|v| *v <= 0.1),
            "{filter:?} axis {axis}: {late:?}"
        );
        let e = run.estimates.last().expect("estimates");
        for i in 0..3 {
            assert!(
                (e.bias_dps[i] - truth[i]).abs() <= 0.01,
                "{filter:?} axis {axis}: {:?} vs {truth:?}",
                e.bias_dps
            );
        }
    }
}

/// The magnetic compass on `seed` through the navigator, started from `curve` where
/// given (as the state file's, or as the configured `deviation_seed` when `as_seed`): the
/// run, the truth and the curve the navigator knows at the end.
fn replay_deviation(
    seed: u64,
    curve: Option<attituded::estimator::deviation::DeviationCurve>,
    as_seed: bool,
) -> (
    attituded::replay::ReplayRun,
    Vec<attituded::tools::sim::TruthRow>,
    Option<attituded::estimator::deviation::DeviationCurve>,
) {
    let sim = magnetic_compass(seed);
    let mut est = with_filter(matching_estimator(&sim), FilterKind::Ins);
    if as_seed {
        est.deviation_seed = curve;
    }
    let (run, truth, est) = replay_prepared(&sim, est, |e| {
        if let (Some(c), false) = (curve, as_seed) {
            e.warm_start_deviation(c);
        }
    });
    (run, truth, est.deviation())
}

/// The largest |yaw error| over [from, to) s, deg.
fn yaw_worst(
    run: &attituded::replay::ReplayRun,
    truth: &[attituded::tools::sim::TruthRow],
    from: f64,
    to: f64,
) -> f64 {
    errors_from(&run.estimates, truth, from)
        .filter(|(e, _)| e.imu_time_s < to)
        .map(|(_, err)| err[2].abs())
        .fold(0.0, f64::max)
}

/// The navigator's compass deviation and lag go to the state file and come back: learnt on
/// one run (B 3°, C −2°, lag 0.5 s), they start the next, whose yaw then stays right through
/// its first turn instead of swinging with the curve it has not learnt yet; the configured
/// `deviation_seed` does the same (the navigator ignored it before).
#[test]
fn the_navigator_starts_from_a_learnt_deviation_or_the_configured_seed() {
    let (_, _, learnt) = replay_deviation(1, None, false);
    let curve = learnt.expect("a curve after 300 s with turns");
    println!("learnt {curve:?}");
    assert!((curve.b_deg - 3.0).abs() < 0.5, "{curve:?}");
    assert!((curve.c_deg + 2.0).abs() < 0.5, "{curve:?}");
    assert!((curve.lag_s - 0.5).abs() < 0.1, "{curve:?}");
    let (cold, truth, _) = replay_deviation(2, None, false);
    let (warm, _, again) = replay_deviation(2, Some(curve), false);
    let (seeded, _, _) = replay_deviation(2, Some(curve), true);
    // The first turn (about 65-90 s, 30° to 210°): the curve and the lag it has not learnt
    // turn a cold start's yaw away; A (about 1°, not observable without GNSS) stays in both.
    let (c, w, s) = (
        yaw_worst(&cold, &truth, 60.0, 100.0),
        yaw_worst(&warm, &truth, 60.0, 100.0),
        yaw_worst(&seeded, &truth, 60.0, 100.0),
    );
    println!(
        "worst yaw error in the first turn: cold {c:.3}, warm {w:.3}, seeded {s:.3}; again {again:?}"
    );
    assert!(w < 0.6 * c, "warm {w} cold {c}");
    assert_eq!(w, s, "the seed is the warm curve's path");
    assert!(again.is_some());
    assert_eq!(warm.estimator.warm_starts, 0, "no bias was handed in");
}

/// A sea whose accelerometer has a bias worth learning (6, −4, 3 mg: about the navigator's
/// prior σ, 0.05 m/s²).
fn biased_accelerometer(seed: u64) -> SimConfig {
    SimConfig {
        seed,
        accel_bias_mg: [6.0, -4.0, 3.0],
        ..SimConfig::default()
    }
}

/// The navigator on `sim` started from `gyro` and `accel` beliefs where given: the run, the
/// truth and the accelerometer bias it knows at the end.
fn replay_accel(
    sim: &SimConfig,
    gyro: Option<BiasBelief>,
    accel: Option<attituded::estimator::bias_memory::AccelBelief>,
) -> (
    attituded::replay::ReplayRun,
    Vec<attituded::tools::sim::TruthRow>,
    Option<attituded::estimator::bias_memory::AccelBelief>,
) {
    let est = with_filter(matching_estimator(sim), FilterKind::Ins);
    let (run, truth, est) = replay_prepared(sim, est, |e| {
        if let Some(b) = gyro {
            e.warm_start(b);
        }
        if let Some(a) = accel {
            e.warm_start_accel(a);
        }
    });
    (run, truth, est.accel_belief())
}

/// The navigator's accelerometer bias goes to the state file and comes back: learnt on one
/// run, it starts the next, whose tilt over its first minute is then better than with the
/// gyro bias alone; a wrong one (0.1 m/s², about 0.6° of tilt, with a small σ) is checked by
/// the probation's cold shadow like a wrong gyro bias: never published with a σ that vouches
/// for it, and turned down.
#[test]
fn the_navigator_starts_from_a_learnt_accelerometer_bias_and_checks_it() {
    let sim = biased_accelerometer(1);
    let truth_mps2 = sim.accel_bias_mg.map(|v| v * 9.80665e-3);
    let (first, _, learnt) = replay_accel(&sim, None, None);
    let accel = learnt.expect("an accelerometer bias after 300 s");
    println!("learnt {accel:?}, truth {truth_mps2:?}");
    for k in 0..3 {
        assert!(
            (accel.bias_mps2[k] - truth_mps2[k]).abs() <= 3.0 * accel.std_mps2[k],
            "axis {k}: {accel:?} vs {truth_mps2:?}"
        );
    }
    let last = first.estimates.last().expect("estimates");
    let gyro = BiasBelief {
        bias_dps: last.bias_dps,
        std_dps: last.bias_std_dps,
    };
    let next = biased_accelerometer(2);
    let (gyro_only, truth, _) = replay_accel(&next, Some(gyro), None);
    let (both, _, _) = replay_accel(&next, Some(gyro), Some(accel));
    let (g, b) = (
        tilt_window(&gyro_only, &truth, 0.0, 60.0).0,
        tilt_window(&both, &truth, 0.0, 60.0).0,
    );
    println!(
        "roll/pitch RMS over the first minute: gyro bias only {g:?}, with the accelerometer's {b:?}"
    );
    assert_eq!(
        both.estimator.warm_start_rejected, 0,
        "{:?}",
        both.estimator
    );
    assert!(b[0] + b[1] < g[0] + g[1], "{b:?} vs {g:?}");

    let mut wrong = accel;
    wrong.bias_mps2[0] += 0.1;
    wrong.std_mps2 = [0.002; 3];
    let (run, truth, _) = replay_accel(&next, Some(gyro), Some(wrong));
    let (beyond, _) = converged_beyond_3sigma(&run, &truth);
    println!(
        "wrong accelerometer bias: {:?}, {beyond} beyond 3σ",
        run.estimator
    );
    assert_eq!(run.estimator.warm_start_rejected, 1);
    assert_eq!(beyond, 0);
}
