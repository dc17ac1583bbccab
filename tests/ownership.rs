//! Key ownership on the boat (config/zenoh/boat-*.json5): the committed boat-router.json5 run as
//! an in-process zenoh router on a loopback port, the built daemon a client of it with the
//! committed boat-attituded.json5 (user "attituded"), and clients with the committed
//! boat-reader.json5 (user "reader"): a subscriber, and an outsider that forges an attitude,
//! puts a `{}` and a non-JSON status, deletes, puts on wildcards, holds liveliness tokens and
//! answers queries on the daemon's prefix. With the ACL none of the outsider's messages reaches
//! the subscriber, a `get`, a liveliness query or the router itself, while the daemon's do; with
//! the same router and only `access_control.enabled` set to false, all of them get through.
//! `attituded monitor` on both: the daemon's id and its token's shown, the forgery flagged and
//! never shown as converged.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use attituded::daemon::config::ZenohSection;
use attituded::tools::sim::SimConfig;
use serde_json::{Value, json};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::fixture::{
    Daemon, Got, Recorder, Sensors, config_for, feed_in_background, free_port, simulate,
};

use crate::fixture::keys;
use attituded::contract::Topic;
const ROUTER_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/boat-router.json5"
);
const DAEMON_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/boat-attituded.json5"
);
const READER_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/boat-reader.json5"
);
/// The endpoint the committed client files connect to.
const SHIPPED_ENDPOINT: &str = "tcp/127.0.0.1:7447";

