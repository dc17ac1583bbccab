//! Runs as MCAP, read back by Foxglove's own `mcap` package from PyPI
//! (`tests/clients/mcap_read.py`): the file a demo run records (`demo --record`, the daemon's
//! `[record] mcap`), and the file `attituded export` makes of a simulated capture. Topics,
//! schemas and encodings as Foxglove needs them; message counts, times and values against the
//! capture beside it, replayed offline.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

use attituded::replay::{self, ReplayRun};
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use serde_json::Value;

const READER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/clients/mcap_read.py");

/// Every topic, with the schema Foxglove looks up by name.
const TOPICS: [(&str, &str); 8] = [
    ("/attitude", "attituded.Attitude"),
    ("/tf", "foxglove.FrameTransform"),
    ("/gyro_bias", "attituded.GyroBias"),
    ("/motion", "attituded.Motion"),
    ("/status/filter", "attituded.FilterStatus"),
    ("/raw/imu", "attituded.RawImu"),
    ("/raw/compass", "attituded.RawHeading"),
    ("/raw/gnss", "attituded.RawGnss"),
];

fn attituded() -> Command {
    Command::new(env!("CARGO_BIN_EXE_attituded"))
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The reader's summary of `file`.
fn read(file: &Path) -> Value {
    let out = run_ok(crate::real_clients::python().arg(READER).arg(file));
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

fn count(v: &Value, topic: &str) -> u64 {
    v["topics"][topic]["count"].as_u64().unwrap()
}

/// What every file must say whatever made it: each topic with its schema and encodings, the
/// file's own statistics agreeing with what was read, times never going back, each message
/// stamped with its own time_unix_s, and /tf the attitude's rotation at the attitude's time.
fn check_shape(v: &Value) {
    assert_eq!(v["library"].as_str().unwrap(), "attituded 0.2.0");
    for (topic, schema) in TOPICS {
        let t = &v["topics"][topic];
        assert_eq!(t["schema"], schema, "{topic}: {t}");
        assert_eq!(t["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(t["message_encoding"], "json", "{topic}");
        let s: Value = serde_json::from_str(t["schema_data"].as_str().unwrap()).unwrap();
        assert_eq!(s["title"], schema, "{topic}");
        assert_eq!(t["stat_count"], t["count"], "{topic}");
        assert!(
            t["monotone"].as_bool().unwrap(),
            "{topic}: log time went back"
        );
    }
    assert_eq!(v["topics"]["/raw/imu"]["metadata"]["decimation"], "10");
    assert!(v["stamps_match_time_unix_s"].as_bool().unwrap());
    let (att, tf) = (
        v["attitude"].as_array().unwrap(),
        v["tf"].as_array().unwrap(),
    );
    assert_eq!(att.len(), tf.len());
    for (a, t) in att.iter().zip(tf) {
        let q = [0, 1, 2, 3].map(|i| t[i].as_f64().unwrap());
        let rpy = attituded::outputs::ros2::rpy_ned_frd_deg(q);
        for (i, got) in rpy.iter().enumerate() {
            let want = a[i + 1].as_f64().unwrap();
            let d = (got - want + 180.0).rem_euclid(360.0) - 180.0;
            assert!(
                d.abs() < 1e-6,
                "axis {i}: /tf {got} against /attitude {want}"
            );
        }
        assert_eq!(
            (t[4].as_str(), t[5].as_str()),
            (Some("enu"), Some("base_link"))
        );
        assert_eq!(t[6], a[5], "the transform's stamp is its log time");
        assert_eq!(t[7], a[5]);
    }
}

/// The raw topics against the framers of an offline replay of the same bytes: one IMU frame
/// in ten, every heading and every GNSS report.
fn check_raw_counts(v: &Value, run: &ReplayRun) {
    assert!(run.frames > 5000, "{} frames", run.frames);
    assert_eq!(count(v, "/raw/imu"), run.frames.div_ceil(10));
    assert_eq!(count(v, "/raw/compass"), run.compass.sentences);
    assert!(run.gnss.reports > 50, "{} GNSS reports", run.gnss.reports);
    assert_eq!(count(v, "/raw/gnss"), run.gnss.reports);
}

/// Each /attitude at an instant the replay sampled too carries the replay's values: the
/// estimate of the same bytes. Returns how many matched.
fn check_values(v: &Value, run: &ReplayRun) -> usize {
    let by_time: std::collections::HashMap<u64, _> = run
        .estimates
        .iter()
        .map(|e| (e.imu_time_s.to_bits(), e))
        .collect();
    let mut matched = 0;
    for a in v["attitude"].as_array().unwrap() {
        let Some(e) = by_time.get(&a[0].as_f64().unwrap().to_bits()) else {
            continue;
        };
        matched += 1;
        for (i, want) in [e.roll_deg, e.pitch_deg, e.yaw_deg].iter().enumerate() {
            let got = a[i + 1].as_f64().unwrap();
            assert!(
                (got - want).abs() < 1e-9,
                "t {}: {got} against {want}",
                a[0]
            );
        }
        assert_eq!(a[4].as_str(), Some(e.status.as_str()));
    }
    matched
}

fn replay_of(dir: &Path) -> ReplayRun {
    let capture = Capture::load(dir).unwrap();
    let settings = ReplaySettings::parse(capture.estimator_toml.as_deref().unwrap()).unwrap();
    replay::run(&capture, settings.pipeline(), 100.0)
}

#[test]
fn a_demo_run_records_an_mcap_the_mcap_package_reads_with_every_topic() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let port = crate::fixture::free_port();
    let before = unix_now_ns();
    run_ok(
        attituded()
            .args(["demo", "--duration", "25", "--seed", "5"])
            .arg("--link-dir")
            .arg(dir.path().join("pty"))
            .arg("--record")
            .arg(&rec)
            .args(["-l", &format!("tcp/127.0.0.1:{port}")]),
    );
    let after = unix_now_ns();
    let segments: Vec<PathBuf> = crate::fixture::sorted_entries(&rec);
    assert_eq!(segments.len(), 1, "{segments:?}");
    let v = read(&segments[0].join("run.mcap"));
    check_shape(&v);
    // The daemon's rates: attitude and motion at 100 Hz, biases and status at 1 Hz, over the
    // 25 s of IMU time (less the start-up).
    let att = count(&v, "/attitude");
    assert!((2000..=2510).contains(&att), "{att} attitudes");
    assert!(
        count(&v, "/motion").abs_diff(att) <= 1,
        "heave is on by default"
    );
    for t in ["/gyro_bias", "/status/filter"] {
        assert!((20..=27).contains(&count(&v, t)), "{t}: {}", count(&v, t));
    }
    // Host UTC, within the run.
    for (topic, _) in TOPICS {
        let t = &v["topics"][topic];
        let (first, last) = (
            t["first_ns"].as_u64().unwrap(),
            t["last_ns"].as_u64().unwrap(),
        );
        assert!(
            before <= first && last <= after,
            "{topic}: {first}..{last} outside the run"
        );
    }
    // The raw capture beside it, replayed offline, is what was published live.
    let run = replay_of(&segments[0]);
    check_raw_counts(&v, &run);
    let matched = check_values(&v, &run);
    assert!(matched as u64 >= att * 9 / 10, "{matched} of {att} matched");
}

#[test]
fn export_converts_a_capture_to_the_replays_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    run_ok(
        attituded()
            .args([
                "simulate",
                "--duration",
                "40",
                "--seed",
                "9",
                "--gnss-rate",
                "5",
            ])
            .arg("--out")
            .arg(&cap),
    );
    let file = dir.path().join("run.mcap");
    let said = run_ok(attituded().arg("export").arg(&cap).arg("--mcap").arg(&file));
    assert!(said.contains("/attitude"), "{said}");
    let v = read(&file);
    check_shape(&v);
    let run = replay_of(&cap);
    check_raw_counts(&v, &run);
    // Both sample at 100 Hz of IMU time on the same grid.
    let att = count(&v, "/attitude");
    assert!(
        att.abs_diff(run.estimates.len() as u64) <= 2,
        "{att} against {}",
        run.estimates.len()
    );
    let matched = check_values(&v, &run);
    assert!(matched as u64 >= att * 9 / 10, "{matched} of {att} matched");
    // No clock in a capture: the capture's own seconds.
    let last = v["topics"]["/attitude"]["last_ns"].as_u64().unwrap();
    assert!((39_000_000_000..=41_000_000_000).contains(&last), "{last}");

    // A bad rate is refused by name.
    let out = attituded()
        .arg("export")
        .arg(&cap)
        .arg("--mcap")
        .arg(dir.path().join("x.mcap"))
        .args(["--attitude-rate", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--attitude-rate"));
}
