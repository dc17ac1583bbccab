//! How far host read timing can move the estimates, offline and repeatable. A compass line is
//! tied to the IMU frame it arrived after, and a read can hold many frames: the line's true
//! frame is anywhere in that read. At N× real time the same host read holds N× the IMU time,
//! so a replay at 5× on a loaded machine ties headings to frames tens to hundreds of ms of IMU
//! time away from where 1× ties them. The filter answers a yaw difference at start-up with
//! small differences in every state that fade only as it converges; the daemon's 1×-vs-5×
//! test bounds them by the fractions of σ found here.

use std::collections::BTreeMap;

use attituded::pipeline::{Event, Pipeline};
use attituded::settings::ReplaySettings;
use attituded::stream::Port;
use attituded::tools::sim::SimConfig;

use crate::fixture::simulate;

/// Per 10 ms of IMU time: (roll, roll σ, bias, bias σ), deg and deg/s.
type Track = BTreeMap<i64, (f64, f64, [f64; 3], [f64; 3])>;

/// Replays `sim` at `speed` × real time through reads that each deliver, at the end of every
/// `read_s` of host time, what was written to each port during it (IMU first).
fn replay_in_reads(sim: &SimConfig, speed: f64, read_s: f64) -> Track {
    let mut pipeline: Pipeline = ReplaySettings::for_simulation(sim).pipeline();
    let (chunks, _) = simulate(sim.clone());
    let mut track = Track::new();
    let mut pending: Vec<(Port, Vec<u8>)> = Vec::new();
    let mut read_end = read_s;
    let mut deliver = |pending: &mut Vec<(Port, Vec<u8>)>, at: f64, pipeline: &mut Pipeline| {
        for port in [Port::Imu, Port::Compass, Port::Gnss] {
            let bytes: Vec<u8> = pending
                .iter()
                .filter(|(p, _)| *p == port)
                .flat_map(|(_, b)| b.iter().copied())
                .collect();
            if bytes.is_empty() {
                continue;
            }
            pipeline.push(port, &bytes, at, |e| {
                if let Event::Frame(est) = e {
                    let ms = (est.imu_time_s() * 1000.0).round() as i64;
                    if ms % 10 == 0 {
                        if let Some(e) = est.estimate() {
                            track
                                .insert(ms, (e.roll_deg, e.std_deg[0], e.bias_dps, e.bias_std_dps));
                        }
                    }
                }
            });
        }
        pending.clear();
    };
    for c in chunks {
        while c.t_s / speed >= read_end {
            deliver(&mut pending, read_end, &mut pipeline);
            read_end += read_s;
        }
        pending.push((c.port, c.bytes));
    }
    deliver(&mut pending, read_end, &mut pipeline);
    track
}

#[test]
fn reads_of_up_to_a_second_of_imu_time_move_the_estimates_by_a_fraction_of_their_sigma() {
    let sim = SimConfig {
        seed: 12,
        duration_s: 40.0,
        ..SimConfig::default()
    };
    // 1× with 0.5 ms reads (a frame or so each) against 5× with reads of 4 ms (a quiet host)
    // to 200 ms of host time (a reader held off for that long: 1 s of IMU time per read).
    let fine = replay_in_reads(&sim, 1.0, 0.0005);
    assert!(fine.len() > 3700, "{} samples", fine.len());
    for read_s in [0.004, 0.05, 0.2] {
        let coarse = replay_in_reads(&sim, 5.0, read_s);
        let (mut roll_ratio, mut roll_abs) = (0.0f64, 0.0f64);
        for (ms, a) in &fine {
            if let Some(b) = coarse.get(ms) {
                roll_abs = roll_abs.max((a.0 - b.0).abs());
                roll_ratio = roll_ratio.max((a.0 - b.0).abs() / a.1);
            }
        }
        let mut bias_ratio = 0.0f64;
        for ms in [20_000, 30_000, 39_900] {
            let (a, b) = (fine[&ms], coarse[&ms]);
            for i in 0..3 {
                bias_ratio = bias_ratio.max((a.2[i] - b.2[i]).abs() / a.3[i]);
            }
        }
        println!(
            "5× reads of {read_s} s: roll moved by {roll_abs:.4} deg, at most {roll_ratio:.3} σ; \
             bias at 20/30/40 s by at most {bias_ratio:.3} σ"
        );
        assert!(coarse.len() + 20 >= fine.len(), "{} samples", coarse.len());
        assert!(roll_ratio < 0.1, "roll moved by {roll_ratio} σ");
        assert!(bias_ratio < 0.5, "bias moved by {bias_ratio} σ");
    }
}
