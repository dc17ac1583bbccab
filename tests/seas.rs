//! Seas beyond the report's: the estimator must hold its bias on a rough beam sea.

use attituded::protocol::kvh::ImuFormat;
use attituded::sim::SimConfig;
use attituded::sim::stats::motion_stats;

use crate::common::{matching_estimator, simulate_and_replay};

/// A beam sea for a small boat: mean roll rate ≈ 30 deg/s, roll peaks near ±40° at a 3 s
/// peak period, pitch near ±18° at 2.5 s, 2 m/s² RMS heave (the reproduction).
pub fn rough_beam_sea(seed: u64, imu_rate_hz: f64) -> SimConfig {
    SimConfig {
        seed,
        imu_rate_hz,
        // Format C (delta-angle capable) is the lower-rate configuration of the unit.
        imu_format: if imu_rate_hz < 1000.0 {
            ImuFormat::C
        } else {
            ImuFormat::A
        },
        roll_rate_rms_dps: 37.5,
        roll_period_s: (2.5, 3.5),
        pitch_rate_rms_dps: 20.0,
        pitch_period_s: (2.0, 3.0),
        heave_accel_rms_mps2: 2.0,
        ..SimConfig::default()
    }
}

/// At 100-200 Hz the covariance propagation lost positive definiteness on this sea (a
/// numerical re-initialisation every minute or so, the bias thrown away); at 1 kHz it held
/// with a small margin.
#[test]
fn rough_beam_sea_keeps_the_filter_and_its_bias() {
    for (seed, rate) in [(1, 100.0), (2, 200.0), (3, 1000.0)] {
        let sim = rough_beam_sea(seed, rate);
        let stats = motion_stats(
            attituded::sim::Simulator::new(sim.clone()).motion(),
            sim.duration_s,
            200.0,
        );
        println!("seed {seed}: {stats:?}");
        let (run, acc) = simulate_and_replay(&sim, matching_estimator(&sim));
        println!("seed {seed} at {rate} Hz: {:?}\n{acc:?}", run.estimator);
        assert_eq!(
            run.estimator.reinitializations, 0,
            "seed {seed} at {rate} Hz"
        );
        let at300 = acc.bias_err_dps["300"];
        assert!(
            at300.iter().all(|e| e.abs() <= 0.05),
            "seed {seed}: {acc:?}"
        );
    }
}
