//! Seas beyond the source report's (docs/source-report.md §3.7): the estimator must hold its bias on a rough beam sea.

use attituded::protocol::kvh::ImuFormat;
use attituded::tools::sim::SimConfig;
use attituded::tools::sim::stats::motion_stats;

use crate::common::{matching_estimator, simulate_and_replay};

/// A beam sea for a small boat: mean roll rate ≈ 30 deg/s, roll peaks near ±40° at a 3 s
/// peak period, pitch near ±18° at 2.5 s, 2 m/s² RMS heave (the sea on which the filter once
/// re-initialised).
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
            attituded::tools::sim::Simulator::new(sim.clone()).motion(),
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

/// One hour on a moderate sea with a hull following 40 % of the wave slope: no
/// re-initialisation, the bias σ never below its floor, and the normalised estimation error
/// squared (6 states, from the published σ) over each minute below the χ²(6) 99.9 % bound
/// scaled for a one-minute mean of correlated samples.
#[test]
fn an_hour_at_sea_keeps_the_filter_and_an_honest_sigma() {
    use attituded::pipeline::Pipeline;
    use attituded::replay;
    use attituded::settings::ReplaySettings;
    use attituded::stream::capture::Capture;
    use attituded::tools::sim::{SeaState, Simulator};

    let sim = SimConfig {
        duration_s: 3600.0,
        seed: 11,
        ..SeaState::Moderate.config()
    };
    let settings = ReplaySettings::for_simulation(&sim);
    let floor = settings.estimator.noise.bias_std_floor_dps;
    let capture = Capture::from_events(Simulator::new(sim.clone()));
    let pipeline = Pipeline::new(
        settings.imu_format,
        settings.compass_correction(),
        settings.estimator,
    );
    let run = replay::run(&capture, pipeline, 10.0);
    assert_eq!(run.estimator.reinitializations, 0, "{:?}", run.estimator);
    let acc = replay::accuracy(&run.estimates, &capture.truth);
    println!("{acc:?}");
    assert!(
        acc.bias_err_end_dps.iter().all(|e| e.abs() <= 0.05),
        "{acc:?}"
    );

    let mut window = (0.0, 0usize, 0.0);
    let mut worst: f64 = 0.0;
    let mut ti = 0;
    for e in run.estimates.iter().filter(|e| e.imu_time_s >= 60.0) {
        assert!(
            e.bias_std_dps.iter().all(|s| *s >= floor * (1.0 - 1e-9)),
            "σ below the floor at {}: {:?}",
            e.imu_time_s,
            e.bias_std_dps
        );
        while ti + 1 < capture.truth.len() && capture.truth[ti + 1].t_s <= e.imu_time_s + 1e-6 {
            ti += 1;
        }
        let t = &capture.truth[ti];
        if (t.t_s - e.imu_time_s).abs() > 1e-3 {
            continue;
        }
        let err = [
            e.roll_deg - t.roll_deg,
            e.pitch_deg - t.pitch_deg,
            (e.yaw_deg - t.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
        ];
        let mut nees = 0.0;
        for (i, err_i) in err.iter().enumerate() {
            nees += (err_i / e.std_deg[i]).powi(2);
            nees += ((e.bias_dps[i] - t.bias_dps[i]) / e.bias_std_dps[i]).powi(2);
        }
        if e.imu_time_s >= window.0 + 60.0 {
            if window.1 > 0 {
                worst = worst.max(window.2 / window.1 as f64);
            }
            window = (e.imu_time_s, 0, 0.0);
        }
        window.1 += 1;
        window.2 += nees;
    }
    // A one-minute mean of a χ²(6) variable: 6 on average; samples 0.1 s apart are far from
    // independent (errors correlate over tens of seconds), so the bound is the single-sample
    // 99.9 % point, 22.5.
    println!("worst one-minute mean NEES {worst:.2} (6 expected, 22.5 bound)");
    assert!(worst <= 22.5, "worst one-minute mean NEES {worst}");
}
