//! A host stall: the daemon stopped (SIGSTOP) for seconds while the sensors go on sending, as
//! a loaded boat computer or a swapped-out process would be. The IMU's kernel buffer fills and
//! overflows (the feeder drops what does not fit, as a UART does), and the daemon resumes on a
//! backlog of old frames followed by live ones. IMU time must account for the frames lost in
//! the overflow, `frames_lost` must count them, and the attitude afterwards must be within its
//! own 3σ of truth or flagged `degraded`.

use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use attituded::stream::feeder::{FeedStats, Overflow};
use attituded::tools::sim::{Port, SimConfig, TruthRow};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde_json::Value;

use crate::fixture::{Daemon, Msg, Sensors, Subscriber, config_for, free_port, simulate};

use crate::fixture::keys;
use attituded::contract::Topic;

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn arr3(v: &Value) -> [f64; 3] {
    std::array::from_fn(|i| f(&v[i]))
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty());
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// What one stalled daemon run gave.
struct StallRun {
    feed: FeedStats,
    /// IMU frames the feeder could not write whole from just before the stall on.
    lost_in_stall: u64,
    attitude: Vec<Msg>,
    status: Vec<Msg>,
    truth: Vec<TruthRow>,
    /// Host UTC at which the daemon was stopped and continued.
    stopped_utc: f64,
    resumed_utc: f64,
    /// The daemon's log.
    log: String,
}

/// Runs `sim` at real time into a daemon configured for `sim.imu_rate_hz`, stops the daemon
/// at sim time `stall_at_s` for `stall_s`, and collects what it published.
fn stalled_run(sim: SimConfig, stall_at_s: f64, stall_s: f64) -> StallRun {
    // Simulated first: the IMU must not be silent long after the port opens (it is reopened).
    let (chunks, truth) = simulate(sim.clone());
    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    cfg.estimator.imu_rate_hz = sim.imu_rate_hz;
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    let imu = sensors.imu.as_ref().unwrap().master().try_clone().unwrap();
    let compass = sensors.compass.master().try_clone().unwrap();
    let gnss = sensors.gnss.master().try_clone().unwrap();
    let (tx, rx) = mpsc::channel();
    let feeder = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        let mut told = false;
        let mut lost_in_stall = 0u64;
        attituded::stream::feeder::feed_with(
            chunks,
            &crate::fixture::outs(&imu, &compass, &gnss),
            1.0,
            Overflow::Drop,
            &stop,
            |c, _, whole| {
                if !told && c.t_s >= stall_at_s {
                    told = true;
                    let _ = tx.send(());
                }
                if c.port == Port::Imu && !whole && c.t_s >= stall_at_s - 0.5 {
                    lost_in_stall += 1;
                }
            },
        )
        .map(|s| (s, lost_in_stall))
        .unwrap()
    });
    rx.recv_timeout(Duration::from_secs_f64(stall_at_s + 60.0))
        .expect("the feeder reached the stall");
    let pid = Pid::from_raw(daemon.pid());
    let stopped_utc = unix_now();
    kill(pid, Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_secs_f64(stall_s));
    let resumed_utc = unix_now();
    kill(pid, Signal::SIGCONT).unwrap();
    let (feed, lost_in_stall) = feeder.join().unwrap();
    // The last frames are through once a status message from well after the feed's end says
    // the IMU has been silent (IMU time may be wrong: it cannot be waited on).
    let fed_utc = unix_now();
    sub.wait_for(Duration::from_secs(20), "status after the feed", |m| {
        m.iter().any(|m| {
            m.is(Topic::Status)
                && f(&m.json["time_unix_s"]) > fed_utc + 1.5
                && f(&m.json["imu"]["last_sample_age_s"]) > 1.0
        })
    });
    StallRun {
        feed,
        lost_in_stall,
        attitude: sub.of(Topic::Attitude),
        status: sub.of(Topic::Status),
        truth,
        stopped_utc,
        resumed_utc,
        log: daemon.stderr(),
    }
}

/// The default trial with its first 180° turn from 8 s to 38 s (mean 6 deg/s, peak 12 deg/s).
fn turning(imu_rate_hz: f64, duration_s: f64) -> SimConfig {
    SimConfig {
        seed: 21,
        imu_rate_hz,
        duration_s,
        leg_s: 8.0,
        turn_s: 30.0,
        ..SimConfig::default()
    }
}

