//! Damaged input: garbage bursts, corrupted and lost IMU frames, an IMU outage longer than the
//! sequence counter's period, and a silent compass. Each is counted, and the estimate is not
//! harmed beyond what the missing data explains.

use attituded::estimator::FilterKind;
use attituded::filter::FilterStatus;
use attituded::tools::sim::{Faults, SimConfig};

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

/// Absurd but well-formed gyro readings (valid CRC, sequence and status) of several sizes and
/// lengths, up to 1 s, on each axis, during a turn: after each, every published sample is
/// within its own 3σ on roll, pitch and yaw, or its status says it is not to be trusted
/// (`degraded`); the attitude is back and the biases stay on target, and the rejections are
/// counted.
#[test]
fn absurd_gyro_frames_never_leave_a_trusted_wrong_attitude() {
    absurd_gyro_frames(FilterKind::Report);
}

/// The same frames through the inertial navigator.
#[test]
fn absurd_gyro_frames_never_leave_the_navigator_trusted_and_wrong() {
    absurd_gyro_frames(FilterKind::Ins);
}

/// The spike is at 75 s: from this IMU time on, the attitude must be back, s.
const AFTER_SPIKE_S: f64 = 90.0;
/// The same for a filter that started again after the fault (its 2 s tilt window, then a
/// carried bias to check), s.
const AFTER_RESTART_S: f64 = 120.0;
/// How far off any axis may be from then on, deg (the test's sea, no fault: about
/// 0.2-0.6 deg at worst).
const AFTER_SPIKE_MAX_ERR_DEG: f64 = 1.0;

