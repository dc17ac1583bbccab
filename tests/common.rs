//! Helpers shared by the integration tests: simulate in memory, replay, compare with truth.

use attituded::capture::Capture;
use attituded::estimator::EstimatorConfig;
use attituded::pipeline::Pipeline;
use attituded::protocol::compass::CompassCorrection;
use attituded::replay::{self, Accuracy, ReplayRun};
use attituded::sim::{SimConfig, Simulator};

/// The estimator settings a boat with the simulated installation would have.
pub fn matching_estimator(sim: &SimConfig) -> EstimatorConfig {
    EstimatorConfig {
        imu_rate_hz: sim.imu_rate_hz,
        latitude_deg: sim.latitude_deg,
        lever_arm_m: sim.lever_arm_m,
        mount_rpy_deg: sim.mount_rpy_deg,
        speed_mps: Some(sim.speed_mps),
        compass_latency_s: sim.compass_lag_s,
        ..EstimatorConfig::default()
    }
}

/// Simulates `sim`, replays it with `est`, and scores it.
pub fn simulate_and_replay(sim: &SimConfig, est: EstimatorConfig) -> (ReplayRun, Accuracy) {
    let capture = Capture::from_events(Simulator::new(sim.clone()));
    let pipeline = Pipeline::new(sim.imu_format, CompassCorrection::default(), est);
    let run = replay::run(&capture, pipeline, 100.0);
    let acc = replay::accuracy(&run.estimates, &capture.truth);
    (run, acc)
}
