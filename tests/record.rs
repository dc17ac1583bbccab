//! Recording: a daemon run on pty sensors with `[record]` on, replayed offline, gives the same
//! estimates as were published live; the recording fed back through ptys with
//! `replay --pty` drives a second daemon to the same biases.

use std::process::{Command, Stdio};
use std::time::Duration;

use attituded::pipeline::Pipeline;
use attituded::replay;
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::tools::sim::SimConfig;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, simulate,
};

use crate::fixture::keys;
use attituded::contract::Topic;

#[test]
fn recorded_run_replays_to_identical_estimates_and_drives_a_pty_replay() {
    let sensors = Sensors::new();
    let port = free_port();
    let rec = sensors.dir.path().join("rec");
    let mut cfg = config_for(&sensors, port);
    cfg.record.dir = Some(rec.clone());
    // Simulated before the daemon opens the ports: an IMU silent for 1 s is reopened.
    let (chunks, _) = simulate(SimConfig {
        seed: 31,
        duration_s: 30.0,
        ..SimConfig::default()
    });
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        3.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Attitude, 29.9, Duration::from_secs(10));
    let (st, _) = daemon.terminate();
    assert!(st.success(), "{}", daemon.stderr());
    let live = sub.of(Topic::Attitude);

    // Offline: the same chunks, in the same order, with the same settings.
    let capture = Capture::load(&rec).unwrap();
    assert!(!capture.truncated);
    let settings = ReplaySettings::parse(
        capture
            .estimator_toml
            .as_deref()
            .expect("settings in the recording"),
    )
    .unwrap();
    let pipeline = Pipeline::new(
        settings.imu_format,
        settings.compass_correction(),
        settings.estimator.clone(),
    );
    let run = replay::run(&capture, pipeline, cfg.publish.attitude_rate_hz);
    let by_time: std::collections::HashMap<u64, &attituded::estimator::Estimate> = run
        .estimates
        .iter()
        .map(|e| (e.imu_time_s.to_bits(), e))
        .collect();
    let mut matched = 0;
    for m in &live {
        let t = m.json["imu_time_s"].as_f64().unwrap();
        let Some(e) = by_time.get(&t.to_bits()) else {
            continue;
        };
        matched += 1;
        for (field, value) in [
            ("roll_deg", e.roll_deg),
            ("pitch_deg", e.pitch_deg),
            ("yaw_deg", e.yaw_deg),
        ] {
            let got = m.json[field].as_f64().unwrap();
            assert!(
                (got - value).abs() <= 1e-9,
                "t {t} {field}: live {got} replay {value}"
            );
        }
    }
    assert!(
        matched as f64 >= 0.99 * live.len() as f64,
        "{matched} of {} live samples matched",
        live.len()
    );
    assert!(matched > 2500, "{matched}");

    // Yesterday's trial through ptys into a second daemon.
    let links = tempfile::tempdir().unwrap();
    let mut feeder = Command::new(env!("CARGO_BIN_EXE_attituded"))
        .args([
            "replay",
            "--pty",
            "--speed",
            "3",
            "--start-after",
            "2",
            "--link-dir",
        ])
        .arg(links.path())
        .arg(&rec)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while !links.path().join("compass").exists() && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let port2 = free_port();
    let mut cfg2 = cfg.clone();
    cfg2.record.dir = None;
    cfg2.imu.port = links.path().join("imu");
    cfg2.compass.port = links.path().join("compass");
    cfg2.zenoh.listen = vec![format!("tcp/127.0.0.1:{port2}")];
    // The feed starts after --start-after: do not reopen (and flush) a port silent till then.
    cfg2.imu.silence_timeout_s = 30.0;
    cfg2.compass.silence_timeout_s = 30.0;
    let second = Daemon::start(&cfg2, links.path());
    let sub2 = Subscriber::new(port2, &keys().topic(Topic::GyroBias));
    sub2.wait_for(
        Duration::from_secs(30),
        "gyro_bias at 29 s from the pty replay",
        |m| {
            m.iter()
                .any(|m| m.json["imu_time_s"].as_f64().unwrap_or(0.0) >= 29.0)
        },
    );
    assert!(feeder.wait().unwrap().success());
    // Compare at the same IMU time: the last gyro_bias both runs published. Through ptys the
    // reads differ from the live run's, so a compass line can be tied to another IMU frame
    // (host read jitter, see daemon.rs): typically 4e-6 deg/s apart, up to 0.004 under load.
    let bias_at = |msgs: &[crate::fixture::Msg], t: f64| {
        msgs.iter()
            .find(|m| (m.json["imu_time_s"].as_f64().unwrap() - t).abs() < 1e-6)
            .map(|m| m.json["bias_dps"].clone())
    };
    let replayed_all = sub2.of(Topic::GyroBias);
    let live_all = sub.of(Topic::GyroBias);
    let t = replayed_all
        .iter()
        .rev()
        .map(|m| m.json["imu_time_s"].as_f64().unwrap())
        .find(|t| bias_at(&live_all, *t).is_some())
        .expect("a gyro_bias time common to both runs");
    assert!(t >= 28.0, "last common gyro_bias time {t}");
    let (live_bias, replayed) = (
        bias_at(&live_all, t).unwrap(),
        bias_at(&replayed_all, t).unwrap(),
    );
    for i in 0..3 {
        let (a, b) = (
            live_bias[i].as_f64().unwrap(),
            replayed[i].as_f64().unwrap(),
        );
        println!(
            "pty replay minus live, axis {i} at {t} s: {:+.6} deg/s",
            b - a
        );
        assert!(
            (a - b).abs() < 0.01,
            "axis {i} at {t} s: live {a} pty replay {b}"
        );
    }
    drop(second);
}