fn absurd_gyro_frames(filter: FilterKind) {
    use attituded::tools::sim::GyroSpike;
    let mut cases = Vec::new();
    for rate in [1e38f32, 100.0, 5.0, -2.0, 1.0] {
        for frames in [1u32, 10, 100, 300, 1000] {
            for axis in [0usize, 1, 2] {
                cases.push((rate, frames, axis));
            }
        }
    }
    let results = crate::common::on_two_threads(&cases, |&(rate, frames, axis)| {
        // 75 s is inside the first turn (60-90 s): yaw is moving.
        let sim = SimConfig {
            seed: 3,
            duration_s: 150.0,
            faults: Faults {
                gyro_spike: Some(GyroSpike {
                    start_s: 75.0,
                    frames,
                    axis,
                    rate_rps: rate,
                }),
                ..Faults::default()
            },
            ..SimConfig::default()
        };
        let (capture, run, acc) = replayed(&sim, filter);
        let trusted_wrong = crate::common::trusted_wrong(&run.estimates, &capture.truth, 74.9);
        // 15 s after the spike the attitude is back (the aiding's work),
        // 45 s after it if the filter started again.
        let from = if run.estimator.reinitializations > 0 {
            AFTER_RESTART_S
        } else {
            AFTER_SPIKE_S
        };
        let after = crate::common::errors_from(&run.estimates, &capture.truth, from)
            .map(|(_, err)| err[0].abs().max(err[1].abs()).max(err[2].abs()))
            .fold(0.0f64, f64::max);
        (
            (rate, frames, axis),
            run.estimator,
            acc,
            trusted_wrong,
            (from, after),
        )
    });
    let mut failures = Vec::new();
    for ((rate, frames, axis), stats, acc, wrong, (from, after)) in &results {
        let rejected = stats.gyro_out_of_range + stats.gyro_step_rejected;
        println!(
            "{filter:?}: spike {rate} rad/s × {frames} on axis {axis}: {} out of range, {} steps held, {} accepted, {} compass and {} accel contradictions, {} reinit; end bias error {:?}; trusted but outside 3σ: {}; worst error from {from} s {after:.3} deg",
            stats.gyro_out_of_range,
            stats.gyro_step_rejected,
            stats.gyro_step_accepted,
            stats.compass_contradictions,
            stats.accel_contradictions,
            stats.reinitializations,
            acc.bias_err_end_dps,
            wrong.len()
        );
        if let Some(first) = wrong.first() {
            failures.push(format!(
                "{rate}×{frames} axis {axis}: {} samples, first {first:?}",
                wrong.len()
            ));
        }
        if rate.abs() > 8.6 && rejected < u64::from(*frames) {
            failures.push(format!(
                "{rate}×{frames} axis {axis}: only {rejected} rejected"
            ));
        }
        if acc.bias_err_end_dps.iter().any(|e| e.abs() > 0.05) {
            failures.push(format!(
                "{rate}×{frames} axis {axis}: bias {:?}",
                acc.bias_err_end_dps
            ));
        }
        if *after > AFTER_SPIKE_MAX_ERR_DEG {
            failures.push(format!(
                "{rate}×{frames} axis {axis}: {after:.3} deg off from {from} s"
            ));
        }
        // A filter may start again once a fault has tilted it too far (a restart the status
        // shows), never from a numerical fault.
        if stats.numerical_reinitializations > 0 {
            failures.push(format!(
                "{rate}×{frames} axis {axis}: {} numerical re-initialisations",
                stats.numerical_reinitializations
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Magnetic disturbances: from 150 s the compass reads off with valid sentences (a load
/// switched on beside it, a steel hull alongside), by 4° for 10 s, 8° and −15° for a minute,
/// 8° to the end and 30° for a minute, on the moderate sea and the default trial, FOG and
/// MEMS. The navigator takes each step for a move of the compass's own constant error, not
/// of the yaw its gyro holds: no sample is outside 3σ on any axis unless its status says
/// `degraded`, the yaw stays within 1.5° of the truth (0.3-0.6° but for the 4° step, which
/// the one-second mean sees late: up to 1.1°) and the yaw bias within 0.005 deg/s at the
/// end. (Before, the compass walked the yaw after it: 6.2° off at σ 1.0° `converged`
/// with the 8° minute on the moderate sea, 31° with the 30°, the yaw bias 0.04 deg/s off.)
#[test]
fn a_magnetic_disturbance_leaves_the_navigators_yaw_and_bias_alone() {
    use attituded::tools::sim::{GyroClass, SeaState};
    let mut cases = Vec::new();
    for sea in [SeaState::Moderate, SeaState::Seed] {
        for gyro in [GyroClass::Fog, GyroClass::Mems] {
            for d in [
                (150.0, 10.0, 4.0),
                (150.0, 60.0, 8.0),
                (150.0, 60.0, -15.0),
                (150.0, 150.0, 8.0),
                (150.0, 60.0, 30.0),
            ] {
                cases.push((sea, gyro, d));
            }
        }
    }
    let results = crate::common::on_two_threads(&cases, |&(sea, gyro, d)| {
        (sea, gyro, d, disturbed(sea, gyro, d))
    });
    for (sea, gyro, d, (trusted_wrong, worst_yaw, end_bias, contradictions)) in results {
        let case = format!("{} {} {d:?}", sea.as_str(), gyro.as_str());
        assert!(
            trusted_wrong.is_empty(),
            "{case}: {} samples outside 3σ and not degraded, first {:?}",
            trusted_wrong.len(),
            trusted_wrong.first()
        );
        assert!(worst_yaw < 1.5, "{case}: yaw up to {worst_yaw:.2}° off");
        assert!(
            end_bias.abs() <= 0.005,
            "{case}: yaw bias {end_bias:.4} deg/s off"
        );
        assert!(contradictions > 0, "{case}");
    }
}

type Disturbed = (Vec<(f64, [f64; 3], [f64; 3], FilterStatus)>, f64, f64, u64);

/// One disturbed 300 s trial through the navigator: the samples outside 3σ and not
/// `degraded` from 60 s on, the worst yaw error, deg, the end yaw-bias error, deg/s, and the
/// compass contradictions counted.
fn disturbed(
    sea: attituded::tools::sim::SeaState,
    gyro: attituded::tools::sim::GyroClass,
    d: (f64, f64, f64),
) -> Disturbed {
    let mut sim = sea.config();
    gyro.apply(&mut sim);
    sim.seed = 1;
    sim.duration_s = 300.0;
    sim.faults = Faults {
        compass_disturbance: Some(d),
        ..Faults::default()
    };
    let (capture, run, acc) = replayed(&sim, FilterKind::Ins);
    let worst_yaw = crate::common::errors_from(&run.estimates, &capture.truth, 60.0)
        .map(|(_, err)| err[2].abs())
        .fold(0.0f64, f64::max);
    let trusted_wrong = crate::common::trusted_wrong(&run.estimates, &capture.truth, 60.0);
    let end = acc.bias_err_dps["300"][2];
    (
        trusted_wrong,
        worst_yaw,
        end,
        run.estimator.compass_contradictions,
    )
}

/// `sim`'s capture, replayed through `filter` with the trial's estimator settings and no
/// compass correction, and scored.
fn replayed(
    sim: &SimConfig,
    filter: FilterKind,
) -> (
    attituded::stream::capture::Capture,
    attituded::replay::ReplayRun,
    attituded::replay::Accuracy,
) {
    let capture = attituded::stream::capture::Capture::from_events(
        attituded::tools::sim::Simulator::new(sim.clone()),
    );
    let mut est = matching_estimator(sim);
    est.filter = filter;
    let pipeline = attituded::pipeline::Pipeline::new(
        sim.imu_format,
        attituded::protocol::compass::CompassCorrection::default(),
        est,
    );
    let run = attituded::replay::run(&capture, pipeline, 100.0);
    let acc = attituded::replay::accuracy(&run.estimates, &capture.truth);
    (capture, run, acc)
}
