//! The built daemon on pseudo-terminal sensors with a real zenoh subscriber: the docs/interface.md §2
//! contract, accuracy at 5× real time, 1× against 5×, faults, reopen, late joiners, SIGTERM.

use std::time::Duration;

use attituded::tools::sim::{Faults, SimConfig};
use serde_json::Value;

use crate::fixture::{
    Daemon, Msg, Sensors, Subscriber, config_for, feed_in_background, free_port, simulate,
};

use crate::fixture::keys;
use attituded::contract::Topic;

fn has_fields(v: &Value, fields: &[&str]) -> Result<(), String> {
    for f in fields {
        if v.get(*f).is_none() {
            return Err(format!("missing field {f} in {v}"));
        }
    }
    Ok(())
}

fn arr3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), 3, "{v}");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

/// Starts a daemon on fresh sensors and waits for both ports to be open.
fn rig() -> (Sensors, Daemon, Subscriber) {
    let sensors = Sensors::new();
    let port = free_port();
    let cfg = config_for(&sensors, port);
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    (sensors, daemon, sub)
}

#[test]
fn five_times_real_time_trial_meets_the_contract_and_the_target() {
    let sim = SimConfig {
        seed: 11,
        duration_s: 300.0,
        faults: Faults {
            compass_dropout: Some((100.0, 60.0)),
            corrupt_prob: 0.0005,
            garbage_every_s: Some(20.0),
            ..Faults::default()
        },
        ..SimConfig::default()
    };
    // Simulated before the daemon opens the ports (an IMU silent for 1 s is reopened).
    let (chunks, truth) = simulate(sim);
    let (sensors, mut daemon, sub) = rig();
    assert!(sub.alive(&keys().alive()), "no liveliness token");
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        5.0,
    );
    let stats = feeder.join().unwrap();
    assert!(stats.bytes[attituded::stream::Port::Imu] > 10_000_000);
    sub.wait_for_imu_time(Topic::Attitude, 299.9, Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(1500));

    // Every docs/interface.md §2 field, JSON encoding.
    let att = sub.of(Topic::Attitude);
    let bias = sub.of(Topic::GyroBias);
    let status = sub.of(Topic::Status);
    let telem = sub.of(Topic::Telemetry);
    // Heave is on by default: a motion message on (nearly) every attitude's frame (the test's
    // subscriber may lose a few of either).
    let motion = sub.of(Topic::Motion);
    assert!(
        motion.len() * 10 >= att.len() * 9 && motion.len() <= att.len() + att.len() / 10,
        "{} motion messages, {} attitudes",
        motion.len(),
        att.len()
    );
    for (name, msgs, fields) in [
        (
            "attitude",
            &att,
            &[
                "imu_time_s",
                "time_unix_s",
                "roll_deg",
                "pitch_deg",
                "yaw_deg",
                "rate_dps",
                "std_deg",
                "status",
                "zid",
            ][..],
        ),
        (
            "gyro_bias",
            &bias,
            &["imu_time_s", "bias_dps", "std_dps", "converged", "zid"][..],
        ),
        (
            "status",
            &status,
            &["health", "imu", "compass", "filter", "queue", "zid"][..],
        ),
        ("telemetry", &telem, &["t", "rpy", "b", "st", "zid"][..]),
    ] {
        assert!(!msgs.is_empty(), "no {name} messages");
        for m in msgs.iter().take(50) {
            has_fields(&m.json, fields).unwrap();
            assert!(
                m.encoding.starts_with("application/json"),
                "{name} encoding {}",
                m.encoding
            );
        }
    }
    // Rates in IMU time: attitude 100 Hz, bias and telemetry 1 Hz over 300 s.
    assert!(att.len() > 25_000, "{} attitude messages", att.len());
    assert!(
        (280..=320).contains(&bias.len()),
        "{} gyro_bias messages",
        bias.len()
    );
    assert!(
        (280..=320).contains(&telem.len()),
        "{} telemetry messages",
        telem.len()
    );
    for m in &att {
        let y = m.json["yaw_deg"].as_f64().unwrap();
        assert!((0.0..360.0).contains(&y), "yaw {y}");
        let s = m.json["status"].as_str().unwrap();
        assert!(
            ["initializing", "converging", "converged", "degraded"].contains(&s),
            "{s}"
        );
    }

    // The bias at 300 s of IMU time against truth.
    let last = bias
        .iter()
        .rev()
        .find(|m| m.json["imu_time_s"].as_f64().unwrap() >= 299.0)
        .expect("bias at 300 s");
    let b = arr3(&last.json["bias_dps"]);
    let truth_bias = truth.last().unwrap().bias_dps;
    for i in 0..3 {
        assert!(
            (b[i] - truth_bias[i]).abs() <= 0.05,
            "axis {i}: {} vs {}",
            b[i],
            truth_bias[i]
        );
    }
    assert_eq!(last.json["converged"], true);

    // The navigator (the default) says it runs and what it did with the sea's and the
    // compass's measurements.
    let filter = &status.last().unwrap().json["filter"];
    assert_eq!(filter["kind"], "ins", "{filter}");
    assert!(
        filter["navigator"]["sea_updates"]
            .as_u64()
            .is_some_and(|n| n > 1000)
            && filter["compass_updates"].as_u64().is_some_and(|n| n > 100),
        "{filter}"
    );

    // Attitude against truth (matched by IMU time).
    let mut worst = 0.0f64;
    for m in att
        .iter()
        .filter(|m| m.json["imu_time_s"].as_f64().unwrap() >= 30.0)
    {
        let t = m.json["imu_time_s"].as_f64().unwrap();
        let Some(r) = truth.get((t * 100.0).round() as usize) else {
            panic!(
                "attitude at imu_time_s {t} is past the trial's end; last status {}",
                status.last().unwrap().json
            );
        };
        assert!((r.t_s - t).abs() < 0.006);
        worst = worst.max((m.json["roll_deg"].as_f64().unwrap() - r.roll_deg).abs());
        worst = worst.max((m.json["pitch_deg"].as_f64().unwrap() - r.pitch_deg).abs());
    }
    assert!(worst < 1.0, "worst roll/pitch error {worst} deg");

    // Bad input was counted, in status.
    let final_status = &status.last().unwrap().json;
    assert!(
        final_status["imu"]["checksum_errors"].as_u64().unwrap() > 20,
        "{final_status}"
    );
    assert!(
        final_status["imu"]["bad_input"].as_u64().unwrap() > 0,
        "{final_status}"
    );
    assert!(
        final_status["compass"]["bad_input"].as_u64().unwrap()
            + final_status["compass"]["checksum_errors"].as_u64().unwrap()
            > 0
    );

    // The compass silent for 60 s: degraded, then back to converged.
    let status_near = |t: f64| {
        att.iter()
            .find(|m| m.json["imu_time_s"].as_f64().unwrap() >= t)
            .map(|m| m.json["status"].as_str().unwrap().to_string())
            .unwrap()
    };
    assert_eq!(status_near(90.0), "converged");
    assert_eq!(status_near(130.0), "degraded");
    assert_eq!(status_near(200.0), "converged");

    // A subscriber that comes late gets the latest values through the queryable.
    let got = sub.get(&keys().all());
    let got_keys: Vec<_> = got.iter().map(|(k, _, _)| k.as_str()).collect();
    // Every key, motion (heave, on by default) too.
    for t in Topic::ALL {
        assert!(
            got_keys.contains(&keys().topic(t).as_str()),
            "{} missing from {got_keys:?}",
            t.name()
        );
    }
    let (_, a, enc) = got
        .iter()
        .find(|(k, _, _)| *k == keys().topic(Topic::Attitude))
        .unwrap();
    assert!(a["imu_time_s"].as_f64().unwrap() >= 299.9);
    assert!(enc.starts_with("application/json"));
    let only_bias = sub.get(&keys().topic(Topic::GyroBias));
    assert_eq!(only_bias.len(), 1, "{only_bias:?}");

    // SIGTERM: clean exit within 1 s, token gone.
    let (st, took) = daemon.terminate();
    assert!(st.success(), "exit {st:?}; stderr:\n{}", daemon.stderr());
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    std::thread::sleep(Duration::from_millis(300));
    assert!(!sub.alive(&keys().alive()), "token survived the daemon");
    assert!(
        !sub.alive(&format!("{}/*", keys().alive())),
        "the token naming the daemon's zid survived it"
    );
    assert!(daemon.stderr().contains("SIGTERM"), "{}", daemon.stderr());
    assert!(
        !daemon.stderr().contains('\u{1b}'),
        "ANSI colour codes in a non-terminal log"
    );
}

