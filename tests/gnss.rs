//! GNSS aiding end to end: offline (aided against unaided on the same trial, an outage
//! degrading without a jump), the built daemon reading NMEA on a pty with garbage and bad
//! checksums on it, and the daemon reading a real gpsd that `gpsfake` (gpsd's own pty replay)
//! feeds a simulated receiver's log, through gpsd dying and coming back.
//!
//! The estimator is told nothing of the installation but its ports (no lever arm, no speed):
//! what the GNSS receiver gives is what it has.

use std::io::Write;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use attituded::contract::Topic;
use attituded::estimator::{Aiding, EstimatorConfig, FilterKind};
use attituded::filter::FilterStatus;
use attituded::stream::Port;
use attituded::tools::sim::{Faults, SimConfig};
use serde_json::Value;

use crate::common::{errors_from, matching_estimator, simulate_and_replay};
use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
    with_gnss,
};

/// The simulated trial `sim` in memory, as a capture.
fn capture_of(sim: &SimConfig) -> attituded::stream::capture::Capture {
    attituded::stream::capture::Capture::from_events(attituded::tools::sim::Simulator::new(
        sim.clone(),
    ))
}

/// The estimator of a boat whose installation was not described.
fn untold(sim: &SimConfig) -> EstimatorConfig {
    EstimatorConfig {
        lever_arm_m: [0.0; 3],
        speed_mps: None,
        ..matching_estimator(sim)
    }
}

/// `untold`, with the report's EKF in place of the default navigator.
fn untold_report(sim: &SimConfig) -> EstimatorConfig {
    EstimatorConfig {
        filter: FilterKind::Report,
        ..untold(sim)
    }
}

fn with_receiver(sim: SimConfig) -> SimConfig {
    SimConfig {
        gnss_rate_hz: 5.0,
        ..sim
    }
}

#[test]
fn gnss_speed_takes_the_turns_out_of_the_tilt_and_the_bias() {
    // The report's EKF, whose turn term the speed feeds (the navigator has the speed as a
    // state: unaided it is at 0.013 / 0.030° roll / pitch here already, tests/ins.rs).
    let sim = SimConfig::default();
    let (_, unaided) = simulate_and_replay(&sim, untold_report(&sim));
    let aided_sim = with_receiver(sim.clone());
    let (run, aided) = simulate_and_replay(&aided_sim, untold_report(&aided_sim));
    println!("unaided {unaided:?}\naided {aided:?}");
    assert_eq!(run.gnss_errors, 0);
    assert_eq!(run.gnss.reports, 3 * 1500, "{:?}", run.gnss);
    // Without the speed, the 180° turns' centripetal acceleration is taken for tilt.
    assert!(unaided.bias_err_end_dps[1].abs() > 0.005, "{unaided:?}");
    for axis in 0..2 {
        assert!(
            aided.bias_err_end_dps[axis].abs() <= 0.003,
            "axis {axis}: {aided:?}"
        );
        assert!(
            aided.att_rms_deg[axis] < 0.5 * unaided.att_rms_deg[axis],
            "axis {axis}: aided {:?} unaided {:?}",
            aided.att_rms_deg,
            unaided.att_rms_deg
        );
    }
    assert!(aided.att_within_3sigma >= 0.95, "{aided:?}");
}

