//! Soak benchmark (a bench binary, `harness = false`): the built daemon at 1 kHz IMU for
//! `SOAK_SECONDS` (default 3600) through two ptys, publishing on loopback zenoh at its default
//! rates, with three peers attached:
//!
//! 1. a good subscriber (peer, direct) on `umv/umv1/nav/**`: the largest gap between attitude
//!    arrivals and the count of gaps over 100 ms;
//! 2. a slow querier (client, direct): a `get` on `umv/umv1/nav/**` every 100 ms whose replies
//!    are handled at 50 ms each (on its own thread, behind a 64-reply buffer it drops from);
//! 3. a stalled subscriber (client) on `umv/umv1/nav/**` through a TCP proxy that stops
//!    reading what the daemon sends 10 s in (and on every reconnection after that);
//! 4. a stalled querier (client, or `SOAK_QUERIER_MODE=peer`): a `get` on `umv/umv1/nav/**`
//!    every millisecond through a second proxy, which stops reading what the daemon sends 20 s
//!    after each connection opens: the replies to it wait on a link nobody reads until zenoh
//!    gives up on it ("Unable to push non droppable network message … Closing transport!",
//!    about every 10 s), and the querier connects again.
//!
//! Every 10 s it samples the daemon's VmRSS and CPU ticks and its last `{prefix}/status`; at
//! the end it prints RSS start/end/peak and slope (least squares, kB/min, samples after the
//! first 60 s), CPU (% of one core), queue depths and drops, the attitude gaps and frames sent
//! against the daemon's count. Exits non-zero if the daemon dies. The simulator is an
//! iterator, fed as it goes, so the bench's own memory stays bounded.
//!
//!     cargo build --release
//!     SOAK_SECONDS=900 cargo bench --bench soak

use std::io::Write;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde_json::Value;

use attituded::contract::keys::default_prefix;
use attituded::contract::{Keys, Topic};
use attituded::stream::feeder;
use attituded::stream::pty::Pty;
use attituded::tools::sim::{Port, SimConfig, SimEvent, Simulator};

mod common;
#[path = "../tests/stalling_proxy.rs"]
mod stalling_proxy;
use stalling_proxy::{proxy_stalling_after, stalling_proxy};

use common::{
    clk_tck, cpu_ticks, daemon_binary, daemon_log, fail_if_exited, free_port, holds_open,
    positive_from_env, spawn_daemon, status_kb, write_config,
};

/// Gaps are measured from this long after the feed starts (filter start-up).
const WARMUP_S: f64 = 5.0;
const SAMPLE_S: u64 = 10;
const STALL_AFTER_S: u64 = 10;
const SLOPE_AFTER_S: f64 = 60.0;

/// Attitude arrivals at the good subscriber.
#[derive(Default)]
struct Gaps {
    last: Option<Instant>,
    largest: Duration,
    largest_at_s: f64,
    over_100ms: u64,
    /// The first gaps over 100 ms: (s since the feed started, ms).
    long: Vec<(f64, f64)>,
    count: u64,
}