fn set(c: &mut zenoh::Config, key: &str, v: Value) {
    c.insert_json5(key, &v.to_string())
        .unwrap_or_else(|e| panic!("{key} = {v}: {e}"));
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// A string no other test run produces.
fn nonce() -> String {
    format!(
        "{:x}{:x}",
        std::process::id(),
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    )
}

/// A committed client file with its password placeholder and endpoint replaced, written to `out`.
fn shipped_client_file(file: &str, placeholder: &str, password: &str, port: u16, out: &Path) {
    let mut text = std::fs::read_to_string(file).unwrap();
    for (from, to) in [
        (format!("\"{placeholder}\""), json!(password)),
        (
            format!("\"{SHIPPED_ENDPOINT}\""),
            json!(format!("tcp/127.0.0.1:{port}")),
        ),
    ] {
        assert_eq!(text.matches(&from).count(), 1, "{from} in {file}");
        text = text.replace(&from, &to.to_string());
    }
    std::fs::write(out, text).unwrap();
    zenoh::Config::from_file(out).unwrap();
}

/// The committed router file with the listening endpoint and the dictionary path replaced, and
/// with the ACL or (`acl` false) with `access_control.enabled` false and nothing else changed.
fn router_config(users: &Path, port: u16, acl: bool) -> zenoh::Config {
    let mut c = zenoh::Config::from_file(ROUTER_FILE).unwrap();
    set(
        &mut c,
        "listen/endpoints",
        json!([format!("tcp/127.0.0.1:{port}")]),
    );
    set(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        json!(users),
    );
    if !acl {
        set(&mut c, "access_control/enabled", json!(false));
    }
    c
}

/// A client of the router with a user and password of the test's choosing (None: none).
fn client_config(port: u16, user: Option<(&str, &str)>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", json!("client"));
    set(
        &mut c,
        "connect/endpoints",
        json!([format!("tcp/127.0.0.1:{port}")]),
    );
    set(&mut c, "listen/endpoints", json!([]));
    set(&mut c, "scouting/multicast/enabled", json!(false));
    if let Some((u, p)) = user {
        set(&mut c, "transport/auth/usrpwd/user", json!(u));
        set(&mut c, "transport/auth/usrpwd/password", json!(p));
    }
    c
}

fn json_of(g: &Got) -> Option<Value> {
    serde_json::from_str(&g.text).ok()
}

/// The router, the daemon (a client of it, ports open, 4 s of trial fed), and a reader.
struct Rig {
    dir: tempfile::TempDir,
    port: u16,
    reader_pw: String,
    router: zenoh::Session,
    /// What reached the router itself (what passed its ingress rules).
    at_router: Recorder,
    _sensors: Sensors,
    daemon: Daemon,
    reader: zenoh::Session,
    at_reader: Recorder,
    /// The daemon's zenoh id, from its status.
    daemon_zid: String,
}

impl Rig {
    fn start(acl: bool) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let (daemon_pw, reader_pw) = (format!("d{}", nonce()), format!("r{}", nonce()));
        let users = dir.path().join("boat-users.txt");
        std::fs::write(
            &users,
            format!("attituded:{daemon_pw}\nreader:{reader_pw}\n"),
        )
        .unwrap();
        let port = free_port();
        let router = zenoh::open(router_config(&users, port, acl))
            .wait()
            .unwrap();
        let at_router = Recorder::new(&router, "**");

        let daemon_file = dir.path().join("boat-attituded.json5");
        shipped_client_file(
            DAEMON_FILE,
            "CHANGE-ME-ATTITUDED",
            &daemon_pw,
            port,
            &daemon_file,
        );
        // The committed reader file, password and endpoint replaced (the monitor's too).
        let reader_file = dir.path().join("boat-reader.json5");
        shipped_client_file(
            READER_FILE,
            "CHANGE-ME-READER",
            &reader_pw,
            port,
            &reader_file,
        );

        // The daemon as docs/deployment.md §3 deploys it: [zenoh] names the file and nothing else.
        let sensors = Sensors::new();
        let mut cfg = config_for(&sensors, 0);
        // The IMU stays open until it is fed, however late the "ports open" status reaches the
        // reader on a loaded machine (a silent IMU is reopened, and an open flushes the port).
        cfg.imu.silence_timeout_s = 60.0;
        cfg.zenoh = ZenohSection {
            config_file: Some(daemon_file),
            ..ZenohSection::default()
        };
        let daemon = Daemon::start(&cfg, sensors.dir.path());
        let reader = zenoh::open(zenoh::Config::from_file(&reader_file).unwrap())
            .wait()
            .unwrap();
        let at_reader = Recorder::new(&reader, &keys().all());
        at_reader.wait_for(
            Duration::from_secs(20),
            "a status with both ports open at the reader",
            |m| {
                m.iter()
                    .filter_map(json_of)
                    .any(|v| v["imu"]["state"] == "open" && v["compass"]["state"] == "open")
            },
        );
        let daemon_zid = at_reader
            .of(Topic::Status)
            .iter()
            .filter_map(json_of)
            .find_map(|v| v["zid"].as_str().map(str::to_string))
            .expect("the daemon's status names no zid");
        let (chunks, _) = simulate(SimConfig {
            seed: 5,
            duration_s: 4.0,
            ..SimConfig::default()
        });
        feed_in_background(
            chunks,
            sensors.imu.as_ref().unwrap(),
            &sensors.compass,
            &sensors.gnss,
            4.0,
        )
        .join()
        .unwrap();
        at_reader.wait_for(
            Duration::from_secs(10),
            "the daemon's attitude at 3.9 s at the reader",
            |m| {
                m.iter()
                    .filter(|g| g.is(Topic::Attitude))
                    .filter_map(json_of)
                    .any(|v| v["imu_time_s"].as_f64().unwrap_or(0.0) >= 3.9)
            },
        );
        Rig {
            dir,
            port,
            reader_pw,
            router,
            at_router,
            _sensors: sensors,
            daemon,
            reader,
            at_reader,
            daemon_zid,
        }
    }

    /// An outsider: a client that authenticates as a reader (it knows that password).
    fn outsider(&self) -> zenoh::Session {
        zenoh::open(client_config(self.port, Some(("reader", &self.reader_pw))))
            .wait()
            .unwrap()
    }

    /// The replies of a `get` on the prefix at the reader: key and payload.
    fn get(&self) -> Vec<(String, String)> {
        self.reader
            .get(keys().all())
            // Every reply, not one per key: the outsider's must not hide behind the daemon's.
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap()
            .iter()
            .filter_map(|r| {
                r.result().ok().map(|s| {
                    (
                        s.key_expr().as_str().to_string(),
                        String::from_utf8_lossy(&s.payload().to_bytes()).into_owned(),
                    )
                })
            })
            .collect()
    }

    /// The liveliness tokens under `{prefix}/alive` the reader sees.
    fn tokens(&self) -> Vec<String> {
        let mut keys: Vec<String> = self
            .reader
            .liveliness()
            .get(keys().alive_all())
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap()
            .iter()
            .filter_map(|r| r.result().ok().map(|s| s.key_expr().as_str().to_string()))
            .collect();
        keys.sort();
        keys
    }

    fn monitor(&self) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_attituded"));
        // Run where the file is, so that the title shows its name and the mode in full.
        c.args(["monitor", "--zenoh-config", "boat-reader.json5"])
            .current_dir(self.dir.path())
            .env_remove("RUST_LOG")
            .env("NO_COLOR", "1")
            .stdin(Stdio::null());
        c
    }
}

