//! The sea-state sweep on its short grid (harbour, the source report's sea, moderate, rough; told
//! the installation or not; FOG and MEMS): one row per grid point, finite figures, and the
//! estimator's targets on every trial: no re-initialisation, the bias within 0.05 deg/s at
//! the end, 95 % of samples within 3σ, `converged` never with the bias off target, and σ never
//! more than 2× optimistic (RMS error / σ ≤ 2 on every axis).

use attituded::sweep;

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
    let mut trials = sweep::grid_of(&sweep::short_seas(), &sweep::AIDING_INSTALLATIONS, 1, 300.0);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(2));
    let report = sweep::run_all(&trials, threads);
    for t in &mut trials {
        t.filter = attituded::estimator::FilterKind::Ins;
    }
    let ins = sweep::run_all(&trials, threads);
    println!("{}", sweep::markdown(&ins));
    for (r, e) in ins.iter().zip(&report) {
        let (t, a) = (&r.trial, &r.accuracy);
        assert!(r.pass, "{t:?}: {:?}", r.failures);
        assert_eq!(a.converged_over_target, 0, "{t:?}");
        for ratio in a.att_err_over_sigma.iter().chain(&a.bias_err_over_sigma) {
            assert!(*ratio <= 1.5, "{t:?}: σ optimistic: {a:?}");
        }
        let fog = t.gyro == attituded::sim::GyroClass::Fog;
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
