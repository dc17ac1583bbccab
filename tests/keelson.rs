//! The Keelson profile against the real Keelson SDK: the built daemon on pty sensors with
//! `[outputs.keelson] enabled`, and `tests/clients/keelson_sub.py` (the `keelson` PyPI SDK on
//! `eclipse-zenoh`) subscribing over 127.0.0.1. Every sample's key, type, time stamps and value
//! are checked against the daemon's own JSON attitude of the same instant, and the trust rule
//! (no heading while degraded) through a compass outage.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::Duration;

use attituded::contract::Topic;
use attituded::outputs::keelson::{Subject, timestamp};
use attituded::tools::sim::{Faults, SimConfig};
use serde_json::Value;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};

/// What the client needs; `real_clients::python` installs it (the test fails, never skips,
/// without it).
const INSTALL: &str = "keelson and eclipse-zenoh from tests/clients/requirements.txt";

/// The JSON attitude field a subject carries, or the status code for `imu_system_status`.
fn expected(subject: &str, att: &Value) -> f64 {
    let f = |k: &str| att[k].as_f64().unwrap();
    let a = |k: &str, i: usize| att[k][i].as_f64().unwrap();
    match subject {
        "roll_deg" => f("roll_deg"),
        "pitch_deg" => f("pitch_deg"),
        "yaw_deg" | "heading_true_north_deg" => f("yaw_deg"),
        "roll_rate_degps" => a("rate_dps", 0),
        "pitch_rate_degps" => a("rate_dps", 1),
        "yaw_rate_degps" => a("rate_dps", 2),
        "roll_accuracy_deg" => a("std_deg", 0),
        "pitch_accuracy_deg" => a("std_deg", 1),
        "heading_accuracy_deg" => a("std_deg", 2),
        "imu_system_status" => match att["status"].as_str().unwrap() {
            "converged" => 0.0,
            "converging" => 1.0,
            "degraded" => 2.0,
            other => panic!("status {other} on attitude"),
        },
        other => panic!("unexpected subject {other}"),
    }
}

