//! Warm start across restarts, on the built daemon with pty sensors: a converged daemon is
//! killed with SIGKILL mid-trial and restarted on the same state directory while the boat
//! keeps moving (the feed resumes at the sim time where it stopped); a corrupt file and a
//! file from another installation give a cold start that status counts and the log names.

use std::ffi::OsStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use attituded::daemon::persist::state_file::{FILE_NAME, path_in};
use attituded::estimator::{BiasBelief, FilterKind};
use attituded::state::{Installation, StateFile};
use attituded::tools::sim::{Chunk, SimConfig};
use serde_json::Value;

use crate::fixture::{Daemon, Msg, Sensors, Subscriber, config_for, free_port, outs, simulate};

use crate::fixture::keys;
use attituded::contract::Topic;

fn arr3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("array");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn imu_t(m: &Msg) -> f64 {
    m.json["imu_time_s"].as_f64().unwrap_or(0.0)
}

/// A feed that can be stopped, remembering the sim time of the last chunk it wrote.
struct Feed {
    stop: Arc<AtomicBool>,
    last_t: Arc<AtomicU64>,
    handle: std::thread::JoinHandle<()>,
}

impl Feed {
    fn start(chunks: Vec<Chunk>, sensors: &Sensors, speed: f64) -> Self {
        let imu = sensors.imu.as_ref().unwrap().master().try_clone().unwrap();
        let compass = sensors.compass.master().try_clone().unwrap();
        let gnss = sensors.gnss.master().try_clone().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let last_t = Arc::new(AtomicU64::new(f64::NAN.to_bits()));
        let (s, l) = (stop.clone(), last_t.clone());
        let handle = std::thread::spawn(move || {
            attituded::stream::feeder::feed(
                chunks,
                &outs(&imu, &compass, &gnss),
                speed,
                &s,
                |c, _| l.store(c.t_s.to_bits(), Ordering::Relaxed),
            )
            .unwrap();
        });
        Self {
            stop,
            last_t,
            handle,
        }
    }

    /// Stops the feed; the sim time of the last chunk written.
    fn stop(self) -> f64 {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().unwrap();
        f64::from_bits(self.last_t.load(Ordering::Relaxed))
    }
}

/// A daemon on `sensors` with a fresh zenoh port, its subscriber, both ports open.
fn start(
    sensors: &Sensors,
    edit: impl FnOnce(&mut attituded::daemon::config::Config),
    args: &[&OsStr],
    env: &[(&str, String)],
) -> (Daemon, Subscriber) {
    let port = free_port();
    let mut cfg = config_for(sensors, port);
    edit(&mut cfg);
    let path = sensors.dir.path().join(format!("attituded-{port}.toml"));
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let daemon = Daemon::spawn(&path, args, env);
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    (daemon, sub)
}

/// A state file of `belief` learnt with `cfg`'s installation and written 5 s ago.
fn written_5_s_ago(belief: BiasBelief, cfg: &attituded::daemon::config::Config) -> StateFile {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    StateFile::new(
        belief,
        Installation::of(&cfg.vehicle, cfg.imu.format, &cfg.estimator),
        now - 5.0,
        60.0,
        61.0,
    )
}

fn last_status(sub: &Subscriber) -> Value {
    sub.of(Topic::Status).last().expect("a status").json.clone()
}

#[test]
fn kill_9_and_restart_on_a_moving_boat_starts_warm() {
    kill_9_and_restart_starts_warm(FilterKind::Report);
}

/// The same with the inertial navigator: its bias goes to the state file and comes back.
#[test]
fn kill_9_and_restart_starts_the_navigator_warm() {
    kill_9_and_restart_starts_warm(FilterKind::Ins);
}