/// A tmpfs mounted for one test, lazily unmounted on drop.
struct Tmpfs(std::path::PathBuf);

impl Tmpfs {
    fn mount(dir: &std::path::Path, size: &str) -> Self {
        std::fs::create_dir_all(dir).unwrap();
        let st = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .status()
            .unwrap();
        assert!(
            st.success(),
            "mount -t tmpfs on {} failed: this test needs root",
            dir.display()
        );
        Self(dir.to_path_buf())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Bytes of imu.bin in each segment under `root`, by segment.
fn imu_bytes_by_segment(root: &std::path::Path) -> Vec<(std::path::PathBuf, u64)> {
    attituded::stream::capture::segments(root)
        .unwrap()
        .into_iter()
        .map(|s| {
            let n = std::fs::metadata(s.join("imu.bin")).map_or(0, |m| m.len());
            (s, n)
        })
        .collect()
}

#[test]
fn recording_survives_a_full_disk_and_resumes_when_space_returns() {
    let sensors = Sensors::new();
    let port = free_port();
    let rec = sensors.dir.path().join("rec");
    let _fs = Tmpfs::mount(&rec, "4m");
    // Leave about 0.5 MB: a few seconds of recording at 3x.
    let filler = rec.join("filler");
    std::fs::write(&filler, vec![0u8; 3_700_000]).unwrap();
    let mut cfg = config_for(&sensors, port);
    cfg.record.dir = Some(rec.clone());
    cfg.record.segment_mib = 1;
    cfg.record.max_mib = 4;
    // Simulated before the daemon opens the ports: an IMU silent for 1 s is reopened, and the
    // frames fed meanwhile are lost (under load, simulating 45 s took longer than that).
    let (chunks, _) = simulate(SimConfig {
        seed: 32,
        duration_s: 45.0,
        ..SimConfig::default()
    });
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        3.0,
    );
    let record_status = |m: &crate::fixture::Msg| m.json["record"].clone();
    sub.wait_for(Duration::from_secs(20), "a write error in status", |m| {
        m.iter()
            .any(|m| m.is(Topic::Status) && record_status(m)["write_errors"].as_u64() >= Some(1))
    });
    let before = imu_bytes_by_segment(&rec);
    println!("disk full; segments: {before:?}");
    std::fs::remove_file(&filler).unwrap();
    feeder.join().unwrap();
    sub.wait_for_imu_time(Topic::Attitude, 44.0, Duration::from_secs(10));
    // The segments opened after the space came back hold the rest of the trial.
    let after = imu_bytes_by_segment(&rec);
    let new: u64 = after
        .iter()
        .filter(|(s, _)| !before.iter().any(|(b, _)| b == s))
        .map(|(_, n)| n)
        .sum();
    println!("after: {after:?}; {new} IMU bytes in new segments");
    assert!(
        new > 500_000,
        "{new} IMU bytes recorded after space returned: {after:?}\n{}",
        daemon.stderr()
    );
    sub.wait_for(Duration::from_secs(5), "status recording again", |m| {
        m.iter()
            .any(|m| m.is(Topic::Status) && record_status(m)["recording"] == true)
    });
    let last = sub
        .of(Topic::Status)
        .last()
        .map(record_status)
        .expect("a status");
    println!("record status: {last}");
    assert_eq!(last["dir"], rec.display().to_string());
    assert_eq!(last["episodes"], 1, "{last}");
    assert!(last["write_errors"].as_u64() >= Some(1), "{last}");
    assert!(last["chunks_lost"].as_u64() > Some(0), "{last}");
    assert!(last["segments"].as_u64() >= Some(2), "{last}");
    let (st, _) = daemon.terminate();
    assert!(st.success(), "{}", daemon.stderr());
    let stderr = daemon.stderr();
    assert_eq!(
        stderr.matches("trying a new segment").count(),
        1,
        "one log line per episode:\n{stderr}"
    );
    assert!(stderr.contains("recording resumed"), "{stderr}");
    // The recording still reads back, the full-disk segment cut where the disk filled.
    let capture = Capture::load(&rec).unwrap();
    for cut in &capture.cuts {
        println!("{cut}");
    }
    // Most of the trial's 45 000 IMU frames (1.6 MB; the reads are batched between
    // publications, so there are far fewer rows than frames): all but those lost to the full
    // disk.
    let imu_bytes: usize = capture
        .chunks()
        .filter(|(row, _)| row.port == attituded::stream::Port::Imu)
        .map(|(_, b)| b.len())
        .sum();
    assert!(imu_bytes > 1_000_000, "{imu_bytes} IMU bytes read back");
}
