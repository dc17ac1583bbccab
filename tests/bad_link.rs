//! The telemetry link on a bad day: the built daemon with the committed vehicle-link.json5
//! (mutual TLS) reaching the committed shore router through the link emulator
//! (`link_emulator`: 32 kbit/s, 300 ± 100 ms one way), which is then cut and comes back with
//! its old connections closed. Measured: the age of what the shore receives, the time to the
//! first fresh sample after the link returns (live, or from the daemon's queryable asked when
//! its token returns, as the monitor does), the liveliness token seen from the shore, the
//! shore monitor's screen (`attituded monitor` with the committed shore-client.json5), the
//! boat's own `status.zenoh` (the shore router gone and back), the boat-side attitude latency
//! and rate in each phase, the daemon's RSS and the bytes the link carried.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use attituded::contract::Topic;
use attituded::tools::sim::SimConfig;
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};
use crate::link::{Certs, client_config, make_certs, router_config, vehicle_file, with_paths};
use crate::link_emulator::{Dir, LinkEmulator, Profile};
use crate::monitor::{LiveMonitor, last_frame};

const SHORE_CLIENT_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/shore-client.json5"
);

/// The committed shore-client file with its paths replaced, written into `dir`.
fn shore_client_file(dir: &Path, certs: &Certs) -> PathBuf {
    with_paths(
        SHORE_CLIENT_FILE,
        &[
            ("/etc/attituded/shore/ca.pem", &certs.ca),
            ("/etc/attituded/shore/shore.pem", &certs.shore.cert),
            ("/etc/attituded/shore/shore.key", &certs.shore.key),
        ],
        dir,
        "shore-client.json5",
    )
}

/// What the shore monitor's screen said at one moment (host UTC, s).
#[derive(Clone, Copy, Debug)]
struct Seen {
    unix_s: f64,
    /// "daemon: gone" / "daemon: alive" in the title.
    gone: bool,
    alive: bool,
    /// The attitude and telemetry rows marked STALE.
    attitude_stale: bool,
    telemetry_stale: bool,
}

impl Seen {
    fn of(frame: &str, unix_s: f64) -> Self {
        let row_stale = |name: &str| {
            frame
                .lines()
                .find(|l| l.starts_with(name))
                .is_none_or(|l| l.contains("STALE") || l.contains("none yet"))
        };
        Self {
            unix_s,
            gone: frame.contains("daemon: gone"),
            alive: frame.contains("daemon: alive"),
            attitude_stale: row_stale("ATTITUDE"),
            telemetry_stale: row_stale("telemetry "),
        }
    }

    fn fresh(&self) -> bool {
        self.alive && !self.attitude_stale && !self.telemetry_stale
    }
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// What a shore session received: key, payload, and when (host UTC, s).
#[derive(Clone, Debug)]
struct Arrival {
    key: String,
    json: serde_json::Value,
    unix_s: f64,
    bytes: usize,
    /// A reply to the query made when the daemon's token returned, not a live sample.
    queried: bool,
}

impl Arrival {
    /// `s` as it arrives now, its payload read as JSON (Null if it is not).
    fn of(s: &zenoh::sample::Sample, queried: bool) -> Self {
        let unix_s = unix_now();
        let text = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
        Self {
            key: s.key_expr().as_str().to_string(),
            json: serde_json::from_str(&text).unwrap_or(serde_json::Value::Null),
            unix_s,
            bytes: s.payload().len(),
            queried,
        }
    }

    fn is(&self, topic: Topic) -> bool {
        self.key == keys().topic(topic)
    }

    /// Receive time − the sample's own host time stamp, s.
    fn age_s(&self) -> Option<f64> {
        let stamp = self.json["time_unix_s"]
            .as_f64()
            .or_else(|| self.json["utc"].as_f64())?;
        Some(self.unix_s - stamp)
    }
}

/// The test's plan: how long the link is up, down, and up again, s.
struct Plan {
    profile: Profile,
    steady_s: f64,
    outage_s: f64,
    after_s: f64,
    /// The committed vehicle-link.json5; false: a file with the TLS credentials alone (what a
    /// user who only adds the certificates has: no downsampling, the kernel's send buffer, a
    /// 10 s lease).
    tuned: bool,
}

/// A vehicle file with the TLS credentials alone.
fn untuned_vehicle_file(dir: &Path, certs: &Certs) -> PathBuf {
    let path = dir.join("vehicle-tls-only.json5");
    let text = serde_json::json!({
        "mode": "peer",
        "listen": { "endpoints": ["tcp/127.0.0.1:7447"] },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "link": { "tls": {
            "root_ca_certificate": certs.ca,
            "enable_mtls": true,
            "connect_certificate": certs.umv1.cert,
            "connect_private_key": certs.umv1.key,
        } } },
    });
    std::fs::write(&path, text.to_string()).unwrap();
    path
}