fn kill_9_and_restart_starts_warm(filter: FilterKind) {
    let sensors = Sensors::new();
    let state = tempfile::tempdir().unwrap();
    let dir_arg = [OsStr::new("--state-dir"), state.path().as_os_str()];
    let sim = SimConfig {
        seed: 21,
        duration_s: 200.0,
        ..SimConfig::default()
    };
    let truth = sim.gyro_bias_dps;
    let (chunks, _) = simulate(sim);

    // First run: cold (no file yet), fed at 5× until converged for 10 s of IMU time with at
    // least two writes (one at convergence, one 10 s later).
    let (mut first, sub) = start(&sensors, |c| c.estimator.filter = filter, &dir_arg, &[]);
    let feed = Feed::start(chunks.clone(), &sensors, 5.0);
    sub.wait_for(
        Duration::from_secs(40),
        "converged for 10 s and two state writes",
        |m| {
            let conv = m
                .iter()
                .find(|m| m.is(Topic::GyroBias) && m.json["converged"] == true)
                .map(imu_t);
            let writes = m
                .iter()
                .rev()
                .find(|m| m.is(Topic::Status))
                .and_then(|m| m.json["state"]["writes"].as_u64())
                .unwrap_or(0);
            let now = m
                .iter()
                .rev()
                .find(|m| m.is(Topic::GyroBias))
                .map_or(0.0, imu_t);
            conv.is_some_and(|c| now >= c + 10.5) && writes >= 2
        },
    );
    let st = last_status(&sub);
    assert_eq!(st["state"]["loaded"], false, "{st}");
    assert_eq!(st["state"]["cold_start_reason"], "no_file", "{st}");
    assert_eq!(st["state"]["cold_starts"], 0, "{st}");
    assert_eq!(st["state"]["write_errors"], 0, "{st}");
    assert!(
        first.stderr().contains("no state file"),
        "{}",
        first.stderr()
    );
    let converged_at = sub
        .of(Topic::GyroBias)
        .iter()
        .find(|m| m.json["converged"] == true)
        .map(imu_t)
        .unwrap();

    // The crash: no shutdown write. The feed stops first (a pty nobody reads fills up and
    // blocks the writer) and resumes after the restart at the sim time where it stopped.
    let t_kill = feed.stop();
    let killed = first.kill9();
    assert!(!killed.success());
    let down = Instant::now();
    drop(sub);
    let file = std::fs::read_to_string(path_in(state.path())).unwrap();
    let saved = StateFile::parse(&file).unwrap();
    println!(
        "first run converged at imu {converged_at:.1} s; killed at sim {t_kill:.1} s; file bias {:?} σ {:?}",
        saved.bias_dps, saved.std_dps
    );

    // Second run on the same state directory, fed from where the feed stopped.
    let (mut second, sub) = start(&sensors, |c| c.estimator.filter = filter, &dir_arg, &[]);
    let rest: Vec<Chunk> = chunks.into_iter().filter(|c| c.t_s > t_kill).collect();
    let fed = Instant::now();
    let feed = Feed::start(rest, &sensors, 5.0);
    sub.wait_for(Duration::from_secs(10), "gyro_bias at 8 s", |m| {
        m.iter().any(|m| m.is(Topic::GyroBias) && imu_t(m) >= 8.0)
    });
    // On probation the loaded bias is not written back; once the cold shadow has vouched for
    // it (it knows the bias to 0.02 deg/s), it is.
    let early = last_status(&sub);
    assert_eq!(early["state"]["writes"], 0, "{early}");
    let t_early = imu_t(sub.of(Topic::GyroBias).last().expect("gyro_bias"));
    sub.wait_for(
        Duration::from_secs(40),
        "a state write after the probation",
        |m| {
            m.iter()
                .rev()
                .find(|m| m.is(Topic::Status))
                .and_then(|m| m.json["state"]["writes"].as_u64())
                .is_some_and(|w| w >= 1)
        },
    );
    let written_by = imu_t(sub.of(Topic::GyroBias).last().expect("gyro_bias"));
    println!("restart: nothing written by imu {t_early:.1} s, written again by {written_by:.1} s");
    feed.stop();
    let biases: Vec<Msg> = sub
        .of(Topic::GyroBias)
        .into_iter()
        .filter(|m| imu_t(m) <= 8.0)
        .collect();
    let first_msg = &biases[0].json;
    let b = arr3(&first_msg["bias_dps"]);
    let err: Vec<f64> = (0..3).map(|i| b[i] - truth[i]).collect();
    println!(
        "restart: {:.1} s host from kill to the second feed; first gyro_bias at imu {:.3} s: bias {b:?}, error {err:?} deg/s, σ {}, converged {}",
        (fed - down).as_secs_f64(),
        imu_t(&biases[0]),
        first_msg["std_dps"],
        first_msg["converged"]
    );
    for (i, e) in err.iter().enumerate() {
        assert!(
            e.abs() <= 0.05,
            "axis {i}: first bias {b:?} vs truth {truth:?}"
        );
    }
    // On probation the loaded bias is right but not yet vouched for: never `converged`, its
    // σ covering the cold shadow (which cannot tell it from another yet), so at least its
    // error.
    for m in &biases {
        let b = arr3(&m.json["bias_dps"]);
        let sd = arr3(&m.json["std_dps"]);
        assert_eq!(m.json["converged"], false, "{}", m.json);
        for i in 0..3 {
            assert!((b[i] - truth[i]).abs() <= 0.05, "{}", m.json);
            assert!(sd[i] >= (b[i] - truth[i]).abs(), "{}", m.json);
        }
    }
    // The attitude is `converged` once the shadow's σ is within the status's limits: within
    // 30 s of IMU time (19-23 s with the report's filter here, 16 s with the navigator),
    // where the cold first run took until `converged_at` (41 s and 33 s).
    let attitude_converged = sub
        .of(Topic::Attitude)
        .iter()
        .find(|m| m.json["status"] == "converged")
        .map(imu_t)
        .expect("attitude converged after the restart");
    println!(
        "restart: attitude converged at imu {attitude_converged:.1} s, the cold run's bias at {converged_at:.1} s"
    );
    assert!(
        attitude_converged <= 30.0 && attitude_converged + 5.0 < converged_at,
        "attitude converged at imu {attitude_converged}, cold at {converged_at}"
    );

    let st = last_status(&sub);
    assert_eq!(st["filter"]["warm_starts"], 1, "{st}");
    assert_eq!(st["state"]["loaded"], true, "{st}");
    assert_eq!(st["state"]["cold_start_reason"], Value::Null, "{st}");
    assert_eq!(st["state"]["cold_starts"], 0, "{st}");
    assert!(st["state"]["loaded_age_s"].as_f64().unwrap() < 30.0, "{st}");
    let log = second.stderr();
    assert!(log.contains("warm start from"), "{log}");
    assert!(log.contains(FILE_NAME), "{log}");
    // Its figures are rounded to what they mean (they came with 16 digits): at most 4 decimals.
    let line = log
        .lines()
        .find(|l| l.contains("warm start from") && l.contains("gyro bias"))
        .unwrap_or_else(|| panic!("{log}"));
    // (After the log's own timestamp, which has its microseconds.)
    let line = &line[line.find("gyro bias").unwrap()..];
    let longest = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter_map(|w| w.split_once('.').map(|(_, frac)| frac.len()))
        .max()
        .unwrap_or(0);
    assert!(longest <= 4, "{line}");

    // SIGTERM: the shutdown write replaces the file.
    let writes_before = st["state"]["writes"].as_u64().unwrap();
    let (exit, _) = second.terminate();
    assert!(exit.success(), "{exit:?}");
    let after = StateFile::parse(&std::fs::read_to_string(path_in(state.path())).unwrap()).unwrap();
    assert!(after.written_unix_s > saved.written_unix_s);
    assert!(
        second.stderr().contains("bias written at shutdown"),
        "{} (writes before SIGTERM {writes_before})",
        second.stderr()
    );
}

