//! The built binary's `simulate` and `replay` subcommands, end to end through files.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_attituded"))
}

#[test]
fn simulate_then_replay_prints_the_json_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trial");
    let sim = bin()
        .args(["simulate", "--duration", "70", "--seed", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let text = String::from_utf8_lossy(&sim.stdout);
    assert!(
        text.contains("Table 1") && text.contains("roll rate peak"),
        "{text}"
    );
    for f in [
        "imu.bin",
        "compass.nmea",
        "timeline.csv",
        "truth.csv",
        "estimator.toml",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let est = dir.path().join("est.csv");
    let rep = bin()
        .arg("replay")
        .arg(&out)
        .arg("--out")
        .arg(&est)
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stderr)
    );
    let stdout = String::from_utf8_lossy(&rep.stdout);
    let last = stdout.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    assert_eq!(v["frames"], 70_001);
    assert!(v["frames_per_s"].as_f64().unwrap() > 0.0);
    let b60 = v["bias_err_dps"]["60"].as_array().unwrap();
    assert_eq!(b60.len(), 3);
    assert!(
        b60.iter().all(|x| x.as_f64().unwrap().abs() <= 0.05),
        "{last}"
    );
    assert!(v["reach_0.05_s"].as_f64().unwrap() < 60.0);
    assert_eq!(v["att_rms_deg"].as_array().unwrap().len(), 3);
    let csv = std::fs::read_to_string(&est).unwrap();
    assert!(csv.lines().count() > 6_000, "estimates csv too short");
}

#[test]
fn replay_of_a_missing_directory_names_it_and_fails() {
    let rep = bin()
        .args(["replay", "/nonexistent/capture"])
        .output()
        .unwrap();
    assert!(!rep.status.success());
    let err = String::from_utf8_lossy(&rep.stderr);
    assert!(err.contains("/nonexistent/capture/imu.bin"), "{err}");
}

#[test]
fn replay_says_where_a_capture_was_cut() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trial");
    let sim = bin()
        .args(["simulate", "--duration", "5", "--seed", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(sim.status.success());
    // Power lost while the last IMU row was being written: "…,imu,36" reached the disk as
    // "…,imu,3", a row that parses but does not describe the bytes that are there.
    let tl = out.join("timeline.csv");
    let text = std::fs::read_to_string(&tl).unwrap();
    let at = text.rfind(",imu,36\n").unwrap() + ",imu,3".len();
    std::fs::write(&tl, &text[..at]).unwrap();
    let rep = bin().arg("replay").arg(&out).output().unwrap();
    assert!(rep.status.success());
    let stdout = String::from_utf8_lossy(&rep.stdout);
    assert!(stdout.contains("[capture cut short"), "{stdout}");
    assert!(
        stdout.contains("trial cut: timeline line") && stdout.contains("cut mid-write"),
        "{stdout}"
    );
}
