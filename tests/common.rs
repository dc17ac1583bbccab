//! Helpers shared by the integration tests: simulate in memory, replay, compare with truth.

use attituded::estimator::{Estimate, EstimatorConfig};
use attituded::filter::FilterStatus;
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

/// `f` of every case, on two threads (the machine's cores), in the cases' order.
pub fn on_two_threads<T: Sync, R: Send>(cases: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .chunks(cases.len().div_ceil(2).max(1))
            .map(|chunk| s.spawn(move || chunk.iter().map(f).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    })
}

/// The estimates from `from_s` on that are outside 3σ on some axis while their status is not
/// `degraded` (trusted and wrong): IMU time, error, σ (deg) and status of each.
pub fn trusted_wrong(
    estimates: &[Estimate],
    truth: &[TruthRow],
    from_s: f64,
) -> Vec<(f64, [f64; 3], [f64; 3], FilterStatus)> {
    errors_from(estimates, truth, from_s)
        .filter(|(e, err)| {
            let within = (0..3).all(|i| err[i].abs() <= 3.0 * e.std_deg[i]);
            !within && e.status != FilterStatus::Degraded
        })
        .map(|(e, err)| (e.imu_time_s, err, e.std_deg, e.status))
        .collect()
}