#[test]
fn corrupt_state_file_is_a_counted_cold_start() {
    let sensors = Sensors::new();
    let state = tempfile::tempdir().unwrap();
    std::fs::write(path_in(state.path()), b"\x00\x9f\xffgarbage = [").unwrap();
    // The directory from systemd's $STATE_DIRECTORY (no flag, no config key).
    let env = [("STATE_DIRECTORY", state.path().display().to_string())];
    let (mut daemon, sub) = start(&sensors, |_| {}, &[], &env);
    let st = last_status(&sub);
    assert_eq!(
        st["state"]["dir"],
        state.path().display().to_string(),
        "{st}"
    );
    assert_eq!(st["state"]["loaded"], false, "{st}");
    assert_eq!(st["state"]["cold_start_reason"], "corrupt", "{st}");
    assert_eq!(st["state"]["cold_starts"], 1, "{st}");
    assert!(daemon.running(), "the daemon must start anyway");
    let log = daemon.stderr();
    let file = path_in(state.path()).display().to_string();
    assert!(
        log.contains(&format!("cold start: state file {file}: not a state file")),
        "{log}"
    );
}

#[test]
fn state_file_of_another_installation_is_a_counted_cold_start() {
    let sensors = Sensors::new();
    let state = tempfile::tempdir().unwrap();
    // A good, fresh file learnt with the example's installation...
    let example = config_for(&sensors, 1);
    let rec = written_5_s_ago(
        BiasBelief {
            bias_dps: [0.5, -0.7, 0.9],
            std_dps: [0.01; 3],
        },
        &example,
    );
    std::fs::write(path_in(state.path()), rec.to_text().unwrap()).unwrap();
    // ...read by a daemon whose IMU was moved.
    let dir_arg = [OsStr::new("--state-dir"), state.path().as_os_str()];
    let (daemon, sub) = start(
        &sensors,
        |c| c.estimator.lever_arm_m = [0.6, 0.0, -0.3],
        &dir_arg,
        &[],
    );
    let st = last_status(&sub);
    assert_eq!(st["state"]["cold_start_reason"], "installation", "{st}");
    assert_eq!(st["state"]["cold_starts"], 1, "{st}");
    assert_eq!(st["state"]["loaded"], false, "{st}");
    let detail = st["state"]["cold_start_detail"].as_str().unwrap();
    assert!(detail.contains("lever_arm_m"), "{detail}");
    assert!(
        daemon
            .stderr()
            .contains("different installation: lever_arm_m"),
        "{}",
        daemon.stderr()
    );
    // The same file with the example's own lever arm is used (the key really was the cause).
    drop((daemon, sub));
    let (daemon, sub) = start(&sensors, |_| {}, &dir_arg, &[]);
    let st = last_status(&sub);
    assert_eq!(st["state"]["loaded"], true, "{st}");
    drop(daemon);
}