/// Judges a stalled run at `rate` Hz: the failures, after printing the figures.
fn judge(run: &StallRun, rate: f64) -> Vec<String> {
    let mut failures = Vec::new();
    let last_status = &run.status.last().unwrap().json;
    println!("feed: {:?}", run.feed);
    println!("last status: {last_status}");
    for l in run.log.lines().filter(|l| l.contains("WARN")) {
        println!("daemon: {l}");
    }

    // IMU time against the host clock: host UTC minus IMU time is the same before and after.
    let offsets = |from: f64, to: f64| -> Vec<f64> {
        run.attitude
            .iter()
            .map(|m| (f(&m.json["time_unix_s"]), f(&m.json["imu_time_s"])))
            .filter(|(u, _)| *u >= from && *u < to)
            .map(|(u, t)| u - t)
            .collect()
    };
    let before = median(offsets(run.stopped_utc - 8.0, run.stopped_utc - 0.5));
    let after = median(offsets(run.resumed_utc + 2.0, f64::INFINITY));
    let wrap_s = 128.0 / rate;
    println!(
        "IMU time behind the host clock after the stall by {:.3} s",
        after - before
    );
    if (after - before).abs() >= wrap_s {
        failures.push(format!(
            "IMU time off by {:.3} s after the stall (a wrap is {wrap_s} s)",
            after - before
        ));
    }

    // The ports were not taken for silent and reopened on resuming (that lost the backlog).
    let status_before = run
        .status
        .iter()
        .rev()
        .find(|m| f(&m.json["time_unix_s"]) < run.stopped_utc);
    let status_after = run
        .status
        .iter()
        .find(|m| f(&m.json["time_unix_s"]) > run.resumed_utc + 2.0);
    if let (Some(b), Some(a)) = (status_before, status_after) {
        for port in ["imu", "compass"] {
            if a.json[port]["losses"] != b.json[port]["losses"] {
                failures.push(format!("{port} reopened after the stall: {}", a.json[port]));
            }
        }
    }

    // The frames lost in the stall: the count from the last status before it to the end.
    let lost_before = run
        .status
        .iter()
        .rev()
        .find(|m| f(&m.json["time_unix_s"]) < run.stopped_utc)
        .map(|m| f(&m.json["imu"]["frames_lost"]))
        .expect("a status before the stall");
    let lost = f(&last_status["imu"]["frames_lost"]) - lost_before;
    let dropped = run.lost_in_stall as f64;
    println!("frames_lost in the stall {lost}, frames the feeder dropped {dropped}");
    if (lost - dropped).abs() > 0.05 * dropped {
        failures.push(format!("frames_lost {lost} vs {dropped} dropped"));
    }

    // The attitude from the stall on against truth at its own IMU time.
    let truth_at = |t: f64| -> &TruthRow {
        let i = ((t * 100.0).round() as usize).min(run.truth.len() - 1);
        &run.truth[i]
    };
    let resume_imu = run
        .attitude
        .iter()
        .find(|m| f(&m.json["time_unix_s"]) >= run.resumed_utc)
        .map(|m| f(&m.json["imu_time_s"]))
        .expect("attitude after the stall");
    let end = run
        .attitude
        .last()
        .map(|m| f(&m.json["imu_time_s"]))
        .unwrap();
    let mut untrusted_wrong = Vec::new();
    let mut not_back = Vec::new();
    let mut worst_yaw = (0.0f64, 0.0, 0.0, String::new());
    let mut worst_end = [0.0f64; 3];
    for m in run
        .attitude
        .iter()
        .filter(|m| f(&m.json["imu_time_s"]) >= resume_imu)
    {
        let t = f(&m.json["imu_time_s"]);
        let r = truth_at(t);
        let est = [
            f(&m.json["roll_deg"]),
            f(&m.json["pitch_deg"]),
            f(&m.json["yaw_deg"]),
        ];
        let err = [
            est[0] - r.roll_deg,
            est[1] - r.pitch_deg,
            (est[2] - r.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
        ];
        let std = arr3(&m.json["std_deg"]);
        let status = m.json["status"].as_str().unwrap_or("").to_string();
        if err[2].abs() > worst_yaw.0.abs() {
            worst_yaw = (err[2], std[2], t, status.clone());
        }
        let within = (0..3).all(|i| err[i].abs() <= 3.0 * std[i]);
        let flagged = status == "degraded";
        if !within && !flagged {
            untrusted_wrong.push((t, err, std, status.clone()));
        }
        if t >= end - 3.0 {
            for i in 0..3 {
                worst_end[i] = worst_end[i].max(err[i].abs());
            }
            if !within || flagged {
                not_back.push((t, err, std, status.clone()));
            }
        }
    }
    println!(
        "after the stall: worst yaw error {:.2}° (σ {:.2}°) at {:.2} s, {}; \
         worst error over the last 3 s {worst_end:.2?}°; {} samples outside 3σ and not degraded",
        worst_yaw.0,
        worst_yaw.1,
        worst_yaw.2,
        worst_yaw.3,
        untrusted_wrong.len()
    );
    if let Some(first) = untrusted_wrong.first() {
        failures.push(format!(
            "{} samples outside 3σ and not degraded, first {first:?}",
            untrusted_wrong.len()
        ));
    }
    if let Some(first) = not_back.first() {
        failures.push(format!(
            "{} samples of the last 3 s outside 3σ or degraded, first {first:?}",
            not_back.len()
        ));
    }
    failures
}

/// The daemon stopped for 5 s in the middle of a turn at 1 kHz: about 4,400 frames are lost in
/// the overflow. IMU time stays within a counter wrap of the host clock's account of it,
/// `frames_lost` within 5 % of the frames the feeder dropped, and every attitude published after
/// the stall is within its own 3σ of truth or `degraded`; by the end (20 s later) it is within
/// 3σ and not degraded.
#[test]
fn a_five_second_stall_in_a_turn_keeps_imu_time_and_an_honest_attitude() {
    let rate = 1000.0;
    let run = stalled_run(turning(rate, 45.0), 18.0, 5.0);
    assert!(
        run.lost_in_stall > 3000,
        "the stall lost too little: {:?}",
        run.feed
    );
    let failures = judge(&run, rate);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The matrix of the offline test below through the built daemon and ptys (real time: some
/// 6 minutes): `cargo test --release --test tests stall::daemon_matrix -- --ignored`.
#[test]
#[ignore = "about 6 min in real time: the offline matrix through the daemon and ptys"]
fn daemon_matrix_of_stalls() {
    let mut cases = Vec::new();
    for rate in [100.0, 1000.0] {
        for stall_s in [1.0, 3.0, 5.0, 10.0] {
            for turn in [true, false] {
                cases.push((rate, stall_s, turn));
            }
        }
    }
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .chunks(cases.len().div_ceil(2))
            .map(|chunk| {
                s.spawn(move || {
                    let mut failures = Vec::new();
                    for &(rate, stall_s, turn) in chunk {
                        let mut sim = turning(rate, 18.0 + stall_s + 15.0);
                        if !turn {
                            sim.leg_s = 200.0;
                        }
                        let run = stalled_run(sim, 18.0, stall_s);
                        let what = if turn { "turning" } else { "straight" };
                        println!("=== {rate} Hz, {stall_s} s stall, {what}");
                        failures.extend(
                            judge(&run, rate)
                                .into_iter()
                                .map(|f| format!("{rate} Hz {stall_s} s {what}: {f}")),
                        );
                    }
                    failures
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Offline, the same physics from the simulator (`Faults::host_stall`: the port buffers keep
/// 20,672 bytes each and lose the rest; the reader resumes on the backlog): stalls of 1, 3, 5
/// and 10 s at 100 Hz and 1 kHz, on a straight leg and in a turn. Each: IMU time at the end
/// within a counter wrap of truth, `frames_lost` within 5 % of the frames lost (and exact
/// when nothing is lost), every sample after the stall within its own 3σ or `degraded`, and
/// for the last 5 s within 3σ and not degraded.
#[test]
fn stalls_of_one_to_ten_seconds_at_100_hz_and_1_khz_straight_and_turning() {
    use attituded::pipeline::Pipeline;
    use attituded::protocol::compass::CompassCorrection;
    use attituded::stream::capture::Capture;
    use attituded::tools::sim::{Faults, HostStall, Simulator};

    use crate::common::matching_estimator;

    let mut cases = Vec::new();
    for rate in [100.0, 1000.0] {
        for stall_s in [1.0, 3.0, 5.0, 10.0] {
            // Legs 0-20 s, 50-70 s; the first turn 20-50 s (peak 12 deg/s at 35 s).
            for (what, at) in [("turning", 30.0), ("straight", 52.0)] {
                cases.push((rate, stall_s, what, at));
            }
        }
    }
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .chunks(cases.len().div_ceil(2))
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(rate, stall_s, what, at)| {
                            let sim = SimConfig {
                                seed: 21,
                                imu_rate_hz: rate,
                                imu_format: if rate < 1000.0 {
                                    attituded::protocol::kvh::ImuFormat::C
                                } else {
                                    attituded::protocol::kvh::ImuFormat::A
                                },
                                duration_s: at + stall_s + 25.0,
                                leg_s: 20.0,
                                turn_s: 30.0,
                                faults: Faults {
                                    host_stall: Some(HostStall::new(at, stall_s)),
                                    ..Faults::default()
                                },
                                ..SimConfig::default()
                            };
                            let capture = Capture::from_events(Simulator::new(sim.clone()));
                            let pipeline = Pipeline::new(
                                sim.imu_format,
                                CompassCorrection::default(),
                                matching_estimator(&sim),
                            );
                            let run = attituded::replay::run(&capture, pipeline, 100.0);
                            let sent = (sim.duration_s * rate + 1e-9).floor() as u64 + 1;
                            let lost = sent - run.kvh.frames;
                            let end = run.estimates.last().map_or(0.0, |e| e.imu_time_s);
                            let mut wrong = Vec::new();
                            let mut not_back = Vec::new();
                            let mut worst = [0.0f64; 3];
                            for (e, err) in
                                crate::common::errors_from(&run.estimates, &capture.truth, at)
                            {
                                for i in 0..3 {
                                    worst[i] = worst[i].max(err[i].abs());
                                }
                                let within = (0..3).all(|i| err[i].abs() <= 3.0 * e.std_deg[i]);
                                let degraded =
                                    e.status == attituded::filter::FilterStatus::Degraded;
                                if !within && !degraded {
                                    wrong.push((e.imu_time_s, err, e.std_deg, e.status));
                                }
                                if e.imu_time_s >= sim.duration_s - 5.0 && (!within || degraded) {
                                    not_back.push((e.imu_time_s, err, e.std_deg, e.status));
                                }
                            }
                            (
                                (rate, stall_s, what),
                                sim.duration_s,
                                end,
                                lost,
                                run.estimator,
                                worst,
                                wrong,
                                not_back,
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut failures = Vec::new();
    for ((rate, stall_s, what), duration, end, lost, stats, worst, wrong, not_back) in &results {
        let case = format!("{rate} Hz, {stall_s} s stall {what}");
        println!(
            "{case}: IMU time at the end {end:.3} s of {duration:.3}; frames lost {lost}, \
             frames_lost {} ({} wrap gaps, {} unresolved, {} long gaps, {} untimed headings); \
             worst error after the stall {worst:.1?}°; {} samples outside 3σ and not degraded",
            stats.frames_lost,
            stats.wrap_gaps,
            stats.time_unresolved,
            stats.long_gaps,
            stats.compass_untimed,
            wrong.len()
        );
        if (end - duration).abs() >= 128.0 / rate {
            failures.push(format!("{case}: IMU time {end} at the end of {duration} s"));
        }
        let (lost, counted) = (*lost as f64, stats.frames_lost as f64);
        if (counted - lost).abs() > 0.05 * lost {
            failures.push(format!("{case}: frames_lost {counted} of {lost}"));
        }
        if let Some(first) = wrong.first() {
            failures.push(format!(
                "{case}: {} samples outside 3σ and not degraded, first {first:?}",
                wrong.len()
            ));
        }
        if let Some(first) = not_back.first() {
            failures.push(format!(
                "{case}: {} samples of the last 5 s outside 3σ or degraded, first {first:?}",
                not_back.len()
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
