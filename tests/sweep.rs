//! The sea-state sweep on its short grid (harbour, the source report's sea, moderate, rough; told
//! the installation or not; FOG and MEMS): one row per grid point, finite figures, and the
//! estimator's targets on every trial: no re-initialisation, the bias within 0.05 deg/s at
//! the end, 95 % of samples within 3σ, `converged` never with the bias off target, and σ never
//! more than 2× optimistic (RMS error / σ ≤ 2 on every axis).

use attituded::tools::sweep;

#[test]
fn short_sweep_gives_a_finite_row_per_grid_point() {
    let trials = sweep::short_grid(1, 300.0);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(2));
    let results = sweep::run_all(&trials, threads);
    println!("{}", sweep::markdown(&results));
    println!("{}", sweep::summary(&results));
    assert_eq!(results.len(), trials.len());
    let table = sweep::markdown(&results);
    assert_eq!(table.lines().count(), trials.len() + 2);
    for (r, t) in results.iter().zip(&trials) {
        assert_eq!(&r.trial, t, "results come back in grid order");
        let a = &r.accuracy;
        assert!(a.samples > 0, "{t:?}: no samples scored");
        let figures = a
            .bias_err_end_dps
            .iter()
            .chain(&a.att_rms_deg)
            .chain(&a.bias_rms_dps)
            .chain(&a.att_err_over_sigma)
            .chain(&a.bias_err_over_sigma)
            .chain([&a.att_within_3sigma, &a.bias_within_3sigma]);
        for v in figures {
            assert!(v.is_finite(), "{t:?}: {a:?}");
        }
        assert_eq!(r.pass, sweep::judge(r.reinitializations, a).is_empty());
        assert!(r.pass, "{t:?}: {:?}", r.failures);
        assert_eq!(a.converged_over_target, 0, "{t:?}: converged off target");
        for ratio in a.att_err_over_sigma.iter().chain(&a.bias_err_over_sigma) {
            assert!(*ratio <= 2.0, "{t:?}: σ optimistic: {a:?}");
        }
    }
    let json = sweep::json(&results);
    assert_eq!(json["trials"], trials.len());
    // One class row per installation × gyro (told or not, FOG or MEMS), each over its 4 seas.
    let classes = sweep::class_table(&results);
    println!("{classes}");
    assert_eq!(classes.lines().count(), 2 + 4, "{classes}");
    assert!(
        classes.lines().skip(2).all(|l| l.contains("| 4 |")),
        "{classes}"
    );
}

/// The inertial navigator on the short grid with a GNSS receiver class too: every trial passes
/// the sweep's rules, σ is honest per axis (RMS error / mean σ within 1.5 for attitude and
/// bias), and roll and pitch meet the navigator's targets (docs/model.md §16.6): with a FOG
/// 0.03° where the installation is described or a receiver aids, 0.05° with a MEMS gyro and
/// a receiver, and with nothing at all 0.15° and no worse than the report's EKF on the same
/// bytes.
#[test]
fn the_navigator_passes_the_short_grid_and_meets_its_targets() {
    let trials = sweep::grid_of(&sweep::short_seas(), &sweep::AIDING_INSTALLATIONS, 1, 300.0);
    let (report, ins) = report_and_navigator(trials);
    for (r, e) in ins.iter().zip(&report) {
        let (t, a) = (&r.trial, &r.accuracy);
        assert!(r.pass, "{t:?}: {:?}", r.failures);
        assert_eq!(a.converged_over_target, 0, "{t:?}");
        for ratio in a.att_err_over_sigma.iter().chain(&a.bias_err_over_sigma) {
            assert!(*ratio <= 1.5, "{t:?}: σ optimistic: {a:?}");
        }
        let fog = t.gyro == attituded::tools::sim::GyroClass::Fog;
        let target = match (t.told || t.gnss, fog) {
            (true, true) => Some(0.03),
            (_, false) if t.gnss => Some(0.05),
            (false, _) => Some(0.15),
            _ => None,
        };
        for axis in 0..2 {
            let (got, theirs) = (a.att_rms_deg[axis], e.accuracy.att_rms_deg[axis]);
            if let Some(max) = target {
                assert!(got <= max, "{t:?}: navigator {:?}", a.att_rms_deg);
            }
            if !t.told && !t.gnss {
                assert!(got <= theirs, "{t:?}: navigator {got}, report {theirs}");
            }
        }
    }
}