#[test]
fn same_estimates_at_one_and_five_times_real_time() {
    let sim = SimConfig {
        seed: 12,
        duration_s: 40.0,
        ..SimConfig::default()
    };
    // One after the other: the 5× run's reads are coarse enough on a loaded host without a
    // second daemon and feeder beside it.
    let runs: Vec<Vec<Msg>> = [1.0, 5.0]
        .into_iter()
        .map(|speed| {
            let (sensors, _daemon, sub) = rig();
            let (chunks, _) = simulate(sim.clone());
            feed_in_background(
                chunks,
                sensors.imu.as_ref().unwrap(),
                &sensors.compass,
                &sensors.gnss,
                speed,
            )
            .join()
            .unwrap();
            sub.wait_for(Duration::from_secs(10), "attitude at 40 s", |m| {
                m.iter().any(|m| {
                    m.is(Topic::Attitude) && m.json["imu_time_s"].as_f64().unwrap_or(0.0) >= 39.9
                })
            });
            std::thread::sleep(Duration::from_millis(500));
            sub.all()
        })
        .collect();
    let bias_at = |msgs: &[Msg], t: f64| {
        msgs.iter()
            .filter(|m| m.is(Topic::GyroBias))
            .find(|m| (m.json["imu_time_s"].as_f64().unwrap() - t).abs() < 0.6)
            .map(|m| (arr3(&m.json["bias_dps"]), arr3(&m.json["std_dps"])))
            .unwrap_or_else(|| {
                let times: Vec<f64> = msgs
                    .iter()
                    .filter(|m| m.is(Topic::GyroBias))
                    .map(|m| m.json["imu_time_s"].as_f64().unwrap())
                    .collect();
                panic!("no gyro_bias at {t}: {times:?}")
            })
    };
    // Within what host read timing allows: a compass line is tied to the IMU frame it
    // arrived after, somewhere in a read that at 5× holds five times the IMU time it holds at
    // 1×, so the start-up heading and every later one land on other frames, and the filter
    // answers with differences in every state that fade as it converges. Offline, reads of
    // up to 200 ms of host time at 5× move the bias by at most 0.33 σ and the roll by at most
    // 0.05 σ (`read_timing`); a lost or misplaced frame moves them by far more.
    for t in [20.0, 30.0, 40.0] {
        let ((a, sa), (b, _)) = (bias_at(&runs[0], t), bias_at(&runs[1], t));
        println!(
            "1x vs 5x at {t} s: bias differences {:?} deg/s, σ {sa:?}",
            [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
        );
        for i in 0..3 {
            assert!(
                (a[i] - b[i]).abs() < 0.5 * sa[i],
                "t {t} axis {i}: 1x {} 5x {} (1x σ {})",
                a[i],
                b[i],
                sa[i]
            );
        }
    }
    let att = |msgs: &[Msg]| -> std::collections::BTreeMap<i64, (f64, f64)> {
        msgs.iter()
            .filter(|m| m.is(Topic::Attitude))
            .map(|m| {
                (
                    (m.json["imu_time_s"].as_f64().unwrap() * 1000.0).round() as i64,
                    (
                        m.json["roll_deg"].as_f64().unwrap(),
                        m.json["std_deg"][0].as_f64().unwrap(),
                    ),
                )
            })
            .collect()
    };
    let (a1, a5) = (att(&runs[0]), att(&runs[1]));
    let common: Vec<_> = a1.keys().filter(|k| a5.contains_key(k)).collect();
    assert!(common.len() > 3000, "{} common samples", common.len());
    let (worst, worst_sigmas) = common.iter().fold((0.0f64, 0.0f64), |(d, r), k| {
        let diff = (a1[k].0 - a5[k].0).abs();
        (d.max(diff), r.max(diff / a1[k].1))
    });
    println!(
        "1x vs 5x: worst roll difference {worst:.6} deg, at most {worst_sigmas:.3} σ, over {} samples",
        common.len()
    );
    assert!(
        worst_sigmas < 0.1,
        "roll differs by {worst_sigmas} σ ({worst} deg at worst) between 1x and 5x"
    );
}

#[test]
fn unplugged_imu_is_reopened_and_the_filter_state_kept() {
    let (mut sensors, daemon, sub) = rig();
    let sim = SimConfig {
        seed: 13,
        duration_s: 40.0,
        ..SimConfig::default()
    };
    let (chunks, _) = simulate(sim);
    let split = chunks.iter().position(|c| c.t_s >= 20.0).unwrap();
    let end = chunks.iter().position(|c| c.t_s >= 26.0).unwrap();
    let (first, second) = (&chunks[..split], &chunks[split..end]);
    let second_half: Vec<_> = second.to_vec();
    feed_in_background(
        first.to_vec(),
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        4.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Attitude, 19.9, Duration::from_secs(5));
    let before = sub
        .of(Topic::GyroBias)
        .last()
        .map(|m| arr3(&m.json["bias_dps"]))
        .unwrap();
    let opens_before = sub.of(Topic::Status).last().unwrap().json["imu"]["opens"]
        .as_u64()
        .unwrap();

    sensors.unplug_imu();
    sub.wait_for(Duration::from_secs(5), "imu lost in status", |m| {
        m.iter()
            .any(|m| m.is(Topic::Status) && m.json["imu"]["state"] == "lost")
    });
    sensors.plug_imu();
    let plugged = std::time::Instant::now();
    let feeder = feed_in_background(
        second_half,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    );
    sub.wait_for(
        Duration::from_secs(3),
        "attitude again within 3 s of the new device",
        |m| {
            m.iter().any(|m| {
                m.is(Topic::Attitude) && m.json["imu_time_s"].as_f64().unwrap_or(0.0) > 20.5
            })
        },
    );
    let reopened_after = plugged.elapsed();
    feeder.join().unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    let status = sub.of(Topic::Status).last().unwrap().json.clone();
    assert_eq!(status["filter"]["reinitializations"], 0, "{status}");
    assert!(status["imu"]["losses"].as_u64().unwrap() >= 1);
    assert!(
        status["imu"]["opens"].as_u64().unwrap() > opens_before,
        "{status}"
    );
    // No start-up again after the reopen: every attitude after it is past initializing.
    let after: Vec<_> = sub
        .of(Topic::Attitude)
        .into_iter()
        .filter(|m| m.json["imu_time_s"].as_f64().unwrap() > 20.0)
        .collect();
    assert!(!after.is_empty());
    assert!(after.iter().all(|m| m.json["status"] != "initializing"));
    let now = sub
        .of(Topic::GyroBias)
        .last()
        .map(|m| arr3(&m.json["bias_dps"]))
        .unwrap();
    for i in 0..3 {
        assert!(
            (now[i] - before[i]).abs() < 0.05,
            "bias jumped on axis {i}: {before:?} -> {now:?}"
        );
    }
    drop(daemon);
    println!("reopened {reopened_after:?} after the new pty appeared");
}

#[test]
fn bad_config_files_exit_with_code_2_and_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let table = [
        ("[imu]\nbaud = 12\n", "imu.baud"),
        ("[imu]\nbuad = 921600\n", "imu.buad"),
        (
            "[estimator]\nlatitude_deg = 123\n",
            "estimator.latitude_deg",
        ),
        ("[zenoh]\nmode = \"server\"\n", "zenoh.mode"),
        ("vehicle = \"a b\"\n", "vehicle"),
        (
            "[publish]\ngyro_bias_rate_hz = 0.5\n",
            "publish.gyro_bias_rate_hz",
        ),
        ("[imu\n", "expected"),
        (
            "[estimator]\nimu_rate_hz = 1e-300\n",
            "estimator.imu_rate_hz",
        ),
        ("[imu]\nreopen_interval_s = 1e-9\n", "imu.reopen_interval_s"),
        (
            "[zenoh]\nlisten = [\"tcp/0.0.0.0:99999\"]\n",
            "zenoh.listen",
        ),
        (
            "[publish]\nkey_prefix = \"umv//{vehicle}/nav\"\n",
            "publish.key_prefix",
        ),
        (
            "[zenoh]\nconfig_file = \"/nonexistent/zenoh.json5\"\n",
            "zenoh.config_file",
        ),
    ];
    let long_vehicle = format!("vehicle = \"{}\"\n", "v".repeat(100_000));
    let table: Vec<(&str, &str)> = table
        .into_iter()
        .chain([(long_vehicle.as_str(), "vehicle")])
        .collect();
    for (i, (text, needle)) in table.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_attituded"))
            .args(["run", "--config"])
            .arg(&path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text:?}: {err}");
        assert!(err.contains(&path.display().to_string()), "{text:?}: {err}");
        assert!(err.contains(needle), "{text:?}: {err}");
    }
    let missing = std::process::Command::new(env!("CARGO_BIN_EXE_attituded"))
        .args(["run", "--config", "/nonexistent/attituded.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/attituded.toml"));
    // An endless file is read up to the cap and refused, quickly and without the memory.
    let started = std::time::Instant::now();
    let zero = std::process::Command::new(env!("CARGO_BIN_EXE_attituded"))
        .args(["run", "--config", "/dev/zero"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&zero.stderr);
    assert_eq!(zero.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/zero") && err.contains("1 MiB"), "{err}");
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
}

/// The status messages that say `health` `degraded` for `reason`.
fn degraded_for(msgs: &[Msg], reason: &str) -> Vec<Value> {
    msgs.iter()
        .filter(|m| m.is(Topic::Status))
        .filter(|m| {
            m.json["health"] == "degraded"
                && m.json["health_reasons"].as_array().is_some_and(|r| {
                    r.iter()
                        .any(|r| r.as_str().is_some_and(|r| r.starts_with(reason)))
                })
        })
        .map(|m| m.json.clone())
        .collect()
}

#[test]
fn format_c_bytes_on_a_port_configured_for_a_are_reported() {
    let (sensors, mut daemon, sub) = rig();
    let sim = SimConfig {
        seed: 3,
        duration_s: 5.0,
        imu_format: attituded::protocol::kvh::ImuFormat::C,
        ..SimConfig::default()
    };
    let (chunks, _) = simulate(sim);
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    );
    sub.wait_for(Duration::from_secs(15), "an undecodable status", |m| {
        !degraded_for(m, "imu_undecodable").is_empty()
    });
    feeder.join().unwrap();
    let st = degraded_for(&sub.all(), "imu_undecodable").pop().unwrap();
    assert_eq!(st["imu"]["undecodable"], true, "{st}");
    assert!(st["imu"]["undecodable_s"].as_f64().unwrap() > 0.0, "{st}");
    assert_eq!(st["imu"]["frames"], 0, "{st}");
    let log = daemon.stderr();
    assert!(
        log.contains("no frame decodes: wrong format (configured a) or baud (configured 921600)?"),
        "{log}"
    );
    assert!(
        log.contains(&sensors.imu_link().display().to_string()),
        "{log}"
    );
    assert!(log.contains(" bytes in "), "{log}");
    daemon.terminate();
}