/// A state file whose roll bias is 0.2 deg/s wrong with a small σ (edited, or the gyro
/// changed): the daemon starts warm from it, and does not write that bias back while it is on
/// probation. Before, it was written at the start and every 10 s until the rejection.
#[test]
fn a_warm_bias_on_probation_is_not_written_back() {
    let sensors = Sensors::new();
    let state = tempfile::tempdir().unwrap();
    let example = config_for(&sensors, 1);
    let sim = SimConfig {
        seed: 22,
        duration_s: 60.0,
        ..SimConfig::default()
    };
    let mut wrong = sim.gyro_bias_dps;
    wrong[0] += 0.2;
    let rec = written_5_s_ago(
        BiasBelief {
            bias_dps: wrong,
            std_dps: [0.003; 3],
        },
        &example,
    );
    let path = path_in(state.path());
    std::fs::write(&path, rec.to_text().unwrap()).unwrap();
    let dir_arg = [OsStr::new("--state-dir"), state.path().as_os_str()];
    let (chunks, _) = simulate(sim);
    let (daemon, sub) = start(&sensors, |_| {}, &dir_arg, &[]);
    let feed = Feed::start(chunks, &sensors, 5.0);
    sub.wait_for(Duration::from_secs(40), "the warm bias rejected", |m| {
        m.iter()
            .rev()
            .find(|m| m.is(Topic::Status))
            .is_some_and(|m| m.json["filter"]["warm_start_rejected"] == 1)
    });
    let rejected = sub
        .of(Topic::Status)
        .into_iter()
        .find(|m| m.json["filter"]["warm_start_rejected"] == 1)
        .expect("a status after the rejection");
    let st = &rejected.json;
    println!(
        "rejected by imu {:.1} s; writes until then {}",
        imu_t(&rejected),
        st["state"]["writes"]
    );
    assert_eq!(st["filter"]["warm_starts"], 1, "{st}");
    assert_eq!(st["state"]["cold_start_reason"], "rejected", "{st}");
    assert_eq!(st["state"]["writes"], 0, "{st}");
    let on_disk = StateFile::parse(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(on_disk.bias_dps, wrong, "the file is as it was");
    feed.stop();
    drop((daemon, sub));
}