/// The warm-start trials (`attituded sweep --gnss --warm-file 0.2,0.03`) on every sea, the
/// three installations and the FOG, with both filters: a state file right, or 0.2 or
/// 0.03 deg/s off on each axis in turn, all with the σ 0.003 deg/s a real file carries.
/// What a warm start must never do, it does not: no attitude `converged` beyond its 3σ
/// while the file is on probation (with the navigator, files right or 0.03 deg/s off: no
/// more often than the navigator's own cold start once converged, whose σ is too small on
/// rougher seas), no bias `converged` beyond its 3σ on probation, and every file 0.2 deg/s
/// off turned down. What it costs is bounded: the right file's attitude is
/// `converged` sooner than the cold start's, and the bias of a file 0.2 deg/s off is within
/// 0.05 deg/s for good by 45 s (report) or 30 s (navigator).
#[test]
fn warm_files_on_the_sweep_are_never_vouched_for_when_wrong() {
    use attituded::estimator::FilterKind;
    use attituded::tools::sim::GyroClass;
    use attituded::tools::warm_sweep::{self, File, WarmRun};
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(2));
    for (filter, within_max_s) in [(FilterKind::Report, 45.0), (FilterKind::Ins, 30.0)] {
        let mut trials = sweep::grid_of(&sweep::seas(), &sweep::AIDING_INSTALLATIONS, 1, 120.0);
        trials.retain(|t| t.gyro == GyroClass::Fog);
        for t in &mut trials {
            t.filter = filter;
        }
        let results = warm_sweep::run_all(&trials, &[0.2, 0.03], threads);
        println!("{filter:?}\n{}", warm_sweep::summary(&results));
        let cold: Vec<&WarmRun> = results.iter().map(|r| &r.cold).collect();
        let share = |runs: &[&WarmRun], wrong: fn(&WarmRun) -> usize, of: fn(&WarmRun) -> usize| {
            runs.iter().map(|r| wrong(r)).sum::<usize>() as f64
                / runs.iter().map(|r| of(r)).sum::<usize>().max(1) as f64
        };
        let cold_share = share(&cold, |r| r.wrong, |r| r.converged);
        let small = |f: &File| !matches!(f, File::Off { error_dps, .. } if *error_dps >= 0.2);
        let right: Vec<&WarmRun> = results
            .iter()
            .flat_map(|r| &r.runs)
            .filter(|r| small(&r.file))
            .collect();
        let right_share = share(
            &right,
            |r| r.wrong_on_probation,
            |r| r.converged_on_probation,
        );
        println!(
            "{filter:?}: right and 0.03 files beyond 3σ on probation {right_share:.4}, cold {cold_share:.4}"
        );
        assert!(right_share <= cold_share, "{filter:?}");
        let mut right_turned_down = 0;
        for r in &results {
            let t = &r.trial;
            for run in &r.runs {
                assert_eq!(run.bias_wrong_on_probation, 0, "{t:?} {run:?}");
                if filter == FilterKind::Report || !small(&run.file) {
                    assert_eq!(run.wrong_on_probation, 0, "{t:?} {run:?}");
                }
                match run.file {
                    File::Right if run.rejected_s.is_some() => right_turned_down += 1,
                    File::Right => {
                        let (w, c) = (run.attitude_converged_s, r.cold.attitude_converged_s);
                        assert!(
                            w.is_some_and(|w| c.is_none_or(|c| w < c)),
                            "{t:?}: converged warm {w:?}, cold {c:?}"
                        );
                    }
                    File::Off { error_dps, .. } if error_dps >= 0.2 => {
                        assert!(run.rejected_s.is_some(), "{t:?} {run:?}");
                        assert!(
                            run.within_s.is_some_and(|s| s <= within_max_s),
                            "{t:?} {run:?}"
                        );
                    }
                    File::Off { .. } => {}
                }
            }
        }
        // A right file turned down is a cold start: safe, only slower. The report's filter
        // does it in the long swell without GNSS, where its cold shadow misjudges the bias.
        let allowed = if filter == FilterKind::Report {
            trials.len() / 10
        } else {
            0
        };
        assert!(
            right_turned_down <= allowed,
            "{filter:?}: {right_turned_down} right files turned down"
        );
    }
}

