//! The built binary's `simulate` and `replay` subcommands, end to end through files.

use std::process::{Command, Stdio};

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
fn replay_of_a_missing_or_empty_directory_names_it_once_and_fails() {
    let rep = bin()
        .args(["replay", "/nonexistent/capture"])
        .output()
        .unwrap();
    assert_eq!(rep.status.code(), Some(1));
    let err = String::from_utf8_lossy(&rep.stderr);
    assert!(err.contains("/nonexistent/capture: "), "{err}");
    assert!(
        !err.contains("imu.bin"),
        "blames a file of the missing directory: {err}"
    );
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    let empty = tempfile::tempdir().unwrap();
    let rep = bin().arg("replay").arg(empty.path()).output().unwrap();
    assert_eq!(rep.status.code(), Some(1));
    let err = String::from_utf8_lossy(&rep.stderr);
    assert!(
        err.contains(&format!("{}: not a capture", empty.path().display())),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn a_missing_config_file_is_said_once() {
    let out = bin()
        .args(["run", "--config", "/nonexistent/attituded.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("config /nonexistent/attituded.toml"), "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn a_bad_nmea_udp_address_names_its_key() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/config/attituded.toml");
    for (cmd, args) in [
        ("run", vec!["--config", config, "--nmea-udp", "127.0.0.1"]),
        ("demo", vec!["--duration", "1", "--nmea-udp", "127.0.0.1:0"]),
    ] {
        let out = bin().arg(cmd).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("key `outputs.nmea0183.udp`"), "{cmd}: {err}");
    }
}

/// A capture of `seconds` in a fresh directory.
fn simulated(seconds: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trial");
    let sim = bin()
        .args(["simulate", "--duration", seconds, "--seed", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    (dir, out)
}

#[test]
fn simulate_refuses_to_overwrite_a_capture_without_force() {
    let (_dir, out) = simulated("2");
    let before = std::fs::read(out.join("imu.bin")).unwrap();
    let again = bin()
        .args(["simulate", "--duration", "3", "--seed", "4", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(1));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains(&format!("--out {}: exists", out.display())) && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("imu.bin")).unwrap(), before);
    let forced = bin()
        .args([
            "simulate",
            "--duration",
            "3",
            "--seed",
            "4",
            "--force",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(forced.status.success());
    assert!(std::fs::read(out.join("imu.bin")).unwrap().len() > before.len());
}

#[test]
fn replay_into_a_closed_pipe_ends_quietly() {
    let (_dir, out) = simulated("5");
    let mut child = bin()
        .arg("replay")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes before the first line is written (`replay … | head -0`).
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(err.is_empty(), "{err}");
    // Ended by SIGPIPE, as a Unix filter is, or exited 0: never a panic (101).
    use std::os::unix::process::ExitStatusExt;
    assert!(
        done.status.signal() == Some(libc::SIGPIPE) || done.status.success(),
        "{:?}",
        done.status
    );
}

#[test]
fn replay_and_report_take_the_daemons_configuration() {
    let (dir, out) = simulated("5");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/config/attituded.toml");
    let rep = bin()
        .arg("replay")
        .arg(&out)
        .args(["--config", config])
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stderr)
    );
    let svg = dir.path().join("fig.svg");
    let report = bin()
        .arg("report")
        .arg(&out)
        .args(["--config", config, "--out"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    // A daemon file's estimator keys are checked as the daemon checks them.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "vehicle = \"boat\"\n[estimator]\ngravity_mps2 = 1.0\n",
    )
    .unwrap();
    let rep = bin()
        .arg("replay")
        .arg(&out)
        .arg("--config")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(rep.status.code(), Some(2));
    let err = String::from_utf8_lossy(&rep.stderr);
    assert!(err.contains("key `estimator.gravity_mps2`"), "{err}");
}

#[test]
fn run_help_lists_the_imu_formats() {
    for flag in ["-h", "--help"] {
        let out = bin().args(["run", flag]).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let shown = if flag == "-h" {
            text.contains("[possible values: a, c]")
        } else {
            text.contains("a: KVH format A") && text.contains("c: KVH format C")
        };
        assert!(shown, "{flag}:\n{text}");
    }
    let out = bin().args(["run", "--imu-format", "b"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("[possible values: a, c]"), "{err}");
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

/// `--version` names the crate version and the commit the binary was built from: the
/// checkout's HEAD where there is one, else "unknown" (or what `ATTITUDED_COMMIT` said at
/// build time).
#[test]
fn version_names_the_commit_it_was_built_from() {
    let out = bin().arg("--version").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let head = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let commit = std::env::var("ATTITUDED_COMMIT")
        .ok()
        .or(head)
        .unwrap_or_else(|| "unknown".into());
    assert_eq!(
        text,
        format!("attituded {} ({commit})", env!("CARGO_PKG_VERSION"))
    );
}

/// `demo --no-daemon` keeps a device's time whether or not anything reads its ports: it ends
/// after --duration / --speed s and says which port nobody read (before, a full pty buffer
/// blocked it for ever). The command it prints names the GNSS port it feeds.
#[test]
fn demo_without_a_daemon_ends_on_time_and_says_which_port_nobody_read() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let mut child = bin()
            .args(["demo", "--no-daemon", "--duration", "4", "--speed", "2"])
            .arg("--link-dir")
            .arg(dir.path())
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        let status = loop {
            if let Some(st) = child.try_wait().unwrap() {
                break st;
            }
            if t0.elapsed() > std::time::Duration::from_secs(30) {
                let _ = child.kill();
                panic!("demo --no-daemon --duration 4 --speed 2 still feeding after 30 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let out = child.wait_with_output().unwrap();
        assert!(status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (
            t0.elapsed(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let (took, text) = run(&[]);
    assert!(took.as_secs_f64() >= 2.0, "ended early: {took:?}\n{text}");
    let imu = dir.path().join("imu");
    assert!(
        text.contains(&format!("demo: nothing reads imu ({})", imu.display())),
        "{text}"
    );
    let gnss = format!("--gnss-port {}", dir.path().join("gnss").display());
    assert!(text.contains(&gnss), "{text}");
    let done = text.lines().find(|l| l.starts_with("done: ")).unwrap();
    assert!(
        done.contains("imu: ") && done.contains("dropped (nothing read them)"),
        "{done}"
    );
    let gnss_bytes: u64 = done
        .split(" GNSS bytes")
        .next()
        .and_then(|head| head.rsplit(' ').next())
        .unwrap()
        .parse()
        .unwrap_or_else(|e| panic!("{done}: {e}"));
    assert!(gnss_bytes > 1000, "{done}");
    // Without GNSS: no GNSS bytes, and the printed command runs unaided.
    let (_, text) = run(&["--no-gnss"]);
    assert!(
        text.contains("--no-gnss") && !text.contains("--gnss-port"),
        "{text}"
    );
    let done = text.lines().find(|l| l.starts_with("done: ")).unwrap();
    assert!(!done.contains("GNSS"), "{done}");
}

/// A tuning file with a key the estimator does not have is refused by its name before a trial
/// runs or is announced (the grid's header used to come first), and `--warm-file`, which runs
/// the defaults, refuses a tuning it would not use.
#[test]
fn sweep_names_a_bad_tuning_key_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "speed_rw_most = 0.2\n").unwrap();
    let out = bin()
        .args(["sweep", "--short", "--duration", "20", "--ins"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("unknown field `speed_rw_most`"), "{err}");
    assert!(
        !err.contains("trials of"),
        "announced before refusing: {err}"
    );
    let out = bin()
        .args(["sweep", "--short", "--warm-file", "0.1", "--ins"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("--ins") && err.contains("--warm-file"),
        "{err}"
    );
}

/// `sweep` prints its tables for a person; the JSON of every trial (tens of kB on one line)
/// only with `--json`, last.
#[test]
fn sweep_prints_tables_and_the_json_line_only_when_asked() {
    let run = |json: bool| {
        let mut c = bin();
        c.args(["sweep", "--short", "--duration", "20", "--threads", "2"]);
        if json {
            c.arg("--json");
        }
        let out = c.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let plain = run(false);
    assert!(plain.lines().any(|l| l.starts_with("| ")), "{plain}");
    assert!(
        !plain.lines().any(|l| l.starts_with('{')),
        "a JSON line without --json"
    );
    let with = run(true);
    let last = with.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    assert_eq!(v["results"].as_array().unwrap().len(), 16, "{last:.200}");
    // The same tables before it.
    let tables = |t: &str| t.lines().filter(|l| l.starts_with("| ")).count();
    assert_eq!(tables(&with), tables(&plain));
}