#[test]
fn the_keelson_sdk_decodes_every_subject_as_the_json_attitude_says() {
    // Installed (once) before the daemon runs.
    let mut python = crate::real_clients::python();
    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    cfg.outputs.keelson.enabled = true;
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let json = Subscriber::new(port, &keys().all());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/clients/keelson_sub.py");
    let mut client = python
        .arg(script)
        .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
        .args(["--select", "rise/@v0/umv1/**"])
        .args(["--seconds", "25"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("python3: {e}: this test needs {INSTALL}"));
    let stderr = crate::fixture::collect(client.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel::<Value>();
    let stdout = client.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let line = line.unwrap();
            let v: Value = serde_json::from_str(&line)
                .unwrap_or_else(|e| panic!("client printed {line:?}: {e}"));
            if tx.send(v).is_err() {
                break;
            }
        }
    });
    // The token may come before "ready" (the liveliness subscriber's history).
    let mut early = Vec::new();
    loop {
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(v) if v["ready"] == true => break,
            Ok(v) => early.push(v),
            Err(e) => panic!(
                "the Keelson client did not start ({e}); it needs {INSTALL}; its stderr:\n{}",
                stderr.lock().unwrap()
            ),
        }
    }
    json.wait_ports_open();

    // 60 s at 5x: the compass silent from 20 s to 35 s makes the filter degraded 5 s later.
    let sim = SimConfig {
        seed: 3,
        duration_s: 60.0,
        faults: Faults {
            compass_dropout: Some((20.0, 15.0)),
            ..Faults::default()
        },
        ..SimConfig::default()
    };
    let (chunks, _) = simulate(sim);
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        5.0,
    );
    feeder.join().unwrap();
    let status = client.wait().unwrap();
    reader.join().unwrap();
    let lines: Vec<Value> = early.into_iter().chain(rx.try_iter()).collect();
    assert!(
        status.success(),
        "client: {status}\n{}",
        stderr.lock().unwrap()
    );
    assert_eq!(lines.last().map(|v| v["done"] == true), Some(true));
    drop(daemon);

    // The liveliness token as Keelson's SDK declares and parses it.
    let tokens: Vec<_> = lines
        .iter()
        .filter(|v| v.get("liveliness").is_some())
        .collect();
    assert_eq!(tokens.len(), 1, "{tokens:?}");
    assert_eq!(tokens[0]["liveliness"], "rise/@v0/umv1/pubsub/*/attituded");
    assert_eq!(
        tokens[0]["parsed"],
        serde_json::json!({"base_path": "rise", "entity_id": "umv1", "source_id": "attituded"})
    );

    // The daemon's JSON attitude by its UNIX time in ns (Keelson's time stamps are that time:
    // the host's when the frame's bytes were read, so frames read together share it).
    let mut by_time: BTreeMap<i64, Vec<Value>> = BTreeMap::new();
    for m in json.of(Topic::Attitude) {
        // Split as protobuf's Timestamp is (t * 1e9 in f64 would lose 256 ns).
        let ts = timestamp(m.json["time_unix_s"].as_f64().unwrap()).unwrap();
        let ns = ts.seconds * 1_000_000_000 + i64::from(ts.nanos);
        by_time.entry(ns).or_default().push(m.json);
    }
    let samples: Vec<_> = lines.iter().filter(|v| v.get("key").is_some()).collect();
    assert!(samples.len() > 500, "{} Keelson samples", samples.len());
    let mut seen = BTreeSet::new();
    // The samples of one attitude message: those of one time stamp, split where a subject
    // comes again (attitudes read in one chunk share their time stamp).
    let mut groups: Vec<Vec<&Value>> = Vec::new();
    let mut open: BTreeMap<i64, usize> = BTreeMap::new();
    for s in &samples {
        assert!(s.get("error").is_none(), "the SDK failed on {s}");
        let subject = s["subject"].as_str().unwrap();
        let known = Subject::ALL
            .iter()
            .find(|k| k.name() == subject)
            .unwrap_or_else(|| panic!("subject {subject} is not ours"));
        assert_eq!(
            s["key"],
            format!("rise/@v0/umv1/pubsub/{subject}/attituded"),
            "{s}"
        );
        assert_eq!(
            (&s["base_path"], &s["entity_id"], &s["source_id"]),
            (
                &Value::from("rise"),
                &Value::from("umv1"),
                &Value::from("attituded")
            )
        );
        assert_eq!(s["well_known"], true, "{s}");
        assert_eq!(s["type"], known.type_name(), "{s}");
        assert_eq!(s["encoding"], "zenoh/bytes", "{s}");
        assert_eq!(s["enclosed_at_ns"], s["timestamp_ns"], "{s}");
        seen.insert(subject.to_string());
        let t = s["timestamp_ns"].as_i64().unwrap();
        let again = |g: &Vec<&Value>| g.iter().any(|o| o["subject"] == s["subject"]);
        match open.get(&t) {
            Some(&g) if !again(&groups[g]) => groups[g].push(s),
            _ => {
                open.insert(t, groups.len());
                groups.push(vec![s]);
            }
        }
    }

    // Each group against the JSON attitudes of its time, within 1 us (serde_json reads a
    // float to within an ulp, 238 ns at 1.8e9 s): every value of the group must be one
    // attitude's. IMU time (ms) -> that attitude and the subjects published.
    let matches = |group: &[&Value], att: &Value| {
        group.iter().all(|s| {
            let subject = s["subject"].as_str().unwrap();
            let want = expected(subject, att);
            let got = s["value"].as_f64().unwrap();
            // f32 carries 24 bits of mantissa; the status code is exact.
            let tol = if subject == "imu_system_status" {
                0.0
            } else {
                want.abs().max(1.0) * 1e-6
            };
            (got - want).abs() <= tol
        })
    };
    let mut ticks: BTreeMap<i64, (Value, BTreeSet<String>)> = BTreeMap::new();
    let mut unmatched = 0;
    for group in &groups {
        let t = group[0]["timestamp_ns"].as_i64().unwrap();
        let candidates: Vec<&Value> = by_time
            .range(t - 1000..=t + 1000)
            .flat_map(|(_, v)| v)
            .collect();
        // A JSON attitude the test's own subscriber lost (its publisher drops rather than
        // blocks, and this machine is shared) leaves a tick with nothing to compare with:
        // counted, and bounded below (a wrong value would leave every tick unmatched; with
        // both cores busy elsewhere 15 of 581, 2.6 %, were seen lost, hence 5 %).
        let Some(att) = candidates.iter().find(|att| matches(group, att)) else {
            unmatched += 1;
            continue;
        };
        let subjects: BTreeSet<String> = group
            .iter()
            .map(|s| s["subject"].as_str().unwrap().to_string())
            .collect();
        assert_eq!(subjects.len(), group.len(), "a subject twice: {group:?}");
        let imu_ms = (att["imu_time_s"].as_f64().unwrap() * 1000.0).round() as i64;
        let old = ticks.insert(imu_ms, ((*att).clone(), subjects));
        assert!(old.is_none(), "two ticks at IMU time {imu_ms} ms");
    }
    assert!(
        unmatched * 20 <= groups.len(),
        "{unmatched} of {} Keelson ticks had no JSON attitude to compare with",
        groups.len()
    );
    // Heave is off here: the attitude's subjects, not the heave's (those are decoded with the
    // same vendored .proto in the profile's unit tests, not yet through the SDK).
    let ours: BTreeSet<String> = Subject::ALL
        .iter()
        .filter(|s| s.topic() == Topic::Attitude)
        .map(|s| s.name().to_string())
        .collect();
    assert_eq!(seen, ours, "subjects seen");

    // Trust: what each tick carried, by the status of its attitude.
    let heading = ["yaw_deg", "heading_true_north_deg"];
    let (mut degraded, mut incomplete) = (0, 0);
    for (att, subjects) in ticks.values() {
        let want: BTreeSet<String> = match att["status"].as_str().unwrap() {
            "degraded" => {
                degraded += 1;
                ours.iter()
                    .filter(|s| !heading.contains(&s.as_str()))
                    .cloned()
                    .collect()
            }
            _ => ours.clone(),
        };
        // Never more than the status allows; all of it but for samples lost on the way (the
        // publishers drop rather than block, and this machine is shared), bounded below.
        assert!(
            subjects.is_subset(&want),
            "at {}: {subjects:?} beyond {want:?}",
            att["imu_time_s"]
        );
        if subjects != &want {
            incomplete += 1;
        }
    }
    assert!(
        incomplete * 50 <= ticks.len(),
        "{incomplete} of {} ticks lacked subjects their status allows",
        ticks.len()
    );
    assert!(
        degraded >= 20,
        "{degraded} degraded ticks in the compass outage"
    );

    // Rate: 10 Hz of IMU time, through the whole run: never two ticks within 100 ms (less
    // the grid's slack), and one per 100 ms over the run but for lost samples. Where the
    // publishing thread's queue overflowed or IMU frames were lost (a burst on a loaded host,
    // each counted in the status, the last of which comes 10 s after the feed), the gate saw
    // only the attitudes that were kept: a tick due in a gap is taken at the first attitude
    // after it and the next a period after that, so each attitude lost delays the ticks by
    // at most one attitude period.
    let times: Vec<i64> = ticks.keys().copied().collect();
    assert!(times.len() >= 550, "{} ticks in 60 s at 10 Hz", times.len());
    let t0 = times[0];
    for w in times.windows(2) {
        assert!(
            w[1] - w[0] >= 90,
            "ticks at {} and {} ms, carrying {:?} and {:?}",
            w[0],
            w[1],
            ticks[&w[0]].1,
            ticks[&w[1]].1
        );
    }
    let span_s = (times[times.len() - 1] - t0) as f64 / 1000.0;
    let grid_points = (span_s * 10.0).round() as usize + 1;
    let status = json.of(Topic::Status);
    let last = &status.last().expect("a status message").json;
    let lost =
        last["publish"]["drops"].as_u64().unwrap() + last["imu"]["frames_lost"].as_u64().unwrap();
    let delayed = (lost as f64 * 10.0 / cfg.publish.attitude_rate_hz).ceil() as usize;
    assert!(
        groups.len() <= grid_points
            && groups.len() * 50 >= grid_points.saturating_sub(delayed) * 49,
        "{} ticks over {span_s} s of IMU time at 10 Hz ({lost} attitudes lost before the gate)",
        groups.len()
    );
}
