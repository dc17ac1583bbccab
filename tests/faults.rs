//! Damaged input: garbage bursts, corrupted and lost IMU frames, an IMU outage longer than the
//! sequence counter's period, and a silent compass. Each is counted, and the estimate is not
//! harmed beyond what the missing data explains.

use attituded::filter::FilterStatus;
use attituded::sim::{Faults, SimConfig};

use crate::common::{matching_estimator, simulate_and_replay};

#[test]
fn garbage_corruption_and_loss_are_counted_and_estimate_unharmed() {
    let clean = SimConfig {
        seed: 4,
        duration_s: 180.0,
        ..SimConfig::default()
    };
    let faulty = SimConfig {
        faults: Faults {
            corrupt_prob: 0.002,
            lost_frame_prob: 0.001,
            imu_outage: Some((100.0, 300)),
            garbage_every_s: Some(7.0),
            ..Faults::default()
        },
        ..clean.clone()
    };
    let (clean_run, clean_acc) = simulate_and_replay(&clean, matching_estimator(&clean));
    let (run, acc) = simulate_and_replay(&faulty, matching_estimator(&faulty));
    assert!(run.kvh.crc_errors > 100, "{:?}", run.kvh);
    assert!(run.kvh.garbage_bytes > 0);
    assert!(
        run.compass.malformed + run.compass.checksum_errors > 0,
        "{:?}",
        run.compass
    );
    // The 300-frame outage must be seen as 300 frames, not 300 mod 128 = 44.
    assert!(
        run.estimator.frames_lost >= 300 + 100,
        "{:?}",
        run.estimator
    );
    assert!(run.estimator.seq_gaps > 100);
    // IMU time stays right: the last sample is at the same time as in the clean run.
    let (a, b) = (
        run.estimates.last().unwrap(),
        clean_run.estimates.last().unwrap(),
    );
    assert!(
        (a.imu_time_s - b.imu_time_s).abs() < 0.02,
        "{} vs {}",
        a.imu_time_s,
        b.imu_time_s
    );
    for i in 0..3 {
        let (e, c) = (acc.bias_err_dps["120"][i], clean_acc.bias_err_dps["120"][i]);
        assert!((e - c).abs() < 0.005, "axis {i}: faulty {e} clean {c}");
        assert!(e.abs() <= 0.05);
    }
}

#[test]
fn silent_compass_degrades_then_recovers() {
    let sim = SimConfig {
        seed: 5,
        duration_s: 200.0,
        faults: Faults {
            compass_dropout: Some((60.0, 60.0)),
            ..Faults::default()
        },
        ..SimConfig::default()
    };
    let (run, acc) = simulate_and_replay(&sim, matching_estimator(&sim));
    let status_at = |t: f64| {
        run.estimates
            .iter()
            .find(|e| e.imu_time_s >= t)
            .map(|e| e.status)
            .unwrap()
    };
    assert_eq!(status_at(50.0), FilterStatus::Converged);
    assert_eq!(status_at(70.0), FilterStatus::Degraded);
    assert_eq!(status_at(119.0), FilterStatus::Degraded);
    assert_eq!(status_at(130.0), FilterStatus::Converged);
    // Yaw drifts while the compass is away, but by little: the yaw bias was already learnt.
    let e = acc.bias_err_dps["120"];
    assert!(e.iter().all(|v| v.abs() <= 0.05), "{acc:?}");
}