/// Percentile `q` (0-1) of `v` (sorted in place); NaN when empty.
fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn rss_kib(pid: i32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// The boat's attitude in a phase [from, to) (host UTC): latency p50 / p99 (receive − stamp),
/// ms, and rate, Hz.
fn boat_phase(att: &[(f64, f64)], from: f64, to: f64) -> (f64, f64, f64) {
    let mut lat: Vec<f64> = att
        .iter()
        .filter(|(rx, _)| (from..to).contains(rx))
        .map(|(rx, stamp)| 1e3 * (rx - stamp))
        .collect();
    let hz = lat.len() as f64 / (to - from);
    (pct(&mut lat, 0.5), pct(&mut lat, 0.99), hz)
}

struct Figures {
    /// Shore ages over the steady phase: attitude p50, p99, telemetry p50, p99, s; and the
    /// attitude p50 over its first and second halves.
    shore_age: [f64; 4],
    halves_p50: [f64; 2],
    /// From the link's return to the first attitude and telemetry at the shore under 2 s old,
    /// live, s; and to the first telemetry under 2 s old, live or queried.
    recovery_s: [f64; 2],
    telemetry_or_query_s: f64,
    /// The token seen gone from the shore this long after the cut, and back this long after
    /// the return, s (NaN: not seen).
    token_gone_s: f64,
    token_back_s: f64,
    /// The shore monitor: "daemon: gone" with attitude STALE this long after the cut, and
    /// "daemon: alive" with attitude and telemetry fresh this long after the return, s.
    monitor_gone_s: f64,
    monitor_back_s: f64,
    /// The share of the steady phase's screens with the daemon alive and both rows fresh.
    monitor_steady_fresh: f64,
    /// The boat's status.zenoh: routers 0 this long after the cut, again ≥ 1 this long after
    /// the return (s), and its router_losses and router_connects at the end.
    boat_router_gone_s: f64,
    boat_router_back_s: f64,
    router_losses: u64,
    router_connects: u64,
    /// Boat attitude (p50 ms, p99 ms, Hz): steady, outage, after.
    boat: [(f64, f64, f64); 3],
    /// Daemon RSS at the cut, at the return, and at the end, KiB.
    rss_kib: [u64; 3],
    /// Bytes per second the link carried up (vehicle to shore) over the steady phase, and
    /// per key received at the shore (payload only).
    up_bps: f64,
    payload_bps: Vec<(String, f64)>,
    /// The filter queue's most depth and the publish outbox's drops, from the last status.
    queue_max_depth: u64,
    outbox_drops: u64,
}

fn run(plan: &Plan) -> Figures {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let certs = make_certs(dir);
    let router_port = free_port();
    let router = zenoh::open(router_config(&certs, router_port))
        .wait()
        .unwrap();
    let link = LinkEmulator::start(
        SocketAddr::from(([127, 0, 0, 1], router_port)),
        plan.profile,
    );

    // The shore, on the router's own network.
    let shore = zenoh::open(client_config(
        Some(certs.ca.as_path()),
        router_port,
        Some(&certs.shore),
    ))
    .wait()
    .unwrap();
    let arrivals: Arc<Mutex<Vec<Arrival>>> = Arc::default();
    let sink = arrivals.clone();
    let _sub = shore
        .declare_subscriber(keys().all())
        .callback(move |s: zenoh::sample::Sample| {
            let a = Arrival::of(&s, false);
            sink.lock().unwrap().push(a);
        })
        .wait()
        .unwrap();
    // The daemon's token; when it returns after it went, the daemon's queryable is asked for
    // the latest values (what `attituded monitor` does).
    let tokens: Arc<Mutex<Vec<(f64, bool)>>> = Arc::default();
    let token_sink = tokens.clone();
    let querier = shore.clone();
    let query_sink = arrivals.clone();
    let _alive = shore
        .liveliness()
        .declare_subscriber(keys().alive())
        .callback(move |s: zenoh::sample::Sample| {
            let present = s.kind() == SampleKind::Put;
            let mut t = token_sink.lock().unwrap();
            let returned = present && t.last().is_some_and(|(_, p)| !p);
            t.push((unix_now(), present));
            if !returned {
                return;
            }
            let (querier, sink) = (querier.clone(), query_sink.clone());
            std::thread::spawn(move || {
                let Ok(replies) = querier.get(keys().all()).wait() else {
                    return;
                };
                while let Ok(reply) = replies.recv() {
                    if let Ok(s) = reply.result() {
                        let a = Arrival::of(s, true);
                        sink.lock().unwrap().push(a);
                    }
                }
            });
        })
        .wait()
        .unwrap();

    // The operator's monitor on shore, through the router with the committed client file.
    let mut monitor_cmd = Command::new(env!("CARGO_BIN_EXE_attituded"));
    monitor_cmd
        .arg("monitor")
        .arg("--mode")
        .arg("client")
        .arg("--zenoh-config")
        .arg(shore_client_file(dir, &certs))
        .args(["-e", &format!("tls/127.0.0.1:{router_port}")])
        .env_remove("RUST_LOG");
    let monitor = LiveMonitor::start(monitor_cmd);
    let screens: Arc<Mutex<Vec<Seen>>> = Arc::default();
    let watching = Arc::new(AtomicBool::new(true));
    let watcher = {
        let (screen, screens, watching) =
            (monitor.screen.clone(), screens.clone(), watching.clone());
        std::thread::spawn(move || {
            while watching.load(Ordering::Relaxed) {
                // The last 16 kB hold the last screen (about 3 kB): the whole of what the
                // monitor wrote grows by megabytes over a long run, and reading it all ten
                // times a second took CPU from the daemon under test.
                let tail = {
                    let bytes = screen.lock().unwrap();
                    bytes[bytes.len().saturating_sub(16 << 10)..].to_vec()
                };
                let frame = last_frame(&tail);
                screens.lock().unwrap().push(Seen::of(&frame, unix_now()));
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };

    let sensors = Sensors::new();
    let local_port = free_port();
    let mut cfg = config_for(&sensors, local_port);
    cfg.zenoh.connect = vec![format!("tls/127.0.0.1:{}", link.port())];
    cfg.zenoh.config_file = Some(if plan.tuned {
        vehicle_file(dir, &certs)
    } else {
        untuned_vehicle_file(dir, &certs)
    });
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let on_boat = Subscriber::new(local_port, &keys().all());
    on_boat.wait_ports_open();

    let total = plan.steady_s + plan.outage_s + plan.after_s;
    let (chunks, _) = simulate(SimConfig {
        seed: 14,
        duration_s: total + 5.0,
        ..SimConfig::default()
    });
    let anchor = (Instant::now(), unix_now());
    let to_unix = |at: Instant| anchor.1 + at.saturating_duration_since(anchor.0).as_secs_f64();
    let t0 = unix_now();
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    );
    let sleep_until = |t: f64| {
        let now = unix_now();
        if t > now {
            std::thread::sleep(Duration::from_secs_f64(t - now));
        }
    };
    // Scored from 10 s: the daemon connects through the link in background.
    let steady_from = t0 + 10.0;
    sleep_until(steady_from);
    let up_at_start = link.bytes(Dir::Up);
    let cut_at = t0 + plan.steady_s;
    sleep_until(cut_at);
    let up_at_cut = link.bytes(Dir::Up);
    link.cut();
    let rss_cut = rss_kib(daemon.pid());
    let back_at = cut_at + plan.outage_s;
    sleep_until(back_at);
    let rss_back = rss_kib(daemon.pid());
    link.restore(true);
    let end = back_at + plan.after_s;
    sleep_until(end);
    let rss_end = rss_kib(daemon.pid());
    feeder.join().unwrap();

    let got = arrivals.lock().unwrap().clone();
    let ages = |topic: Topic, from: f64, to: f64| -> Vec<f64> {
        got.iter()
            .filter(|a| a.is(topic) && (from..to).contains(&a.unix_s))
            .filter_map(Arrival::age_s)
            .collect()
    };
    let mut att = ages(Topic::Attitude, steady_from, cut_at);
    let mut tel = ages(Topic::Telemetry, steady_from, cut_at);
    let mid = 0.5 * (steady_from + cut_at);
    let mut first_half = ages(Topic::Attitude, steady_from, mid);
    let mut second_half = ages(Topic::Attitude, mid, cut_at);
    let recovery = |topic: Topic, queried_too: bool| {
        got.iter()
            .filter(|a| a.is(topic) && a.unix_s >= back_at && (queried_too || !a.queried))
            .filter(|a| a.age_s().is_some_and(|age| age < 2.0))
            .map(|a| a.unix_s - back_at)
            .fold(f64::NAN, f64::min)
    };
    watching.store(false, Ordering::Relaxed);
    watcher.join().unwrap();
    let screens = screens.lock().unwrap().clone();
    let monitor_gone_s = screens
        .iter()
        .find(|m| (cut_at..back_at).contains(&m.unix_s) && m.gone && m.attitude_stale)
        .map_or(f64::NAN, |m| m.unix_s - cut_at);
    let monitor_back_s = screens
        .iter()
        .find(|m| m.unix_s >= back_at && m.fresh())
        .map_or(f64::NAN, |m| m.unix_s - back_at);
    let steady_screens: Vec<&Seen> = screens
        .iter()
        .filter(|m| (steady_from..cut_at).contains(&m.unix_s))
        .collect();
    let steady_fresh =
        steady_screens.iter().filter(|m| m.fresh()).count() as f64 / steady_screens.len() as f64;
    let mut last_frame_seen = monitor.frame();
    drop(monitor);
    // The boat's own status: the shore router gone, and back.
    let boat_status: Vec<(f64, serde_json::Value)> = on_boat
        .of(Topic::Status)
        .iter()
        .map(|m| (to_unix(m.at), m.json["zenoh"].clone()))
        .collect();
    let routers = |z: &serde_json::Value| z["routers"].as_u64().unwrap_or(u64::MAX);
    let boat_router_gone_s = boat_status
        .iter()
        .find(|(t, z)| (cut_at..back_at).contains(t) && routers(z) == 0)
        .map_or(f64::NAN, |(t, _)| t - cut_at);
    let boat_router_back_s = boat_status
        .iter()
        .find(|(t, z)| *t >= back_at && (1..u64::MAX).contains(&routers(z)))
        .map_or(f64::NAN, |(t, _)| t - back_at);
    let last_zenoh = boat_status
        .last()
        .map(|(_, z)| z.clone())
        .unwrap_or_default();
    if !monitor_back_s.is_finite() {
        last_frame_seen.insert_str(0, "shore monitor, last screen:\n");
        eprintln!("{last_frame_seen}");
    }
    let tokens = tokens.lock().unwrap().clone();
    let token_gone_s = tokens
        .iter()
        .find(|(t, present)| !present && *t >= cut_at)
        .map_or(f64::NAN, |(t, _)| t - cut_at);
    let token_back_s = tokens
        .iter()
        .find(|(t, present)| *present && *t >= back_at)
        .map_or(f64::NAN, |(t, _)| t - back_at);
    let boat_att: Vec<(f64, f64)> = on_boat
        .of(Topic::Attitude)
        .iter()
        .filter_map(|m| Some((to_unix(m.at), m.json["time_unix_s"].as_f64()?)))
        .collect();
    let steady_s = cut_at - steady_from;
    let mut payload_bps = Vec::new();
    for topic in Topic::ALL {
        let b: usize = got
            .iter()
            .filter(|a| a.is(topic) && (steady_from..cut_at).contains(&a.unix_s))
            .map(|a| a.bytes)
            .sum();
        if b > 0 {
            payload_bps.push((topic.name().to_string(), b as f64 / steady_s));
        }
    }
    let status = on_boat.of(Topic::Status);
    let last = status.last().map(|m| m.json.clone()).unwrap_or_default();
    let f = Figures {
        shore_age: [
            pct(&mut att, 0.5),
            pct(&mut att, 0.99),
            pct(&mut tel, 0.5),
            pct(&mut tel, 0.99),
        ],
        halves_p50: [pct(&mut first_half, 0.5), pct(&mut second_half, 0.5)],
        recovery_s: [
            recovery(Topic::Attitude, false),
            recovery(Topic::Telemetry, false),
        ],
        telemetry_or_query_s: recovery(Topic::Telemetry, true),
        token_gone_s,
        token_back_s,
        monitor_gone_s,
        monitor_back_s,
        monitor_steady_fresh: steady_fresh,
        boat_router_gone_s,
        boat_router_back_s,
        router_losses: last_zenoh["router_losses"].as_u64().unwrap_or(0),
        router_connects: last_zenoh["router_connects"].as_u64().unwrap_or(0),
        boat: [
            boat_phase(&boat_att, steady_from, cut_at),
            boat_phase(&boat_att, cut_at, back_at),
            boat_phase(&boat_att, back_at + 2.0, end - 2.0),
        ],
        rss_kib: [rss_cut, rss_back, rss_end],
        up_bps: (up_at_cut - up_at_start) as f64 / steady_s,
        payload_bps,
        queue_max_depth: last["queue"]["max_depth"].as_u64().unwrap_or(u64::MAX),
        outbox_drops: last["publish"]["drops"].as_u64().unwrap_or(u64::MAX),
    };
    eprintln!(
        "bad link {:.0} kbit/s, {:?} ± {:?}: shore age attitude p50 {:.2} s p99 {:.2} s ({} samples), \
         telemetry p50 {:.2} s p99 {:.2} s ({}); attitude p50 by half {:.2} / {:.2} s; \
         after a {:.0} s outage: token gone after {:.1} s, back {:.1} s after the return, \
         fresh attitude {:.1} s, telemetry {:.1} s after ({:.1} s with the query); shore \
         monitor fresh {:.0} % of the steady phase, gone and stale {:.1} s after the cut, fresh \
         {:.1} s after the return; boat status.zenoh routers 0 after {:.1} s, back after {:.1} \
         s (losses {}, connects {}); boat attitude p50/p99/Hz steady \
         {:.2}/{:.2} ms/{:.1}, outage {:.2}/{:.2}/{:.1}, after {:.2}/{:.2}/{:.1}; RSS {:?} KiB; \
         link up {:.0} B/s; payloads {:?} B/s; queue max depth {}, outbox drops {}",
        plan.profile.rate_bps / 1e3,
        plan.profile.latency,
        plan.profile.jitter,
        f.shore_age[0],
        f.shore_age[1],
        att.len(),
        f.shore_age[2],
        f.shore_age[3],
        tel.len(),
        f.halves_p50[0],
        f.halves_p50[1],
        plan.outage_s,
        f.token_gone_s,
        f.token_back_s,
        f.recovery_s[0],
        f.recovery_s[1],
        f.telemetry_or_query_s,
        100.0 * f.monitor_steady_fresh,
        f.monitor_gone_s,
        f.monitor_back_s,
        f.boat_router_gone_s,
        f.boat_router_back_s,
        f.router_losses,
        f.router_connects,
        f.boat[0].0,
        f.boat[0].1,
        f.boat[0].2,
        f.boat[1].0,
        f.boat[1].1,
        f.boat[1].2,
        f.boat[2].0,
        f.boat[2].1,
        f.boat[2].2,
        f.rss_kib,
        f.up_bps,
        f.payload_bps,
        f.queue_max_depth,
        f.outbox_drops,
    );
    let (st, _) = daemon.terminate();
    assert!(st.success(), "daemon exit {st:?}");
    let log = daemon.stderr();
    let lines = log.lines().count();
    let lost = log.matches("zenoh: no router connected any more").count();
    let connected = log.matches("zenoh: router connected: ").count();
    eprintln!("daemon log: {lines} lines, {lost} saying the router went, {connected} that it came");
    assert!(
        lost >= 1 && connected >= 2 && lines <= 40 + plan.outage_s as usize / 10,
        "the log should say once each that the router went and came, and not flood:\n{log}"
    );
    drop(shore);
    router.close().wait().unwrap();
    f
}

/// What a link must give: the defaults take at most `max_share` of it, and the shore is
/// current within `back_s` of its return.
struct Limits {
    max_share: f64,
    back_s: f64,
}

/// The issue's own: 60 % of the link at most, fresh within 5 s.
const ASKED: Limits = Limits {
    max_share: 0.6,
    back_s: 5.0,
};

/// What a bad link must not do, asserted on `f` (figures measured over `plan`).
fn check(f: &Figures, plan: &Plan, limits: Limits) {
    let Limits { max_share, back_s } = limits;
    let mut failed = Vec::new();
    let mut want = |ok: bool, what: String| {
        if !ok {
            failed.push(what);
        }
    };
    // Freshness on shore: p99 of each sample's age ≤ 2 s, and no backlog growing.
    want(
        f.shore_age[1] <= 2.0 && f.shore_age[3] <= 2.0,
        format!(
            "shore age p99 attitude {:.2} s, telemetry {:.2} s (≤ 2 s)",
            f.shore_age[1], f.shore_age[3]
        ),
    );
    want(
        f.halves_p50[1] <= f.halves_p50[0] + 0.3,
        format!(
            "attitude age p50 grew from {:.2} to {:.2} s between the halves",
            f.halves_p50[0], f.halves_p50[1]
        ),
    );
    // The link comes back by itself, and the shore has a fresh sample within 5 s.
    want(
        f.recovery_s[0] <= back_s && f.telemetry_or_query_s <= back_s,
        format!(
            "fresh attitude {:.1} s and telemetry {:.1} s after the return (≤ {back_s} s)",
            f.recovery_s[0], f.telemetry_or_query_s
        ),
    );
    // The link's state is known on shore and on the boat.
    want(
        f.token_gone_s <= 10.0 && f.token_back_s <= back_s,
        format!(
            "token gone {:.1} s after the cut (≤ 10), back {:.1} s after the return \
             (≤ {back_s})",
            f.token_gone_s, f.token_back_s
        ),
    );
    want(
        f.monitor_steady_fresh >= 0.9,
        format!(
            "shore monitor fresh {:.0} % of the steady phase (≥ 90 %)",
            100.0 * f.monitor_steady_fresh
        ),
    );
    want(
        f.monitor_gone_s <= 10.0 && f.monitor_back_s <= back_s + 1.0,
        format!(
            "shore monitor gone and stale {:.1} s after the cut (≤ 10), fresh {:.1} s after \
             the return (≤ {})",
            f.monitor_gone_s,
            f.monitor_back_s,
            back_s + 1.0
        ),
    );
    want(
        f.boat_router_gone_s <= 10.0
            && f.boat_router_back_s <= back_s + 1.0
            && f.router_losses >= 1
            && f.router_connects >= 2,
        format!(
            "boat status.zenoh: routers 0 after {:.1} s (≤ 10), back after {:.1} s (≤ {}), \
             losses {} (≥ 1), connects {} (≥ 2)",
            f.boat_router_gone_s,
            f.boat_router_back_s,
            back_s + 1.0,
            f.router_losses,
            f.router_connects
        ),
    );
    // The boat is unaffected: its subscriber's latency and rate as on the steady link.
    let (steady, outage, after) = (f.boat[0], f.boat[1], f.boat[2]);
    for (phase, (p50, p99, hz)) in [("outage", outage), ("after", after)] {
        want(
            p99 <= 2.0 * steady.1 + 1.0 && p50 <= 2.0 * steady.0 + 0.5,
            format!(
                "boat attitude latency {phase} p50/p99 {p50:.2}/{p99:.2} ms against steady \
                 {:.2}/{:.2} ms",
                steady.0, steady.1
            ),
        );
        want(
            hz >= 95.0,
            format!("boat attitude {phase} {hz:.1} Hz (≥ 95)"),
        );
    }
    want(
        steady.2 >= 95.0,
        format!("boat attitude steady {:.1} Hz (≥ 95)", steady.2),
    );
    want(
        f.queue_max_depth <= 256 && f.outbox_drops == 0,
        format!(
            "filter queue max depth {} (≤ 256 of 4096), outbox drops {} (0)",
            f.queue_max_depth, f.outbox_drops
        ),
    );
    // Memory flat while the link is down: at most 2 MiB more (the steady phase's own
    // allocations are done by the cut).
    let [at_cut, at_return, at_end] = f.rss_kib;
    want(
        at_return <= at_cut + 2048 && at_end <= at_cut + 3072,
        format!("RSS {at_cut} KiB at the cut, {at_return} at the return, {at_end} at the end"),
    );
    // A budget: the defaults take at most `max_share` of the link.
    want(
        f.up_bps * 8.0 <= max_share * plan.profile.rate_bps,
        format!(
            "link up {:.1} kbit/s of {:.0} (≤ {:.0} %)",
            f.up_bps * 8e-3,
            plan.profile.rate_bps * 1e-3,
            100.0 * max_share
        ),
    );
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// 32 kbit/s, 300 ± 100 ms: 45 s, a 20 s outage that ends with the connections closed, 20 s.
#[test]
fn a_slow_dropping_link_keeps_the_shore_fresh_and_the_boat_unaffected() {
    let plan = Plan {
        profile: Profile::cellular(32.0),
        steady_s: 45.0,
        outage_s: 20.0,
        after_s: 20.0,
        tuned: true,
    };
    check(&run(&plan), &plan, ASKED);
}

/// The table of docs/telemetry-link.md §6, long runs (about 27 min in all): `cargo test
/// --release --test tests bad_link::long -- --ignored --nocapture --test-threads 1`; each
/// prints its figures and is asserted as the short one.
#[test]
#[ignore = "about 17 min: 10 min steady at 32 kbit/s, then a 5 min outage"]
fn long_32_kbit_s_ten_minutes_then_five_minutes_down() {
    let plan = Plan {
        profile: Profile::cellular(32.0),
        steady_s: 600.0,
        outage_s: 300.0,
        after_s: 60.0,
        tuned: true,
    };
    check(&run(&plan), &plan, ASKED);
}

#[test]
#[ignore = "about 3 min: 128 kbit/s with a 60 s outage"]
fn long_128_kbit_s_one_minute_down() {
    let plan = Plan {
        profile: Profile::cellular(128.0),
        steady_s: 90.0,
        outage_s: 60.0,
        after_s: 30.0,
        tuned: true,
    };
    check(&run(&plan), &plan, ASKED);
}

#[test]
#[ignore = "about 2 min: 24 kbit/s (the defaults take 12) with a 10 s outage"]
fn long_24_kbit_s_ten_seconds_down() {
    let plan = Plan {
        profile: Profile::cellular(24.0),
        steady_s: 90.0,
        outage_s: 10.0,
        after_s: 30.0,
        tuned: true,
    };
    check(&run(&plan), &plan, ASKED);
}

/// The slowest link tried: 16 kbit/s, which the defaults fill to about three quarters. It
/// carries them (the shore's samples under 2 s old), but the reconnection's burst (TLS,
/// declarations, the first status and the query's answers) takes about twice as long to
/// pass: fresh within 10 s of the return, not 5.
#[test]
#[ignore = "about 2 min: 16 kbit/s with a 10 s outage, fresh within 10 s"]
fn long_16_kbit_s_ten_seconds_down() {
    let plan = Plan {
        profile: Profile::cellular(16.0),
        steady_s: 90.0,
        outage_s: 10.0,
        after_s: 30.0,
        tuned: true,
    };
    check(
        &run(&plan),
        &plan,
        Limits {
            max_share: 0.9,
            back_s: 10.0,
        },
    );
}

/// What the committed file is for: the same link with the TLS credentials alone. The shore's
/// samples grow stale (a backlog in the buffers, which congestion control never sees); the
/// figures are printed, and the staleness asserted, so a zenoh that no longer needs the file
/// shows up here.
#[test]
#[ignore = "about 2 min: 32 kbit/s without vehicle-link.json5's settings"]
fn long_32_kbit_s_without_the_link_settings() {
    let plan = Plan {
        profile: Profile::cellular(32.0),
        steady_s: 60.0,
        outage_s: 30.0,
        after_s: 30.0,
        tuned: false,
    };
    let f = run(&plan);
    assert!(
        f.shore_age[1] > 5.0,
        "attitude age p99 {:.1} s without the settings",
        f.shore_age[1]
    );
}