#[test]
fn a_gnss_outage_and_a_lost_fix_degrade_to_unaided_without_a_jump() {
    let sim = with_receiver(SimConfig {
        duration_s: 200.0,
        faults: Faults {
            gnss_outage: Some((80.0, 30.0)),
            gnss_no_fix: Some((140.0, 20.0)),
            ..Faults::default()
        },
        ..SimConfig::default()
    });
    let capture = capture_of(&sim);
    let settings = attituded::settings::ReplaySettings {
        estimator: untold(&sim),
        ..attituded::settings::ReplaySettings::for_simulation(&sim)
    };
    let mut pipeline = settings.pipeline();
    let mut aiding_at = Vec::new();
    let mut prev: Option<(f64, [f64; 2])> = None;
    let mut worst_step = 0.0f64;
    for (row, bytes) in capture.chunks() {
        pipeline.push(row.port, bytes, row.t_s, |e| {
            if let attituded::pipeline::Event::Frame(est) = e {
                let t = est.imu_time_s();
                // From the first `converged` on: before it a start-up correction is within the
                // σ published with it (the navigator's first GNSS velocity moved its tilt by
                // 1.1° at a σ of 5°), and the outage and the lost fix come after it.
                let settled = |e: &attituded::estimator::Estimate| {
                    matches!(e.status, FilterStatus::Converged | FilterStatus::Degraded)
                };
                if let Some(e) = est.estimate().filter(|e| prev.is_some() || settled(e)) {
                    let now = [e.roll_deg, e.pitch_deg];
                    if let Some((tp, p)) = prev {
                        // Per frame, beyond what the boat's own rate moves it (60 deg/s).
                        let dt = t - tp;
                        for i in 0..2 {
                            worst_step = worst_step.max((now[i] - p[i]).abs() - 60.0 * dt);
                        }
                    }
                    prev = Some((t, now));
                }
                if (t * 10.0).fract() < 1e-3 {
                    aiding_at.push((t, est.aiding()));
                }
            }
        });
    }
    let at = |t: f64| {
        aiding_at
            .iter()
            .find(|(s, _)| *s >= t)
            .map(|(_, a)| *a)
            .unwrap()
    };
    assert_eq!(at(60.0), Aiding::Gnss);
    // Held 2 s and faded over 5 s, then unaided (no speed configured).
    assert_eq!(at(81.5), Aiding::Gnss);
    assert_eq!(at(95.0), Aiding::None);
    assert_eq!(at(120.0), Aiding::Gnss);
    assert_eq!(at(150.0), Aiding::None);
    assert_eq!(at(190.0), Aiding::Gnss);
    let stats = pipeline.estimator.gnss().stats;
    assert_eq!(stats.gnss_lapses, 2, "{stats:?}");
    assert!(stats.gnss_no_fix >= 20 * 5, "{stats:?}");
    assert!(
        worst_step < 0.01,
        "attitude stepped by {worst_step} deg in a frame"
    );
    // And the estimate stayed within its σ throughout.
    let run = attituded::replay::run(&capture, settings.pipeline(), 100.0);
    let within = errors_from(&run.estimates, &capture.truth, 30.0)
        .filter(|(e, err)| (0..2).all(|i| err[i].abs() <= 3.0 * e.std_deg[i]))
        .count() as f64
        / errors_from(&run.estimates, &capture.truth, 30.0).count() as f64;
    assert!(within >= 0.95, "{within}");
}

/// The messages' `status.aiding` and `status.gnss` sections, latest first.
fn last_status(sub: &Subscriber) -> Value {
    sub.of(Topic::Status)
        .last()
        .map(|m| m.json.clone())
        .unwrap_or(Value::Null)
}