/// What the outsider keeps declared while the test looks.
struct Forgery {
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
    _queryable: zenoh::query::Queryable<()>,
    /// UNIX time after the last message was sent.
    done_unix_s: f64,
}

/// A forged attitude: roll +45°, "converged", no zid.
fn forged_attitude(nonce: &str) -> String {
    json!({
        "imu_time_s": 1.0, "time_unix_s": unix_now(), "roll_deg": 45.0, "pitch_deg": 0.0,
        "yaw_deg": 90.0, "rate_dps": [0.0, 0.0, 0.0], "std_deg": [0.01, 0.01, 0.01],
        "status": "converged", "probe": nonce,
    })
    .to_string()
}

/// Everything an outsider can try on the daemon's prefix.
fn forge(s: &zenoh::Session, nonce: &str) -> Forgery {
    let k = |suffix: &str| format!("{}/{suffix}", keys().prefix());
    let tokens = [k("alive"), k(&format!("alive/{nonce}"))]
        .into_iter()
        .map(|key| s.liveliness().declare_token(key).wait().unwrap())
        .collect();
    let reply = json!({ "probe": nonce, "roll_deg": 45.0 }).to_string();
    let queryable = s
        .declare_queryable(keys().all())
        .callback(move |q| {
            let _ = q.reply(keys().topic(Topic::Attitude), reply.clone()).wait();
        })
        .wait()
        .unwrap();
    for _ in 0..10 {
        s.put(k("attitude"), forged_attitude(nonce)).wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    s.put(k("status"), "{}").wait().unwrap();
    s.put(k("status"), format!("not json {nonce}"))
        .wait()
        .unwrap();
    s.put(k("gyro_bias"), json!({ "probe": nonce }).to_string())
        .wait()
        .unwrap();
    for wild in [k("*"), "umv/**".to_string()] {
        s.put(wild, json!({ "probe": nonce }).to_string())
            .wait()
            .unwrap();
    }
    s.delete(k("attitude")).wait().unwrap();
    Forgery {
        _tokens: tokens,
        _queryable: queryable,
        done_unix_s: unix_now(),
    }
}

fn open_fails(what: &str, c: zenoh::Config) {
    let t0 = Instant::now();
    assert!(zenoh::open(c).wait().is_err(), "{what}: the session opened");
    assert!(
        t0.elapsed() < Duration::from_secs(15),
        "{what}: took {:?}",
        t0.elapsed()
    );
}

/// Puts a forged attitude, `{}` and a non-JSON status every 50 ms until dropped.
struct Forger {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Forger {
    fn start(s: zenoh::Session, nonce: String) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            while !flag.load(Ordering::Relaxed) {
                let _ = s
                    .put(keys().topic(Topic::Attitude), forged_attitude(&nonce))
                    .wait();
                let _ = s.put(keys().topic(Topic::Status), "{}").wait();
                let _ = s
                    .put(keys().topic(Topic::Status), format!("not json {nonce}"))
                    .wait();
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = s.close().wait();
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Forger {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Kills the child if a test fails half-way.
struct Reap(Option<Child>);

impl Drop for Reap {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `monitor --once`: its snapshot. The rig's feed has ended, so the daemon's attitude is
/// current for a second and stale after: the exit must agree with the screen's STALE mark (0
/// or 3), never be 1 (nothing came). What a forger sends while the daemon is silent must not
/// make the attitude current.
fn once(rig: &Rig) -> String {
    let out = rig
        .monitor()
        .args(["--once", "--timeout", "10"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let err = String::from_utf8_lossy(&out.stderr);
    let stale = line(&text, "ATTITUDE").contains("STALE");
    let expected = if stale { 3 } else { 0 };
    assert_eq!(out.status.code(), Some(expected), "{err}\n{text}");
    assert_eq!(err.contains("the attitude is STALE"), stale, "{err}");
    text
}

fn line<'a>(screen: &'a str, start: &str) -> &'a str {
    screen
        .lines()
        .find(|l| l.starts_with(start))
        .unwrap_or_else(|| panic!("no line starting {start:?} in\n{screen}"))
}

/// A forged roll of +45° must never be shown as a converged attitude.
fn assert_forgery_not_converged(screen: &str) {
    let roll = line(screen, "roll");
    if roll.contains("+45.000") {
        assert!(
            !line(screen, "ATTITUDE").contains("converged"),
            "a forged attitude shown as converged:\n{screen}"
        );
    }
}

#[test]
fn acl_router_lets_only_the_daemon_publish_on_its_prefix() {
    let rig = Rig::start(true);
    let zid = rig.daemon_zid.clone();
    eprintln!("ownership: daemon zid {zid}");

    // Sessions without the router's user/password are refused before any message.
    open_fails("no user", client_config(rig.port, None));
    open_fails(
        "wrong password",
        client_config(rig.port, Some(("attituded", "guess"))),
    );

    let nonce = nonce();
    let outsider = rig.outsider();
    let forgery = forge(&outsider, &nonce);
    // Two statuses the daemon published after the outsider's last message: had the outsider's
    // reached the router, they would be in by now (it handled them first).
    rig.at_reader.wait_for(
        Duration::from_secs(10),
        "two daemon statuses after the forgery",
        |m| {
            m.iter()
                .filter(|g| g.is(Topic::Status))
                .filter_map(json_of)
                .filter(|v| v["time_unix_s"].as_f64().unwrap_or(0.0) > forgery.done_unix_s)
                .count()
                >= 2
        },
    );
    for (who, rec) in [("reader", &rig.at_reader), ("router", &rig.at_router)] {
        let got = rec.all();
        for g in &got {
            assert!(
                !g.text.contains(&nonce),
                "the outsider's {} reached the {who}: {}",
                g.key,
                g.text
            );
            assert_ne!(g.kind, SampleKind::Delete, "a delete reached the {who}");
            let v = json_of(g)
                .unwrap_or_else(|| panic!("{who} got a non-JSON payload on {}: {}", g.key, g.text));
            assert_eq!(v["zid"], json!(zid), "{who}: {} from another zid", g.key);
        }
        let keys = |suffix: &str| got.iter().filter(|g| g.key.ends_with(suffix)).count();
        let bytes = |suffix: &str| {
            let of: Vec<usize> = got
                .iter()
                .filter(|g| g.key.ends_with(suffix))
                .map(|g| g.text.len())
                .collect();
            of.iter().sum::<usize>() / of.len().max(1)
        };
        eprintln!(
            "ownership: mean payload bytes at the {who}: attitude {}, telemetry {}, status {}",
            bytes("/attitude"),
            bytes("/telemetry"),
            bytes("/status")
        );
        eprintln!(
            "ownership: the {who} got {} attitude, {} status, {} in all, none of the outsider's",
            keys("/attitude"),
            keys("/status"),
            got.len()
        );
        assert!(
            keys("/attitude") >= 100 && keys("/status") >= 3,
            "{who}: {} attitude, {} status",
            keys("/attitude"),
            keys("/status")
        );
    }

    // A get reaches the daemon's queryable alone, a liveliness query the daemon's tokens alone.
    let replies = rig.get();
    for k in ["attitude", "gyro_bias", "status", "telemetry"] {
        assert!(
            replies
                .iter()
                .any(|(key, _)| *key == format!("{}/{k}", keys().prefix())),
            "{k} missing from the get: {replies:?}"
        );
    }
    for (key, text) in &replies {
        let v: Value = serde_json::from_str(text).unwrap_or_else(|_| panic!("{key}: {text}"));
        assert_eq!(v["zid"], json!(zid), "reply on {key}: {text}");
    }
    assert_eq!(rig.tokens(), vec![keys().alive(), keys().alive_id(&zid)]);

    // The monitor, a reader too: the daemon's id from its data and its token, nothing bad.
    let screen = once(&rig);
    println!("{screen}");
    assert!(
        screen.starts_with("attituded monitor  umv/umv1/nav  via boat-reader.json5 (client)"),
        "{screen}"
    );
    let from = line(&screen, "from");
    assert!(from.contains(&zid), "{from}");
    assert!(from.contains("token and data"), "{from}");
    let payloads = line(&screen, "payloads");
    assert!(payloads.contains("bad 0   foreign 0"), "{payloads}");
    assert!(!screen.contains("PUBLISHERS"), "{screen}");

    drop((forgery, outsider));
    let mut daemon = rig.daemon;
    let (st, _) = daemon.terminate();
    assert!(st.success(), "daemon exit {st:?}");
    rig.router.close().wait().unwrap();
    drop(rig.dir);
}

#[test]
fn without_the_acl_an_outsiders_forgeries_get_through_and_the_monitor_flags_them() {
    let rig = Rig::start(false);
    let zid = rig.daemon_zid.clone();
    let nonce = nonce();
    let outsider = rig.outsider();
    let forgery = forge(&outsider, &nonce);
    // The same router with its ACL off: everything the outsider tried arrives.
    rig.at_reader.wait_for(
        Duration::from_secs(10),
        "the forgeries at the reader",
        |m| {
            let has = |suffix: &str, p: &dyn Fn(&Got) -> bool| {
                m.iter().any(|g| g.key.ends_with(suffix) && p(g))
            };
            has("/attitude", &|g| {
                json_of(g).is_some_and(|v| v["probe"] == json!(nonce) && v["roll_deg"] == 45.0)
            }) && has("/status", &|g| g.text == "{}")
                && has("/status", &|g| g.text == format!("not json {nonce}"))
                && has("/attitude", &|g| g.kind == SampleKind::Delete)
        },
    );
    assert!(
        rig.get().iter().any(|(_, text)| text.contains(&nonce)),
        "the outsider's reply"
    );
    assert!(
        rig.tokens().contains(&keys().alive_id(&nonce)),
        "the outsider's token"
    );
    drop(forgery);
    drop(outsider);

    // The monitor while an outsider forges: never the forged attitude as converged, and
    // (live, on a pipe) the second publisher and the bad payloads said loudly.
    let forger = Forger::start(rig.outsider(), nonce.clone());
    for _ in 0..3 {
        let screen = once(&rig);
        assert_forgery_not_converged(&screen);
    }
    let child = rig.monitor().stdout(Stdio::piped()).spawn().unwrap();
    let mut child = Reap(Some(child));
    let out = crate::fixture::collect(child.0.as_mut().unwrap().stdout.take().unwrap());
    let t0 = Instant::now();
    // The second id (none) named beside the daemon's token's; the bad statuses and the
    // forged attitudes counted, with the key of the last.
    let flagged = |s: &str| {
        s.contains(&format!("!! 2 PUBLISHERS: {} (token), no id", &zid[..12]))
            && s.lines().any(|l| {
                l.starts_with("payloads")
                    && l.contains("(last: status)")
                    && l.contains("(last: attitude, no id)")
            })
    };
    let screen = loop {
        // Plain screens, one a second, each starting with the title line.
        let text = out.lock().unwrap().clone();
        let screens: Vec<&str> = text.split("attituded monitor").collect();
        if let Some(s) = screens.iter().find(|s| flagged(s)) {
            break s.to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no screen flags the forgery:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    println!("{screen}");
    let text = out.lock().unwrap().clone();
    for s in text
        .split("attituded monitor")
        .filter(|s| s.contains("ATTITUDE"))
    {
        assert_forgery_not_converged(s);
    }
    drop(child);
    drop(forger);
    let mut daemon = rig.daemon;
    daemon.terminate();
    rig.router.close().wait().unwrap();
}