#[test]
fn an_imu_at_a_tenth_of_its_configured_rate_is_not_ok() {
    let (sensors, mut daemon, sub) = rig();
    // The daemon is configured for 1000 Hz (the example file); the IMU sends 100 Hz.
    let sim = SimConfig {
        seed: 4,
        duration_s: 6.0,
        imu_rate_hz: 100.0,
        ..SimConfig::default()
    };
    let (chunks, _) = simulate(sim);
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    );
    sub.wait_for(Duration::from_secs(15), "a low-rate status", |m| {
        !degraded_for(m, "imu_rate_low").is_empty()
    });
    feeder.join().unwrap();
    let st = degraded_for(&sub.all(), "imu_rate_low").pop().unwrap();
    let rate = st["imu"]["rate_hz"].as_f64().unwrap();
    assert!((50.0..150.0).contains(&rate), "{st}");
    assert_eq!(st["imu"]["nominal_rate_hz"], 1000.0, "{st}");
    // No status while frames flowed said ok.
    let ok = sub
        .of(Topic::Status)
        .iter()
        .filter(|m| m.json["health"] == "ok")
        .count();
    assert_eq!(ok, 0);
    daemon.terminate();
}

/// At the shipped rates (attitude 100 Hz, a 1 kHz IMU) the filter thread wakes about once a
/// publication, not once a read, and the reads meanwhile wait in the queue (`queue.wakeups`
/// in the status); with `filter_thread.batch_reads = false` it wakes about once a read. Every
/// frame goes through the filter and every attitude is published either way.
#[test]
fn the_filter_thread_wakes_once_a_publication_unless_told_to_wake_at_every_read() {
    let mut per_frame = Vec::new();
    for batch_reads in [true, false] {
        let sensors = Sensors::new();
        let port = free_port();
        let mut cfg = config_for(&sensors, port);
        cfg.filter_thread.batch_reads = batch_reads;
        let _daemon = Daemon::start(&cfg, sensors.dir.path());
        let sub = Subscriber::new(port, &keys().all());
        sub.wait_ports_open();
        let sim = SimConfig {
            seed: 14,
            duration_s: 12.0,
            ..SimConfig::default()
        };
        let (chunks, _) = simulate(sim);
        feed_in_background(
            chunks,
            sensors.imu.as_ref().unwrap(),
            &sensors.compass,
            &sensors.gnss,
            1.0,
        )
        .join()
        .unwrap();
        let all_frames = |m: &Msg| m.json["imu"]["frames"].as_u64().unwrap_or(0) >= 12_000;
        sub.wait_for(Duration::from_secs(10), "a status with every frame", |m| {
            m.iter().any(|m| m.is(Topic::Status) && all_frames(m))
        });
        // Counted after the start-up (the filter wakes at every read until its first estimate).
        let statuses = sub.of(Topic::Status);
        let last = statuses.iter().find(|m| all_frames(m)).unwrap();
        let first = statuses
            .iter()
            .find(|m| m.json["imu_time_s"].as_f64().unwrap_or(0.0) >= 4.0)
            .unwrap();
        let count = |m: &Msg, a: &str, b: &str| m.json[a][b].as_u64().unwrap() as f64;
        let frames = count(last, "imu", "frames") - count(first, "imu", "frames");
        let wakeups = count(last, "queue", "wakeups") - count(first, "queue", "wakeups");
        let published = sub
            .of(Topic::Attitude)
            .iter()
            .filter(|m| (3.0..11.0).contains(&m.json["imu_time_s"].as_f64().unwrap()))
            .count();
        println!(
            "batch_reads {batch_reads}: {wakeups} wake-ups for {frames} frames ({:.3} a frame), \
             {published} attitudes in 8 s, queue max depth {}",
            wakeups / frames,
            last.json["queue"]["max_depth"]
        );
        // A few may be lost in transit on a loaded machine; none is withheld.
        assert!(published >= 780, "{published} attitudes of 800");
        assert_eq!(last.json["queue"]["drops"], 0);
        per_frame.push(wakeups / frames);
    }
    assert!(
        per_frame[0] < 0.3,
        "batched: {} wake-ups a frame",
        per_frame[0]
    );
    assert!(
        per_frame[1] > 0.5,
        "at every read: {} wake-ups a frame",
        per_frame[1]
    );
}