#[test]
fn the_daemon_reads_nmea_on_its_gnss_port_and_counts_the_garbage() {
    let sensors = Sensors::new();
    let port = free_port();
    let sim = with_receiver(SimConfig {
        duration_s: 100.0,
        seed: 5,
        ..SimConfig::default()
    });
    let mut cfg = with_gnss(config_for(&sensors, port));
    cfg.estimator = untold(&sim);
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    sub.wait_for(Duration::from_secs(10), "the gnss port open", |m| {
        m.iter()
            .any(|m| m.is(Topic::Status) && m.json["gnss"]["state"] == "open")
    });
    // Garbage, a bad checksum and an overlong line before the receiver talks.
    let mut g = sensors.gnss.master().try_clone().unwrap();
    g.write_all(b"\x00\xff\x13garbage\r\n$GNRMC,000000.00,A,3442.0000,N,13742.0000,E,2.9,30.0,010626,,,A*00\r\n")
        .unwrap();
    g.write_all(&[b'x'; 70_000]).unwrap();
    g.write_all(b"\r\n").unwrap();
    // Normal traffic: satellites in view, and AIS from a combined GPS/AIS receiver.
    g.write_all(b"$GPGSV,2,1,08,04,45,120,42,05,30,060,40,09,60,300,45,12,20,200,38*73\r\n")
        .unwrap();
    g.write_all(b"!AIVDM,1,1,,A,15RTgt0PAso;90TKcjM8h6g208CQ,0*4A\r\n")
        .unwrap();
    let (chunks, _) = simulate(sim);
    assert!(chunks.iter().any(|c| c.port == Port::Gnss));
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        4.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Status, 95.0, Duration::from_secs(10));
    let st = last_status(&sub);
    assert_eq!(st["aiding"]["source"], "serial", "{st}");
    assert_eq!(st["aiding"]["aiding"], "gnss", "{st}");
    assert!(st["aiding"]["speed_mps"].as_f64().unwrap() > 1.0, "{st}");
    assert_eq!(st["gnss"]["state"], "open");
    assert!(st["gnss"]["frames"].as_u64().unwrap() > 3 * 5 * 80, "{st}");
    assert_eq!(st["gnss"]["checksum_errors"], 1, "{st}");
    // The garbage line and the overlong one.
    assert!(st["gnss"]["bad_input"].as_u64().unwrap() >= 2, "{st}");
    assert!(daemon.running(), "{}", daemon.stderr());
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
    // The first bad line is named in the log (the rest are counted, and held back a minute).
    assert!(
        daemon.stderr().contains("gnss") && daemon.stderr().contains("malformed line"),
        "{}",
        daemon.stderr()
    );
    // Normal traffic is counted, not warned of.
    assert!(st["gnss"]["other"].as_u64().unwrap() >= 2, "{st}");
    for normal in ["GPGSV", "AIVDM"] {
        assert!(
            !daemon.stderr().contains(normal),
            "{normal}: {}",
            daemon.stderr()
        );
    }
}

/// `gpsfake` serving `log` on `port` (looping), or a panic naming the package to install.
fn gpsfake(log: &std::path::Path, port: u16) -> Child {
    let child = Command::new("gpsfake")
        .args(["-q", "-c", "0.02", "-P", &port.to_string()])
        .arg(log)
        .env("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    match child {
        Ok(c) => c,
        Err(e) => panic!(
            "gpsfake: {e}: this test needs gpsd's own replay tool (Debian: apt-get install \
             gpsd gpsd-clients; .ci/run installs them)"
        ),
    }
}

/// The receiver's sentences of `chunks`, one per line as gpsfake replays a log, written
/// to `dir`/receiver.nmea.
fn receiver_log(chunks: &[attituded::stream::Chunk], dir: &std::path::Path) -> std::path::PathBuf {
    let log = dir.join("receiver.nmea");
    let nmea: Vec<u8> = chunks
        .iter()
        .filter(|c| c.port == Port::Gnss)
        .flat_map(|c| c.bytes.clone())
        .collect();
    std::fs::write(&log, &nmea).unwrap();
    log
}

/// Waits until status says gpsd's connection is open and has given frames.
fn wait_gpsd_reports(sub: &Subscriber) {
    sub.wait_for(Duration::from_secs(15), "gpsd reports in status", |m| {
        m.iter().any(|m| {
            m.is(Topic::Status)
                && m.json["gnss"]["state"] == "open"
                && m.json["gnss"]["frames"].as_u64().unwrap_or(0) > 0
        })
    });
}