fn peer_config(mode: &str, port: u16) -> Result<zenoh::Config> {
    let mut zc = zenoh::Config::default();
    for (k, v) in [
        ("mode", format!("\"{mode}\"")),
        ("connect/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
        ("listen/endpoints", "[]".into()),
        ("scouting/multicast/enabled", "false".into()),
    ] {
        zc.insert_json5(k, &v)
            .map_err(|e| anyhow!("zenoh config {k}: {e}"))?;
    }
    Ok(zc)
}

fn open(zc: zenoh::Config) -> Result<zenoh::Session> {
    zenoh::Wait::wait(zenoh::open(zc)).map_err(|e| anyhow!("zenoh open: {e}"))
}

/// One 10 s sample.
struct Sample {
    t_s: f64,
    rss_kb: u64,
    ticks: u64,
    status: Option<Value>,
}

/// Least-squares slope of y over x (none under three points).
fn slope(pts: &[(f64, f64)]) -> Option<f64> {
    let n = pts.len() as f64;
    if pts.len() < 3 {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

fn field(st: &Option<Value>, path: &str) -> u64 {
    st.as_ref()
        .and_then(|v| v.pointer(path))
        .and_then(Value::as_u64)
        .unwrap_or(0)
}

fn main() -> Result<()> {
    let soak_s = positive_from_env("SOAK_SECONDS", 3600.0)?;
    let daemon = daemon_binary()?;
    let imu = Arc::new(Pty::open().context("opening IMU pty")?);
    let compass = Arc::new(Pty::open().context("opening compass pty")?);
    // The GNSS stream's pty: the trial sends nothing on it (the daemon's GNSS is off).
    let gnss = Arc::new(Pty::open().context("opening GNSS pty")?);
    let dir = tempfile::tempdir()?;
    let zport = free_port()?;
    // The daemon's default publish rates (attitude 100 Hz).
    let cfg = write_config(dir.path(), imu.path(), compass.path(), zport, None)?;
    let log = dir.path().join("daemon.log");
    let mut child = spawn_daemon(&daemon, &cfg, &log)?;
    let pid = child.id();
    eprintln!(
        "soak: daemon pid {pid} on {} / {}, zenoh tcp/127.0.0.1:{zport}; {soak_s} s at 1 kHz",
        imu.path().display(),
        compass.path().display()
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    while TcpStream::connect(("127.0.0.1", zport)).is_err()
        || !holds_open(pid, &[imu.path(), compass.path()])
    {
        fail_if_exited(&mut child, &log)?;
        if Instant::now() > deadline {
            bail!("daemon not up in 30 s; log:\n{}", daemon_log(&log));
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    let keys = Keys::new(&default_prefix());
    // 1. The good subscriber.
    let measuring = Arc::new(AtomicBool::new(false));
    let gaps = Arc::new(Mutex::new(Gaps::default()));
    let last_status: Arc<Mutex<Option<Value>>> = Arc::new(Mutex::new(None));
    let feed_t0 = Arc::new(Mutex::new(Instant::now()));
    let good = open(peer_config("peer", zport)?)?;
    let _good_sub = {
        let (measuring, gaps, last_status, t0) = (
            measuring.clone(),
            gaps.clone(),
            last_status.clone(),
            feed_t0.clone(),
        );
        let prefix = keys.prefix().to_string();
        zenoh::Wait::wait(good.declare_subscriber(keys.all()).callback(move |s| {
            let topic = Topic::from_key(&prefix, s.key_expr().as_str());
            if topic == Some(Topic::Attitude) {
                let now = Instant::now();
                let mut g = gaps.lock().unwrap();
                if measuring.load(Ordering::Relaxed) {
                    g.count += 1;
                    if let Some(last) = g.last {
                        let d = now - last;
                        if d > Duration::from_millis(100) {
                            g.over_100ms += 1;
                            if g.long.len() < 50 {
                                let at = (now - *t0.lock().unwrap()).as_secs_f64();
                                g.long.push((at, d.as_secs_f64() * 1e3));
                            }
                        }
                        if d > g.largest {
                            g.largest = d;
                            g.largest_at_s = (now - *t0.lock().unwrap()).as_secs_f64();
                        }
                    }
                    g.last = Some(now);
                }
            } else if topic == Some(Topic::Status) {
                let v = s
                    .payload()
                    .try_to_string()
                    .ok()
                    .and_then(|t| serde_json::from_str::<Value>(&t).ok());
                if v.is_some() {
                    *last_status.lock().unwrap() = v;
                }
            }
        }))
        .map_err(|e| anyhow!("declare subscriber: {e}"))?
    };

    // 2. The slow querier: replies go to a handler thread that takes 50 ms over each.
    let querier = open(peer_config("client", zport)?)?;
    let (q_sent, q_replies, q_handled, q_shed) = (
        Arc::new(AtomicU64::new(0)),
        Arc::new(AtomicU64::new(0)),
        Arc::new(AtomicU64::new(0)),
        Arc::new(AtomicU64::new(0)),
    );
    let (tx, rx) = std::sync::mpsc::sync_channel::<zenoh::query::Reply>(64);
    {
        let handled = q_handled.clone();
        std::thread::spawn(move || {
            while let Ok(_r) = rx.recv() {
                std::thread::sleep(Duration::from_millis(50));
                handled.fetch_add(1, Ordering::Relaxed);
            }
        });
        let (sent, replies, shed) = (q_sent.clone(), q_replies.clone(), q_shed.clone());
        let all = keys.all();
        std::thread::spawn(move || {
            loop {
                let (tx, replies, shed) = (tx.clone(), replies.clone(), shed.clone());
                let _ =
                    zenoh::Wait::wait(querier.get(&all).timeout(Duration::from_secs(5)).callback(
                        move |r| {
                            replies.fetch_add(1, Ordering::Relaxed);
                            if tx.try_send(r).is_err() {
                                shed.fetch_add(1, Ordering::Relaxed);
                            }
                        },
                    ));
                sent.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(100));
            }
        });
    }

    // 3. The stalled subscriber behind the proxy.
    let proxy_port = free_port()?;
    let stall = Arc::new(AtomicBool::new(false));
    let proxy_conns = stalling_proxy(proxy_port, zport, stall.clone());
    let stalled = open(peer_config("client", proxy_port)?)?;
    let stalled_got = Arc::new(AtomicU64::new(0));
    let _stalled_sub = {
        let got = stalled_got.clone();
        zenoh::Wait::wait(stalled.declare_subscriber(keys.all()).callback(move |_| {
            got.fetch_add(1, Ordering::Relaxed);
        }))
        .map_err(|e| anyhow!("declare stalled subscriber: {e}"))?
    };

    // 4. The stalled querier behind its own proxy.
    let q_proxy_port = free_port()?;
    let q_proxy_conns = proxy_stalling_after(q_proxy_port, zport, Duration::from_secs(20));
    let sq_mode = std::env::var("SOAK_QUERIER_MODE").unwrap_or_else(|_| "client".into());
    let stalled_querier = open(peer_config(&sq_mode, q_proxy_port)?)?;
    let (sq_sent, sq_replies) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    {
        let (sent, replies) = (sq_sent.clone(), sq_replies.clone());
        let all = keys.all();
        std::thread::spawn(move || {
            loop {
                let replies = replies.clone();
                let _ = zenoh::Wait::wait(
                    stalled_querier
                        .get(&all)
                        .timeout(Duration::from_secs(5))
                        .callback(move |_| {
                            replies.fetch_add(1, Ordering::Relaxed);
                        }),
                );
                sent.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(1));
            }
        });
    }

    // Feed as the simulator goes (it is an iterator): bounded memory for any duration.
    let stop = Arc::new(AtomicBool::new(false));
    let imu_sent = Arc::new(AtomicU64::new(0));
    let feeder = {
        let (imu, compass, stop, sent) =
            (imu.clone(), compass.clone(), stop.clone(), imu_sent.clone());
        let sim = Simulator::new(SimConfig {
            duration_s: soak_s + 1.0,
            ..SimConfig::default()
        });
        let chunks = sim.filter_map(|e| match e {
            SimEvent::Chunk(c) => Some(c),
            SimEvent::Truth(_) => None,
        });
        std::thread::spawn(move || {
            let outs = attituded::stream::PerPort::from_fn(|p| match p {
                Port::Imu => imu.master(),
                Port::Compass => compass.master(),
                Port::Gnss => gnss.master(),
            });
            feeder::feed(chunks, &outs, 1.0, &stop, |c, _| {
                if c.port == Port::Imu {
                    sent.fetch_add(1, Ordering::Relaxed);
                }
            })
        })
    };
    let t0 = Instant::now();
    *feed_t0.lock().unwrap() = t0;
    let mut samples = vec![Sample {
        t_s: 0.0,
        rss_kb: status_kb(pid, "VmRSS:")?,
        ticks: cpu_ticks(pid)?,
        status: None,
    }];
    let mut next = SAMPLE_S;
    let mut stalled_at = None;
    while t0.elapsed().as_secs_f64() < soak_s {
        std::thread::sleep(Duration::from_millis(100));
        let el = t0.elapsed();
        if !measuring.load(Ordering::Relaxed) && el.as_secs_f64() >= WARMUP_S {
            measuring.store(true, Ordering::Relaxed);
        }
        if stalled_at.is_none() && el.as_secs() >= STALL_AFTER_S {
            stall.store(true, Ordering::Relaxed);
            stalled_at = Some(el.as_secs_f64());
        }
        if let Some(st) = child.try_wait()? {
            eprintln!(
                "soak: daemon died after {:.1} s ({st}); log:\n{}",
                el.as_secs_f64(),
                daemon_log(&log)
            );
            std::process::exit(1);
        }
        if feeder.is_finished() {
            break;
        }
        if el.as_secs() >= next {
            next += SAMPLE_S;
            let s = Sample {
                t_s: el.as_secs_f64(),
                rss_kb: status_kb(pid, "VmRSS:")?,
                ticks: cpu_ticks(pid)?,
                status: last_status.lock().unwrap().clone(),
            };
            eprintln!(
                "soak: t {:.0} s rss {} kB queue max {} drops {} publish max {} drops {} \
                 queries {} dropped {} frames_lost {} imu sent {}",
                s.t_s,
                s.rss_kb,
                field(&s.status, "/queue/max_depth"),
                field(&s.status, "/queue/drops"),
                field(&s.status, "/publish/max_depth"),
                field(&s.status, "/publish/drops"),
                field(&s.status, "/publish/queries"),
                field(&s.status, "/publish/queries_dropped"),
                field(&s.status, "/imu/frames_lost"),
                imu_sent.load(Ordering::Relaxed)
            );
            samples.push(s);
        }
    }
    measuring.store(false, Ordering::Relaxed);
    let wall = t0.elapsed().as_secs_f64();
    let end = Sample {
        t_s: wall,
        rss_kb: status_kb(pid, "VmRSS:")?,
        ticks: cpu_ticks(pid)?,
        status: last_status.lock().unwrap().clone(),
    };
    let hwm_kb = status_kb(pid, "VmHWM:")?;
    stop.store(true, Ordering::Relaxed);
    samples.push(end);
    report(&samples, hwm_kb, wall, soak_s, &gaps, &imu_sent, stalled_at);
    println!(
        "  slow querier        {} gets, {} replies, {} handled at 50 ms each, {} shed by its \
         64-reply buffer",
        q_sent.load(Ordering::Relaxed),
        q_replies.load(Ordering::Relaxed),
        q_handled.load(Ordering::Relaxed),
        q_shed.load(Ordering::Relaxed)
    );
    println!(
        "  stalled subscriber  {} samples before/around the stall at {:.0} s; {} proxy \
         connection(s)",
        stalled_got.load(Ordering::Relaxed),
        stalled_at.unwrap_or(f64::NAN),
        proxy_conns.load(Ordering::Relaxed)
    );
    println!(
        "  stalled querier     {} gets, {} replies; {} proxy connection(s)",
        sq_sent.load(Ordering::Relaxed),
        sq_replies.load(Ordering::Relaxed),
        q_proxy_conns.load(Ordering::Relaxed)
    );
    let l = daemon_log(&log);
    if !l.trim().is_empty() {
        println!("  daemon log (warn and above, first 20 lines):");
        for line in l.lines().take(20) {
            println!("    {line}");
        }
    }
    let _ = std::io::stdout().flush();
    let _ = child.kill();
    let _ = child.wait();
    // The stalled and slow sessions may never close cleanly: leave them to the exit.
    std::process::exit(0);
}

fn report(
    samples: &[Sample],
    hwm_kb: u64,
    wall: f64,
    soak_s: f64,
    gaps: &Mutex<Gaps>,
    imu_sent: &AtomicU64,
    stalled_at: Option<f64>,
) {
    let (first, last) = (&samples[0], &samples[samples.len() - 1]);
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.t_s >= SLOPE_AFTER_S)
        .map(|s| (s.t_s / 60.0, s.rss_kb as f64))
        .collect();
    let peak = samples.iter().map(|s| s.rss_kb).max().unwrap_or(0);
    let cpu = (last.ticks - first.ticks) as f64 / clk_tck() / (last.t_s - first.t_s) * 100.0;
    let maxf = |p: &str| {
        samples
            .iter()
            .map(|s| field(&s.status, p))
            .max()
            .unwrap_or(0)
    };
    let st = &last.status;
    let g = gaps.lock().unwrap();
    println!("attituded soak ({wall:.0} s of {soak_s} s at 1 kHz IMU, default publish rates)");
    println!(
        "  RSS                 start {} kB, end {} kB, peak {} kB sampled (VmHWM {} kB); slope {} \
         ({} samples after {SLOPE_AFTER_S} s)",
        first.rss_kb,
        last.rss_kb,
        peak,
        hwm_kb,
        slope(&pts).map_or("n/a".into(), |s| format!("{s:+.2} kB/min")),
        pts.len()
    );
    println!("  daemon CPU          {cpu:.2} % of one core");
    println!(
        "  queue               max depth {}, drops {}; publish max depth {}, drops {}; \
         queries {}, dropped {}",
        maxf("/queue/max_depth"),
        field(st, "/queue/drops"),
        maxf("/publish/max_depth"),
        field(st, "/publish/drops"),
        field(st, "/publish/queries"),
        field(st, "/publish/queries_dropped")
    );
    println!(
        "  attitude gaps       largest {:.1} ms at {:.0} s, {} over 100 ms, {} samples ({:.1} Hz) \
         from {WARMUP_S} s; stall began at {:.0} s",
        g.largest.as_secs_f64() * 1e3,
        g.largest_at_s,
        g.over_100ms,
        g.count,
        g.count as f64 / (wall - WARMUP_S).max(1e-9),
        stalled_at.unwrap_or(f64::NAN)
    );
    if !g.long.is_empty() {
        let shown: Vec<String> = g
            .long
            .iter()
            .map(|(at, ms)| format!("{ms:.0} ms at {at:.1} s"))
            .collect();
        println!("  gaps over 100 ms    {}", shown.join(", "));
    }
    println!(
        "  IMU frames          sent {}, daemon frames {} (last status, up to 1 s old), \
         frames_lost {}, seq_gaps {}",
        imu_sent.load(Ordering::Relaxed),
        field(st, "/imu/frames"),
        field(st, "/imu/frames_lost"),
        field(st, "/imu/seq_gaps")
    );
}