/// A boat that slows and sprints (±1 m/s over 2 min) without GNSS, on the short grid's seas,
/// described and not, FOG and MEMS: the navigator meets every pass rule (within 3σ on at
/// least 95 % of the samples), never says `converged` while off by more than max(3σ, 2°),
/// and is no worse than the report's EKF on the same bytes. Before, it measured the
/// configured speed again at every sea update, held the speed state there and took the surge
/// for tilt: every trial failed, within 3σ on as little as 17 % of the samples, 0.45° of
/// roll/pitch described against the report's 0.33°. Then, with the speed a random walk of
/// 0.1 m/s/√s and no surge state, the MEMS trials failed the 3σ rule on the bias (the calm
/// sea, described, first): the slow surge went partly into the pitch bias.
#[test]
fn a_boat_that_changes_speed_keeps_the_navigator_honest_without_gnss() {
    let mut trials = sweep::grid_of(&sweep::short_seas(), &sweep::INSTALLATIONS, 1, 300.0);
    for t in &mut trials {
        t.boat.speed_variation = Some((1.0, 120.0));
    }
    let (report, ins) = report_and_navigator(trials);
    for (r, e) in ins.iter().zip(&report) {
        let (t, a) = (&r.trial, &r.accuracy);
        assert!(r.pass, "{t:?}: {:?}: {a:?}", r.failures);
        assert_eq!(a.converged_over_target, 0, "{t:?}");
        for axis in 0..2 {
            let (got, theirs) = (a.att_rms_deg[axis], e.accuracy.att_rms_deg[axis]);
            assert!(got <= theirs, "{t:?}: navigator {got}, report {theirs}");
        }
    }
}

/// `trials` run with the report's EKF, then as they are but through the navigator (its table
/// printed): the same bytes through both filters, results in grid order.
fn report_and_navigator(
    mut trials: Vec<sweep::Trial>,
) -> (Vec<sweep::TrialResult>, Vec<sweep::TrialResult>) {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(2));
    let report = sweep::run_all(&trials, threads);
    for t in &mut trials {
        t.filter = attituded::estimator::FilterKind::Ins;
    }
    let ins = sweep::run_all(&trials, threads);
    println!("{}", sweep::markdown(&ins));
    (report, ins)
}

/// The rough sea (roll ±40 deg/s over 1.5 s, heave 3 m/s²), seed 2, nothing described, FOG
/// and MEMS: the navigator meets every pass rule. Its sea pseudo-measurements' wave motion
/// was taken as correlated over half the period the innovations show, at least 1 s; on this
/// sea that over-trusted them, and the FOG's bias was within 3σ on 81 % of the samples, the
/// MEMS attitude on 89 %. The floor is now 3 s.
#[test]
fn the_rough_sea_with_nothing_described_keeps_the_navigator_honest() {
    let rough: Vec<_> = sweep::seas()
        .into_iter()
        .filter(|p| p.label == "rough")
        .collect();
    let trials: Vec<_> = sweep::grid_of(&rough, &[(false, false)], 2, 300.0)
        .into_iter()
        .filter(|t| t.seed == 2)
        .map(|mut t| {
            t.filter = attituded::estimator::FilterKind::Ins;
            t
        })
        .collect();
    assert_eq!(trials.len(), 2);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(2));
    for r in sweep::run_all(&trials, threads) {
        let (t, a) = (&r.trial, &r.accuracy);
        assert!(r.pass, "{t:?}: {:?}: {a:?}", r.failures);
        assert_eq!(a.converged_over_target, 0, "{t:?}");
    }
}