/// The roll and pitch bias published at IMU time 299 s or later are within `tol` (deg/s)
/// of the truth's last.
fn assert_roll_pitch_bias_at_300_s(
    sub: &Subscriber,
    truth: &[attituded::tools::sim::TruthRow],
    tol: f64,
    st: &Value,
) {
    let bias = sub.of(Topic::GyroBias);
    let last = bias
        .iter()
        .rev()
        .find(|m| m.json["imu_time_s"].as_f64().unwrap() >= 299.0)
        .unwrap();
    let truth_bias = truth.last().unwrap().bias_dps;
    for (axis, truth) in truth_bias.iter().enumerate().take(2) {
        let b = last.json["bias_dps"][axis].as_f64().unwrap();
        let std = last.json["std_dps"][axis].as_f64().unwrap();
        println!("bias axis {axis}: {b} vs {truth}, σ {std}");
        assert!(
            (b - truth).abs() <= tol,
            "axis {axis}: {b} vs {truth}, σ {std} ({st})"
        );
    }
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port`.
fn wait_listening(port: u16, timeout: Duration) {
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t0.elapsed() < timeout, "nothing listens on {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn stop(mut c: Child) {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(c.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    let _ = c.wait();
}

#[test]
#[ignore = "needs gpsd and gpsfake (Debian: apt-get install gpsd gpsd-clients); .ci/run installs \
            them and runs it: cargo test --release --test tests gpsfake -- --ignored"]
fn a_real_gpsd_fed_by_gpsfake_aids_the_daemon_and_may_die_and_return() {
    let sim = with_receiver(SimConfig {
        seed: 21,
        ..SimConfig::default()
    });
    let (chunks, truth) = simulate(sim.clone());
    // The receiver's sentences, one per line, as gpsfake replays a log.
    let dir = tempfile::tempdir().unwrap();
    let log = receiver_log(&chunks, dir.path());
    let gpsd_port = free_port();
    let fake = gpsfake(&log, gpsd_port);
    wait_listening(gpsd_port, Duration::from_secs(15));

    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    // The report's EKF through a real gpsd (the navigator, the default, has its own test
    // below): both filters are aided end to end.
    cfg.estimator = untold_report(&sim);
    cfg.gnss.source = attituded::daemon::config::GnssSource::Gpsd;
    cfg.gnss.gpsd = format!("127.0.0.1:{gpsd_port}");
    cfg.gnss.silence_timeout_s = 1.0;
    cfg.gnss.reopen_interval_s = 0.5;
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    wait_gpsd_reports(&sub);
    // The trial at 4× real time; gpsd dies a quarter of the way in and comes back.
    let sensor_chunks: Vec<_> = chunks
        .into_iter()
        .filter(|c| c.port != Port::Gnss)
        .collect();
    let feeder = feed_in_background(
        sensor_chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        4.0,
    );
    std::thread::sleep(Duration::from_secs(18));
    stop(fake);
    sub.wait_for(Duration::from_secs(10), "gnss lost in status", |m| {
        m.iter()
            .any(|m| m.is(Topic::Status) && m.json["gnss"]["state"] != "open")
    });
    std::thread::sleep(Duration::from_secs(4));
    let fake = gpsfake(&log, gpsd_port);
    sub.wait_for(Duration::from_secs(15), "gnss back in status", |m| {
        m.iter().rev().take(3).any(|m| {
            m.is(Topic::Status)
                && m.json["gnss"]["state"] == "open"
                && m.json["gnss"]["opens"].as_u64().unwrap_or(0) >= 2
                && m.json["aiding"]["aiding"] == "gnss"
        })
    });
    feeder.join().unwrap();
    sub.wait_for_imu_time(Topic::GyroBias, 299.0, Duration::from_secs(10));
    let st = last_status(&sub);
    stop(fake);
    assert_eq!(st["aiding"]["source"], "gpsd", "{st}");
    assert!(st["aiding"]["lapses"].as_u64().unwrap() >= 1, "{st}");
    assert!(st["gnss"]["losses"].as_u64().unwrap() >= 1, "{st}");
    assert_eq!(st["gnss"]["checksum_errors"], 0, "{st}");
    assert!(st["gnss"]["port"].as_str().unwrap().starts_with("gpsd://"));
    // gpsfake replays a log of June 2026: the host clock is months from the fixes' time.
    assert!(st["aiding"]["fix_delay_s"].as_f64().unwrap() > 1e6, "{st}");
    // The aided target, end to end: roll and pitch bias within 0.003 deg/s at 300 s. gpsfake
    // paces the log at 0.02 s a sentence (its 1500 fixes over 90 s, the IMU's 300 s over 75 s)
    // and starts it again from the top after its death, so the velocities reach the daemon up
    // to minutes off the IMU's time. The report's EKF takes only the speed (constant here);
    // the navigator, which takes the velocity vector, ended 0.0030-0.0032 deg/s off on roll at
    // a σ of 0.0011 here (docs/faults.md §6).
    assert_roll_pitch_bias_at_300_s(&sub, &truth, 0.003, &st);
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
    assert!(
        daemon.stderr().contains("gnss gpsd://"),
        "the loss is logged with the address: {}",
        daemon.stderr()
    );
}

/// The inertial navigator (`filter = "ins"`) aided end to end by a real gpsd fed by
/// gpsfake: status says it runs and that GNSS aids it, its counters show the TPV
/// velocities applied, and the roll and pitch biases are learnt.
#[test]
#[ignore = "needs gpsd and gpsfake (Debian: apt-get install gpsd gpsd-clients); .ci/run installs \
            them and runs it: cargo test --release --test tests gpsfake -- --ignored"]
fn a_real_gpsd_fed_by_gpsfake_aids_the_inertial_navigator() {
    let sim = with_receiver(SimConfig {
        seed: 22,
        ..SimConfig::default()
    });
    let (chunks, truth) = simulate(sim.clone());
    let dir = tempfile::tempdir().unwrap();
    let log = receiver_log(&chunks, dir.path());
    let gpsd_port = free_port();
    let fake = gpsfake(&log, gpsd_port);
    wait_listening(gpsd_port, Duration::from_secs(15));

    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    cfg.estimator = untold(&sim);
    cfg.estimator.filter = FilterKind::Ins;
    cfg.gnss.source = attituded::daemon::config::GnssSource::Gpsd;
    cfg.gnss.gpsd = format!("127.0.0.1:{gpsd_port}");
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    wait_gpsd_reports(&sub);
    let sensor_chunks: Vec<_> = chunks
        .into_iter()
        .filter(|c| c.port != Port::Gnss)
        .collect();
    let feeder = feed_in_background(
        sensor_chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        4.0,
    );
    sub.wait_for(Duration::from_secs(60), "GNSS aids the navigator", |m| {
        m.iter().rev().take(3).any(|m| {
            m.is(Topic::Status)
                && m.json["filter"]["kind"] == "ins"
                && m.json["aiding"]["aiding"] == "gnss"
        })
    });
    feeder.join().unwrap();
    sub.wait_for_imu_time(Topic::GyroBias, 299.0, Duration::from_secs(10));
    let st = last_status(&sub);
    stop(fake);
    let nav = &st["filter"]["navigator"];
    let used = nav["gnss_velocity_updates"].as_u64().unwrap();
    let refused = nav["gnss_velocity_rejected"].as_u64().unwrap();
    assert!(used >= 100, "{st}");
    assert!(refused * 10 < used, "{st}");
    assert_eq!(st["aiding"]["source"], "gpsd", "{st}");
    assert_roll_pitch_bias_at_300_s(&sub, &truth, 0.005, &st);
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
}

/// Yaw RMS error against truth from IMU time `from_s` on, deg.
fn yaw_rms_from(
    run: &attituded::replay::ReplayRun,
    truth: &[attituded::tools::sim::TruthRow],
    from_s: f64,
) -> f64 {
    let errs: Vec<f64> = errors_from(&run.estimates, truth, from_s)
        .map(|(_, e)| e[2])
        .collect();
    (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt()
}

#[test]
fn a_compass_deviation_is_learnt_from_the_gyro_and_taken_out_of_the_yaw() {
    for (b, lag, target) in [(0.7, 0.05, 0.3), (2.5, 0.5, 0.6)] {
        let sim = with_receiver(SimConfig {
            compass_uncompensated_deg: [0.0, b, b],
            compass_lag_s: lag,
            ..SimConfig::default()
        });
        let capture = capture_of(&sim);
        // The report's EKF and its learner (the navigator's deviation states: tests/ins.rs).
        let run_with = |learn: bool| {
            let mut settings = attituded::settings::ReplaySettings::for_simulation(&sim);
            settings.estimator.filter = FilterKind::Report;
            settings.estimator.learn_deviation = learn;
            let mut pipeline = settings.pipeline();
            let run = attituded::replay::run(&capture, settings.pipeline(), 100.0);
            for (row, bytes) in capture.chunks() {
                pipeline.push(row.port, bytes, row.t_s, |_| {});
            }
            (run, pipeline.estimator.deviation())
        };
        let (plain, none) = run_with(false);
        let (learnt, curve) = run_with(true);
        assert!(none.is_none());
        let curve = curve.expect("a curve learnt over the trial's turns");
        // The simulated compass also carries 0.2 sin(ψ + 1) it does not report: B and C hold it.
        let (b_true, c_true) = (b + 0.2 * 1f64.cos(), b + 0.2 * 1f64.sin());
        println!("±{b}° lag {lag} s: {curve:?}");
        assert!((curve.b_deg - b_true).abs() < 0.2, "{curve:?}");
        assert!((curve.c_deg - c_true).abs() < 0.2, "{curve:?}");
        assert!((curve.lag_s - lag).abs() < 0.05, "{curve:?}");
        // Once learnt (the first turn ends at 90 s), the yaw is the FOG's.
        let (before, after) = (
            yaw_rms_from(&plain, &capture.truth, 120.0),
            yaw_rms_from(&learnt, &capture.truth, 120.0),
        );
        println!("yaw RMS from 120 s: {before:.3}° without learning, {after:.3}° with");
        // On the legs (30° and 210°) the curve is ±1.37 b.
        assert!(before > b, "{before}");
        assert!(after <= target, "{after}");
    }
}

#[test]
fn a_curve_kept_from_the_last_run_corrects_the_compass_from_the_start() {
    let trial = |seed| {
        with_receiver(SimConfig {
            seed,
            compass_uncompensated_deg: [0.0, 2.5, 2.5],
            compass_lag_s: 0.5,
            ..SimConfig::default()
        })
    };
    // The first run learns the curve, as the daemon would write it into its state file.
    let first = trial(1);
    let capture = capture_of(&first);
    let mut settings = attituded::settings::ReplaySettings::for_simulation(&first);
    settings.estimator.learn_deviation = true;
    let mut pipeline = settings.pipeline();
    for (row, bytes) in capture.chunks() {
        pipeline.push(row.port, bytes, row.t_s, |_| {});
    }
    let kept = pipeline.estimator.deviation().expect("a curve after 300 s");
    // The next run, another sea state of the same boat, starts from it.
    let second = trial(2);
    let capture = capture_of(&second);
    let run = |warm: bool| {
        let mut settings = attituded::settings::ReplaySettings::for_simulation(&second);
        settings.estimator.learn_deviation = true;
        let mut p = settings.pipeline();
        if warm {
            p.estimator.warm_start_deviation(kept);
        }
        attituded::replay::run(&capture, p, 100.0)
    };
    let (cold, warm) = (run(false), run(true));
    let (cold_rms, warm_rms) = (
        yaw_rms_from(&cold, &capture.truth, 30.0),
        yaw_rms_from(&warm, &capture.truth, 30.0),
    );
    println!("yaw RMS from 30 s: {cold_rms:.3}° learning anew, {warm_rms:.3}° from the kept curve");
    assert!(warm_rms <= 0.6, "{warm_rms}");
    assert!(warm_rms < 0.5 * cold_rms, "{warm_rms} vs {cold_rms}");
}

/// Whether any σ is beyond its limit (a NaN σ is).
fn beyond_limits(std_deg: &[f64; 3], limit: &[f64; 3]) -> bool {
    !std_deg.iter().zip(limit).all(|(s, l)| s <= l)
}

/// `worst` raised to `std_deg` where it is larger.
fn widen(worst: &mut [f64; 3], std_deg: &[f64; 3]) {
    for (w, s) in worst.iter_mut().zip(std_deg) {
        *w = w.max(*s);
    }
}

/// A receiver that reports 500 kn for 10 s in a turn, then a spoofed 15 m/s for 20 s (the
/// boat makes 1.5), with valid fixes and checksums: the speeds are refused and counted, so the
/// filter meets them as it meets an outage of the same stretch (before, the spoof left a roll
/// bias 0.011 deg/s off at 300 s, and σ of 100° beside `converged`); and no sample is
/// `converged` with a σ beyond the status's limits.
#[test]
fn a_false_gnss_speed_is_refused_and_the_status_never_contradicts_sigma() {
    let clean = with_receiver(SimConfig {
        duration_s: 300.0,
        ..SimConfig::default()
    });
    let with_faults = |faults: Faults| SimConfig {
        faults,
        ..clean.clone()
    };
    let cases = [(150.0, 10.0, 257.2), (240.0, 20.0, 15.0)];
    for filter in [FilterKind::Report, FilterKind::Ins] {
        let est = EstimatorConfig {
            filter,
            ..untold(&clean)
        };
        for (start, len, speed) in cases {
            let spoofed = with_faults(Faults {
                gnss_false_speed: Some((start, len, speed)),
                ..Faults::default()
            });
            let silent = with_faults(Faults {
                gnss_outage: Some((start, len)),
                ..Faults::default()
            });
            let capture = capture_of(&spoofed);
            let settings = attituded::settings::ReplaySettings {
                estimator: est.clone(),
                ..attituded::settings::ReplaySettings::for_simulation(&spoofed)
            };
            let limit = est.converged_std_limits_deg();
            let mut pipeline = settings.pipeline();
            let (mut converged, mut beyond) = (0, 0);
            let mut worst = [0.0f64; 3];
            for (row, bytes) in capture.chunks() {
                pipeline.push(row.port, bytes, row.t_s, |e| {
                    if let attituded::pipeline::Event::Frame(f) = e {
                        let Some(e) = f.estimate() else { return };
                        if e.status == attituded::filter::FilterStatus::Converged {
                            converged += 1;
                            widen(&mut worst, &e.std_deg);
                            if beyond_limits(&e.std_deg, &limit) {
                                beyond += 1;
                            }
                        }
                    }
                });
            }
            let refused = pipeline.estimator.gnss().stats.gnss_speeds_refused;
            let end = |sim: &SimConfig| {
                let (run, _) = simulate_and_replay(sim, est.clone());
                run.estimates.last().unwrap().bias_dps
            };
            let (b, b_silent) = (end(&spoofed), end(&silent));
            let truth = capture.truth.last().unwrap().bias_dps;
            println!(
                "{filter:?} {speed} m/s from {start} s for {len} s: refused {refused}, \
                 {converged} converged with σ up to {worst:.3?}; end bias error {:.4?}, \
                 with an outage instead {:.4?}",
                [0, 1, 2].map(|i| b[i] - truth[i]),
                [0, 1, 2].map(|i| b_silent[i] - truth[i]),
            );
            // RMC and VTG each carry the speed, at 5 Hz.
            assert!(refused as f64 >= 2.0 * 5.0 * len - 2.0, "{refused}");
            assert!(converged > 10_000, "{converged}");
            assert_eq!(beyond, 0, "converged with σ {worst:?}");
            for i in 0..3 {
                assert!(
                    (b[i] - b_silent[i]).abs() < 1e-3 && (b[i] - truth[i]).abs() < 0.005,
                    "axis {i}: {b:?} against {b_silent:?} (outage), truth {truth:?}"
                );
            }
        }
    }
}

/// The status rule alone: with the hull's limits opened so far that a 90 m/s spoof passes
/// (`gnss_max_speed_mps` 100, `gnss_max_accel_mps2` 50), the turn term takes it and the
/// accelerometer contradicts the attitude; σ grows, and while it is beyond the limits no
/// sample says `converged` (before: σ of 92-122° under `converged`).
#[test]
fn an_attitude_sigma_beyond_the_limits_is_never_converged() {
    let sim = with_receiver(SimConfig {
        duration_s: 200.0,
        faults: Faults {
            gnss_false_speed: Some((150.0, 10.0, 90.0)),
            ..Faults::default()
        },
        ..SimConfig::default()
    });
    for filter in [FilterKind::Report, FilterKind::Ins] {
        let mut est = EstimatorConfig {
            filter,
            ..untold(&sim)
        };
        est.plausibility.gnss_max_speed_mps = 100.0;
        est.plausibility.gnss_max_accel_mps2 = 50.0;
        let limit = est.converged_std_limits_deg();
        let (run, _) = simulate_and_replay(&sim, est);
        let mut worst = [0.0f64; 3];
        let (mut beyond, mut converged_beyond) = (0, 0);
        for e in &run.estimates {
            if beyond_limits(&e.std_deg, &limit) {
                beyond += 1;
                widen(&mut worst, &e.std_deg);
                if e.status == attituded::filter::FilterStatus::Converged {
                    converged_beyond += 1;
                }
            }
        }
        println!(
            "{filter:?}: {beyond} samples beyond the σ limits (worst {worst:.2?}), {converged_beyond} of them converged"
        );
        assert_eq!(converged_beyond, 0, "{filter:?}");
    }
}
