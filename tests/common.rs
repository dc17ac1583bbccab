//! Helpers shared by the integration tests: simulate in memory, replay, compare with truth.

use attituded::estimator::{Estimate, EstimatorConfig};
use attituded::replay::{self, Accuracy, ReplayRun};
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::tools::sim::{SimConfig, Simulator, TruthRow};

/// The estimator settings a boat with the simulated installation would have: the ones
/// `simulate` writes into a capture.
pub fn matching_estimator(sim: &SimConfig) -> EstimatorConfig {
    ReplaySettings::for_simulation(sim).estimator
}

/// Simulates `sim`, replays it with `est` (and the rest of the trial's settings), and scores it.
pub fn simulate_and_replay(sim: &SimConfig, est: EstimatorConfig) -> (ReplayRun, Accuracy) {
    let capture = Capture::from_events(Simulator::new(sim.clone()));
    let settings = ReplaySettings {
        estimator: est,
        ..ReplaySettings::for_simulation(sim)
    };
    let run = replay::run(&capture, settings.pipeline(), 100.0);
    let acc = replay::accuracy(&run.estimates, &capture.truth);
    (run, acc)
}

/// Each estimate from IMU time `from_s` on, with its error against the truth row at or just
/// before it: [roll, pitch, yaw] in degrees, yaw wrapped to (-180, 180].
pub fn errors_from<'a>(
    estimates: &'a [Estimate],
    truth: &'a [TruthRow],
    from_s: f64,
) -> impl Iterator<Item = (&'a Estimate, [f64; 3])> + 'a {
    let mut ti = 0;
    estimates
        .iter()
        .filter(move |e| e.imu_time_s >= from_s)
        .map(move |e| {
            while ti + 1 < truth.len() && truth[ti + 1].t_s <= e.imu_time_s + 1e-6 {
                ti += 1;
            }
            let t = &truth[ti];
            let err = [
                e.roll_deg - t.roll_deg,
                e.pitch_deg - t.pitch_deg,
                (e.yaw_deg - t.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
            ];
            (e, err)
        })
}