/// A user who only points `connect` at a shore router (`-e tcp/…`) gets the link without its
/// settings, and samples tens of seconds old on a slow link: the daemon says so at start, and
/// `status` names the endpoint. Loopback connects are not the link and are never named.
#[test]
fn a_remote_connect_without_the_link_settings_is_warned_of_and_named_in_status() {
    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    // TEST-NET-1 (RFC 5737): off this host and never answering, so the peer keeps retrying.
    let remote = "tcp/192.0.2.1:7447".to_string();
    let local = format!("tcp/127.0.0.1:{}", free_port());
    cfg.zenoh.connect = vec![remote.clone(), local];
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().topic(Topic::Status));
    sub.wait_for(Duration::from_secs(15), "a status", |m| !m.is_empty());
    let st = &sub.of(Topic::Status)[0].json;
    assert_eq!(
        st["zenoh"]["connects_without_link_settings"],
        serde_json::json!([remote]),
        "{st}"
    );
    let log = daemon.stderr();
    let warned = log
        .lines()
        .filter(|l| l.contains("without the telemetry link's settings"))
        .collect::<Vec<_>>();
    assert_eq!(warned.len(), 1, "{log}");
    assert!(
        warned[0].contains(&format!("zenoh.connect {remote}: off this host"))
            && warned[0].contains("so_sndbuf")
            && warned[0].contains("vehicle-link.json5"),
        "{}",
        warned[0]
    );
}
