//! The default trial (docs/source-report.md §3.7: Table 1 motion, survey track with turns, heave, lever arm, Earth
//! rate at 34.7° N, biases +0.5/−0.7/+0.9 deg/s) for 300 s on several seeds: the bias error
//! at 300 s must meet the source report's 0.05 deg/s target on every axis, attitude must stay within
//! the project's attitude RMS aims (roll/pitch ≤ 0.2°, yaw ≤ 0.5°; docs/accuracy.md §1), and the errors within the filter's own 3σ.

use attituded::tools::sim::SimConfig;

use crate::common::{matching_estimator, simulate_and_replay};

const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

#[test]
fn seed_scenario_meets_bias_target_on_five_seeds() {
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = SEEDS
            .iter()
            .map(|&seed| {
                s.spawn(move || {
                    let sim = SimConfig {
                        seed,
                        ..SimConfig::default()
                    };
                    (seed, simulate_and_replay(&sim, matching_estimator(&sim)).1)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, acc) in &results {
        println!("seed {seed}: {acc:?}");
        let at300 = acc.bias_err_dps.get("300").expect("300 s checkpoint");
        for (axis, e) in ["roll", "pitch", "yaw"].iter().zip(at300) {
            assert!(
                e.abs() <= 0.05,
                "seed {seed} {axis} bias error {e} deg/s at 300 s"
            );
        }
        let reach = acc.reach_s.expect("never within 0.05 deg/s");
        assert!(
            reach <= 60.0,
            "seed {seed}: within 0.05 deg/s only from {reach} s"
        );
        assert!(
            acc.att_rms_deg[0] <= 0.2 && acc.att_rms_deg[1] <= 0.2,
            "seed {seed}: {acc:?}"
        );
        assert!(
            acc.att_rms_deg[2] <= 0.5,
            "seed {seed}: yaw RMS {}",
            acc.att_rms_deg[2]
        );
        assert!(
            acc.att_within_3sigma >= 0.99,
            "seed {seed}: attitude outside 3σ: {acc:?}"
        );
        assert!(
            acc.bias_within_3sigma >= 0.99,
            "seed {seed}: bias outside 3σ: {acc:?}"
        );
    }
}

#[test]
fn format_c_and_delta_angles_give_the_same_accuracy_path() {
    // Format C at 200 Hz: the framer, the clock and the filter at another rate.
    let sim = SimConfig {
        duration_s: 120.0,
        imu_rate_hz: 200.0,
        imu_format: attituded::protocol::kvh::ImuFormat::C,
        seed: 9,
        ..SimConfig::default()
    };
    let (run, acc) = simulate_and_replay(&sim, matching_estimator(&sim));
    assert_eq!(run.frames, 24_001);
    let at120 = acc.bias_err_dps.get("120").expect("120 s checkpoint");
    assert!(at120.iter().all(|e| e.abs() <= 0.05), "{acc:?}");
}

#[test]
fn without_earth_rate_removal_the_bias_absorbs_it() {
    // docs/model.md §5: with no latitude configured, the Earth rate stays in the bias states.
    let sim = SimConfig {
        seed: 2,
        duration_s: 240.0,
        ..SimConfig::default()
    };
    let mut est = matching_estimator(&sim);
    est.latitude_deg = None;
    let (_, without) = simulate_and_replay(&sim, est);
    let (_, with) = simulate_and_replay(&sim, matching_estimator(&sim));
    let norm = |a: &attituded::replay::Accuracy| {
        // At the end of the trial, on a straight leg (120 s follows a turn by 30 s, where
        // the yaw bias still carries the turn's transient).
        let e = a.bias_err_end_dps;
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    };
    // The Earth rate is 0.0042 deg/s; removing it must make the bias error smaller.
    assert!(
        norm(&with) < norm(&without),
        "with {with:?} without {without:?}"
    );
    assert!(norm(&without) > 0.002, "{without:?}");
}
