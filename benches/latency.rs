//! End-to-end latency benchmark (a bench binary, not a timed test; `harness = false`).
//!
//! Runs the built daemon (`target/release/attituded run`) on two pseudo-terminals, feeds it the
//! simulator's byte streams in real time (1000 Hz IMU, 10 Hz compass) and measures, for every
//! IMU frame, the time from writing its last byte into the pty master to its attitude sample
//! arriving at a zenoh subscriber on loopback. Also reports the daemon's CPU (% of one core)
//! over the measured window and its peak RSS (VmHWM).
//!
//!     cargo build --release                  # the daemon binary under test
//!     cargo bench --bench latency            # LATENCY_SECONDS=60 by default
//!     LATENCY_SECONDS=10 cargo bench --bench latency
//!
//! Frame mapping: the daemon's `imu_time_s` is 0 at the first frame it decoded, so sample n
//! belongs to written frame n + j, where j is the number of frames the daemon never saw. The
//! feeder starts only once the daemon holds both ptys open, so j should be 0; j is measured
//! anyway as the most common value over samples of (last frame written before arrival − n),
//! which is j whenever a sample arrives before the next frame is written, and printed.
//!
//! Also printed, to tell the daemon's latency from the machine's: the split at the daemon's
//! read stamp (`time_unix_s`), the daemon's own counters from `{prefix}/status`, the CPU of
//! every other process during the run, and a jitter probe (1 ms sleeps in this process) that
//! shows how long the host stalls runnable threads. The feeder thread runs SCHED_FIFO when
//! allowed (a real IMU writes on time whatever the host does); LATENCY_FEEDER_RT=0 turns that
//! off. LATENCY_DUMP=DIR writes the raw stamps as CSV. LATENCY_OUTPUTS=all turns on every
//! output profile at its default rate (NMEA 0183 with all five sentences, TSS1 and Signal K
//! to a UDP socket this bench drains, Keelson and ROS 2 on the session), for what they cost.
//! LATENCY_ATTITUDE_HZ sets the attitude rate (default 1000: every frame; 100 is the shipped
//! default, and then only the published frames are measured). LATENCY_QUERIERS=N adds N
//! concurrent queriers on the bench's session, each a `get` of `{prefix}/**` every 100 ms.
//! LATENCY_FILTER=report runs the source report's EKF in place of the default filter (the
//! inertial navigator), for a pair on the same host.
//!
//! Targets (the project's budget, docs/benchmarks.md §2): p99 ≤ 1 ms, CPU ≤ 10 %, RSS ≤ 50 MB; aim p99 ≤ 300 µs, CPU ≤ 5 %, RSS ≤ 30 MB.

use std::collections::HashMap;
use std::io::Write;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};

use attituded::contract::keys::default_prefix;
use attituded::contract::{Keys, Message, Topic, json};
use attituded::stream::feeder;
use attituded::stream::pty::Pty;
use attituded::tools::sim::{Chunk, Port, SimConfig, SimEvent, Simulator};

mod common;
use common::{
    clk_tck, cpu_ticks, daemon_binary, daemon_log, fail_if_exited, free_port, holds_open,
    positive_from_env, spawn_daemon, status_kb, write_config,
};

/// Frames before the measured window (start-up window of ~2 s plus settling).
const WARMUP_S: f64 = 5.0;
/// Frames fed after the window so the last measured samples still arrive.
const TAIL_S: f64 = 1.0;
const IMU_RATE_HZ: f64 = 1000.0;
/// Poll period of the main thread (daemon alive, other processes' CPU).
const POLL_MS: u64 = 100;

/// One attitude sample as the subscriber saw it.
struct Arrival {
    at: Instant,
    imu_time_s: f64,
    /// The daemon's host stamp of the read that brought the frame (its `time_unix_s`).
    time_unix_s: f64,
    status: String,
}

impl Arrival {
    /// An attitude payload as it arrived at `at`, or None when it does not decode.
    fn decode(at: Instant, payload: &[u8]) -> Option<Self> {
        match json::decode(Topic::Attitude, payload).ok()? {
            Message::Attitude(m) => Some(Self {
                at,
                imu_time_s: m.imu_time_s,
                time_unix_s: m.time_unix_s,
                status: m.status.as_str().to_string(),
            }),
            _ => None,
        }
    }
}

/// utime+stime of every process but `skip`, by pid.
fn all_ticks(skip: &[u32]) -> HashMap<u32, u64> {
    let mut m = HashMap::new();
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for e in dir.flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
                continue;
            };
            if skip.contains(&pid) {
                continue;
            }
            if let Ok(t) = cpu_ticks(pid) {
                m.insert(pid, t);
            }
        }
    }
    m
}

/// Host scheduling probe: a normal-priority thread sleeping 1 ms at a time, recording how
/// late each wake-up is. Stalls here have nothing to do with the daemon.
fn jitter_probe(stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<u64>> {
    std::thread::spawn(move || {
        let mut late_ns = Vec::with_capacity(200_000);
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            let t = Instant::now();
            std::thread::sleep(Duration::from_millis(1));
            late_ns.push((t.elapsed().as_nanos() as u64).saturating_sub(1_000_000));
        }
        late_ns
    })
}

/// CPU sample at one edge of the window.
#[derive(Clone, Copy)]
struct CpuMark {
    at: Instant,
    daemon: u64,
    bench: u64,
}

fn cpu_mark(pid: u32) -> Result<CpuMark> {
    Ok(CpuMark {
        at: Instant::now(),
        daemon: cpu_ticks(pid)?,
        bench: cpu_ticks(std::process::id())?,
    })
}

/// Context switches (voluntary + involuntary) summed over a process's threads.
fn ctxt_switches(pid: u32) -> u64 {
    let mut n = 0;
    if let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for e in dir.flatten() {
            if let Ok(s) = std::fs::read_to_string(e.path().join("status")) {
                n += s
                    .lines()
                    .filter(|l| l.contains("ctxt_switches:"))
                    .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
                    .sum::<u64>();
            }
        }
    }
    n
}

/// Nearest-rank percentile of sorted values.
fn pct(sorted: &[u64], p: f64) -> u64 {
    let n = sorted.len();
    let rank = ((p / 100.0) * n as f64).ceil() as usize;
    sorted[rank.clamp(1, n) - 1]
}

fn main() -> Result<()> {
    // `cargo bench` passes `--bench` (and maybe a filter); nothing to parse.
    let window_s = positive_from_env("LATENCY_SECONDS", 60.0)?;
    let daemon = daemon_binary()?;
    let plan = Plan::new(window_s)?;
    let mut rig = Rig::spawn(&daemon, window_s)?;
    let result = run(&mut rig, plan);
    if result.is_err() {
        let _ = rig.child.kill();
        let _ = rig.child.wait();
    }
    result
}

/// What is fed and which frames are measured.
struct Plan {
    /// The simulator's byte streams, generated up front so the feeder only writes.
    chunks: Vec<Chunk>,
    window_s: f64,
    /// IMU frames [first_measured, end_measured) are the measured window.
    first_measured: usize,
    end_measured: usize,
}

impl Plan {
    fn new(window_s: f64) -> Result<Self> {
        let sim = Simulator::new(SimConfig {
            duration_s: WARMUP_S + window_s + TAIL_S,
            ..SimConfig::default()
        });
        let chunks: Vec<Chunk> = sim
            .filter_map(|e| match e {
                SimEvent::Chunk(c) => Some(c),
                SimEvent::Truth(_) => None,
            })
            .collect();
        let imu_frames = chunks.iter().filter(|c| c.port == Port::Imu).count();
        let first_measured = (WARMUP_S * IMU_RATE_HZ).round() as usize;
        let end_measured = ((WARMUP_S + window_s) * IMU_RATE_HZ).round() as usize; // exclusive
        if end_measured > imu_frames {
            bail!("simulator gave {imu_frames} IMU frames, need {end_measured}");
        }
        Ok(Self {
            chunks,
            window_s,
            first_measured,
            end_measured,
        })
    }
}

/// The daemon under test on its two ptys, with its config and log in a temporary directory.
struct Rig {
    child: Child,
    log_path: PathBuf,
    zport: u16,
    spawned_at: Instant,
    imu: Arc<Pty>,
    compass: Arc<Pty>,
    gnss: Arc<Pty>,
    /// Datagrams the output drain received (LATENCY_OUTPUTS=all), else None.
    drained: Option<Arc<std::sync::atomic::AtomicU64>>,
    _dir: tempfile::TempDir,
}

/// The attitude rate asked of the daemon (LATENCY_ATTITUDE_HZ, default every frame), Hz.
fn attitude_hz() -> Result<f64> {
    let hz = positive_from_env("LATENCY_ATTITUDE_HZ", IMU_RATE_HZ)?;
    let stride = IMU_RATE_HZ / hz;
    if (stride - stride.round()).abs() > 1e-9 {
        bail!("LATENCY_ATTITUDE_HZ={hz} does not divide the {IMU_RATE_HZ} Hz IMU rate");
    }
    Ok(hz)
}

/// Frames per published attitude.
fn stride() -> Result<usize> {
    Ok((IMU_RATE_HZ / attitude_hz()?).round() as usize)
}

/// Concurrent queriers (LATENCY_QUERIERS, default none).
fn queriers() -> Result<usize> {
    match std::env::var("LATENCY_QUERIERS") {
        Ok(v) => v
            .parse()
            .with_context(|| format!("LATENCY_QUERIERS={v:?} is not a count")),
        Err(_) => Ok(0),
    }
}

/// The filter LATENCY_FILTER names (`report` or `ins`), if set.
fn filter_from_env() -> Result<Option<String>> {
    match std::env::var("LATENCY_FILTER") {
        Ok(v) if v == "report" || v == "ins" => Ok(Some(v)),
        Ok(v) => bail!("LATENCY_FILTER={v:?} is neither report nor ins"),
        Err(_) => Ok(None),
    }
}

/// Sets `[estimator] filter` in the configuration at `path`.
fn set_filter(path: &Path, filter: &str) -> Result<()> {
    let mut t: toml::Table = std::fs::read_to_string(path)?.parse()?;
    let est = t
        .get_mut("estimator")
        .and_then(|v| v.as_table_mut())
        .ok_or_else(|| anyhow!("config has no [estimator]"))?;
    est.insert("filter".into(), filter.into());
    std::fs::write(path, toml::to_string(&t)?)?;
    Ok(())
}

/// Whether LATENCY_OUTPUTS=all asks for every output profile.
fn all_outputs() -> bool {
    std::env::var("LATENCY_OUTPUTS").is_ok_and(|v| v == "all")
}

/// Turns every output profile on in the configuration at `path`, the byte streams to a UDP
/// socket drained (and counted) on a thread.
fn enable_outputs(path: &Path) -> Result<Arc<std::sync::atomic::AtomicU64>> {
    let drain = std::net::UdpSocket::bind("127.0.0.1:0")?;
    let to = drain.local_addr()?.to_string();
    let mut t: toml::Table = std::fs::read_to_string(path)?.parse()?;
    let outputs: toml::Table = toml::toml! {
        [nmea0183]
        phtro_hz = 10.0
        hdg_hz = 10.0
        [tss1]
        [signalk]
        [keelson]
        enabled = true
        [ros2]
        enabled = true
    };
    let mut outputs = outputs;
    for name in ["nmea0183", "tss1", "signalk"] {
        if let Some(toml::Value::Table(p)) = outputs.get_mut(name) {
            p.insert("udp".into(), to.clone().into());
        }
    }
    t.insert("outputs".into(), outputs.into());
    std::fs::write(path, toml::to_string(&t)?)?;
    let count = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let c = count.clone();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while drain.recv(&mut buf).is_ok() {
            c.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    });
    Ok(count)
}

impl Rig {
    fn spawn(daemon: &Path, window_s: f64) -> Result<Self> {
        let imu = Arc::new(Pty::open().context("opening IMU pty")?);
        let compass = Arc::new(Pty::open().context("opening compass pty")?);
        // The GNSS stream's pty: the trial sends nothing on it (the daemon's GNSS is off).
        let gnss = Arc::new(Pty::open().context("opening GNSS pty")?);
        let dir = tempfile::tempdir()?;
        let zport = free_port()?;
        let cfg_path = write_config(
            dir.path(),
            imu.path(),
            compass.path(),
            zport,
            Some(attitude_hz()?),
        )?;
        if let Some(filter) = filter_from_env()? {
            set_filter(&cfg_path, &filter)?;
        }
        let log_path = dir.path().join("daemon.log");
        let drained = if all_outputs() {
            Some(enable_outputs(&cfg_path)?)
        } else {
            None
        };

        eprintln!(
            "latency: daemon {} on {} / {}, zenoh tcp/127.0.0.1:{zport}; {WARMUP_S} s warm-up + \
             {window_s} s measured at {IMU_RATE_HZ} Hz",
            daemon.display(),
            imu.path().display(),
            compass.path().display()
        );
        let spawned_at = Instant::now();
        let child = spawn_daemon(daemon, &cfg_path, &log_path)?;
        Ok(Self {
            child,
            log_path,
            zport,
            spawned_at,
            imu,
            compass,
            gnss,
            drained,
            _dir: dir,
        })
    }

    /// Waits until the daemon's zenoh listener accepts.
    fn wait_for_listener(&mut self, deadline: Instant) -> Result<()> {
        while TcpStream::connect(("127.0.0.1", self.zport)).is_err() {
            fail_if_exited(&mut self.child, &self.log_path)?;
            if Instant::now() > deadline {
                bail!(
                    "daemon's zenoh listener never came up; log:\n{}",
                    daemon_log(&self.log_path)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }

    /// Waits until the daemon holds both ptys open (so no frame is flushed by its serial open).
    fn wait_for_ports(&mut self, deadline: Instant) -> Result<()> {
        let pid = self.child.id();
        while !holds_open(pid, &[self.imu.path(), self.compass.path()]) {
            fail_if_exited(&mut self.child, &self.log_path)?;
            if Instant::now() > deadline {
                bail!(
                    "daemon never opened the ptys; log:\n{}",
                    daemon_log(&self.log_path)
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }
}

/// The bench's zenoh session: attitude arrivals, bad payloads and the daemon's last status.
struct Subscription {
    session: zenoh::Session,
    attitude: zenoh::pubsub::Subscriber<()>,
    status: zenoh::pubsub::Subscriber<()>,
    arrivals: Arc<Mutex<Vec<Arrival>>>,
    bad_payloads: Arc<Mutex<u64>>,
    last_status: Arc<Mutex<Option<serde_json::Value>>>,
}

impl Subscription {
    /// Connects to the daemon, subscribes, and waits for its liveliness token.
    async fn open(zport: u16, capacity: usize, deadline: Instant) -> Result<Self> {
        let keys = Keys::new(&default_prefix());
        let arrivals: Arc<Mutex<Vec<Arrival>>> = Arc::new(Mutex::new(Vec::with_capacity(capacity)));
        let bad_payloads = Arc::new(Mutex::new(0u64));
        let last_status: Arc<Mutex<Option<serde_json::Value>>> = Arc::new(Mutex::new(None));
        let mut zc = zenoh::Config::default();
        let ins = |zc: &mut zenoh::Config, k: &str, v: &str| {
            zc.insert_json5(k, v)
                .map_err(|e| anyhow!("zenoh config {k}: {e}"))
        };
        ins(&mut zc, "mode", "\"peer\"")?;
        ins(
            &mut zc,
            "connect/endpoints",
            &format!("[\"tcp/127.0.0.1:{zport}\"]"),
        )?;
        ins(&mut zc, "listen/endpoints", "[]")?;
        ins(&mut zc, "scouting/multicast/enabled", "false")?;
        let session = zenoh::open(zc)
            .await
            .map_err(|e| anyhow!("zenoh open: {e}"))?;
        let arr = arrivals.clone();
        let bad = bad_payloads.clone();
        let attitude = session
            .declare_subscriber(keys.topic(Topic::Attitude))
            .callback(move |sample| {
                let at = Instant::now();
                match Arrival::decode(at, &sample.payload().to_bytes()) {
                    Some(a) => arr.lock().unwrap().push(a),
                    None => *bad.lock().unwrap() += 1,
                }
            })
            .await
            .map_err(|e| anyhow!("declare subscriber: {e}"))?;
        let ls = last_status.clone();
        let status = session
            .declare_subscriber(keys.topic(Topic::Status))
            .callback(move |sample| {
                if let Some(v) = sample
                    .payload()
                    .try_to_string()
                    .ok()
                    .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
                {
                    *ls.lock().unwrap() = Some(v);
                }
            })
            .await
            .map_err(|e| anyhow!("declare status subscriber: {e}"))?;
        // Liveliness: the daemon's token is visible through our session.
        let alive_key = keys.alive();
        loop {
            let replies = session
                .liveliness()
                .get(&alive_key)
                .timeout(Duration::from_millis(500))
                .await
                .map_err(|e| anyhow!("liveliness get: {e}"))?;
            let mut alive = false;
            while let Ok(r) = replies.recv_async().await {
                alive |= r.result().is_ok();
            }
            if alive {
                break;
            }
            if Instant::now() > deadline {
                bail!("no liveliness token {alive_key} from the daemon");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Ok(Self {
            session,
            attitude,
            status,
            arrivals,
            bad_payloads,
            last_status,
        })
    }

    /// Closes the session; what arrived.
    fn close(self, rt: &tokio::runtime::Runtime) -> Received {
        rt.block_on(async {
            let _ = self.session.close().await;
        });
        drop(self.attitude);
        drop(self.status);
        let last_status = self.last_status.lock().unwrap().take();
        Received {
            arrivals: std::mem::take(&mut *self.arrivals.lock().unwrap()),
            bad_payloads: *self.bad_payloads.lock().unwrap(),
            last_status,
        }
    }
}

/// LATENCY_QUERIERS: concurrent queriers on the bench's session, each a `get` of
/// `{prefix}/**` every 100 ms, counting what comes back.
struct Queries {
    n: usize,
    stop: Arc<AtomicBool>,
    gets: Arc<std::sync::atomic::AtomicU64>,
    replies: Arc<std::sync::atomic::AtomicU64>,
}

/// What the queriers got over the run.
#[derive(Clone, Copy, Debug, Default)]
struct Queried {
    queriers: usize,
    gets: u64,
    replies: u64,
}

impl Queries {
    fn start(rt: &tokio::runtime::Runtime, session: &zenoh::Session, n: usize) -> Self {
        use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
        let q = Self {
            n,
            stop: Arc::new(AtomicBool::new(false)),
            gets: Arc::new(AtomicU64::new(0)),
            replies: Arc::new(AtomicU64::new(0)),
        };
        let selector = format!("{}/**", default_prefix());
        for i in 0..n {
            let (session, selector) = (session.clone(), selector.clone());
            let (stop, gets, replies) = (q.stop.clone(), q.gets.clone(), q.replies.clone());
            rt.spawn(async move {
                // Spread the queriers over the period.
                tokio::time::sleep(Duration::from_millis((i as u64 * 100) / n as u64)).await;
                while !stop.load(Relaxed) {
                    let t = tokio::time::Instant::now();
                    if let Ok(rx) = session.get(&selector).await {
                        gets.fetch_add(1, Relaxed);
                        while let Ok(r) = rx.recv_async().await {
                            if r.result().is_ok() {
                                replies.fetch_add(1, Relaxed);
                            }
                        }
                    }
                    tokio::time::sleep_until(t + Duration::from_millis(100)).await;
                }
            });
        }
        q
    }

    fn stop(self) -> Queried {
        use std::sync::atomic::Ordering::Relaxed;
        self.stop.store(true, Relaxed);
        Queried {
            queriers: self.n,
            gets: self.gets.load(Relaxed),
            replies: self.replies.load(Relaxed),
        }
    }
}

/// What the subscriber received over the run.
struct Received {
    arrivals: Vec<Arrival>,
    bad_payloads: u64,
    last_status: Option<serde_json::Value>,
}

/// What the feeder thread recorded: the write stamp of every IMU frame, the CPU at the
/// window's edges, and its scheduling.
struct Fed {
    written: Vec<Instant>,
    cpu: [Option<CpuMark>; 2],
    sched: String,
}

/// Feeds the streams in real time on its own thread; stamps every IMU frame; samples CPU at
/// the window's edges.
fn start_feeder(
    plan: Plan,
    rig: &Rig,
    stop: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<Result<Fed>>> {
    let (imu, compass, gnss) = (rig.imu.clone(), rig.compass.clone(), rig.gnss.clone());
    let pid = rig.child.id();
    let Plan {
        chunks,
        first_measured,
        end_measured,
        ..
    } = plan;
    let handle =
        std::thread::Builder::new()
            .name("feeder".into())
            .spawn(move || -> Result<Fed> {
                let sched = feeder_realtime();
                let mut written: Vec<Instant> = Vec::with_capacity(end_measured + 2000);
                let mut cpu = [None; 2];
                let mut cpu_err = None;
                let mut bad_t = 0usize;
                let outs = attituded::stream::PerPort::from_fn(|p| match p {
                    Port::Imu => imu.master(),
                    Port::Compass => compass.master(),
                    Port::Gnss => gnss.master(),
                });
                feeder::feed(chunks, &outs, 1.0, &stop, |c, at| {
                    if c.port != Port::Imu {
                        return;
                    }
                    let k = written.len();
                    if ((c.t_s * IMU_RATE_HZ).round() as usize) != k {
                        bad_t += 1;
                    }
                    written.push(at);
                    // Read after stamping: it only delays the next write, not this frame.
                    if k + 1 == first_measured || k + 1 == end_measured {
                        let i = usize::from(k + 1 == end_measured);
                        match cpu_mark(pid) {
                            Ok(m) => cpu[i] = Some(m),
                            Err(e) => cpu_err = Some(e),
                        }
                    }
                })?;
                if let Some(e) = cpu_err {
                    return Err(e.context("reading daemon CPU"));
                }
                if bad_t > 0 {
                    bail!("{bad_t} IMU chunks off the 1 kHz grid: frame index mapping invalid");
                }
                Ok(Fed {
                    written,
                    cpu,
                    sched,
                })
            })?;
    Ok(handle)
}

/// The machine while the feeder ran: every other process's CPU and the jitter probe.
struct Machine {
    others_pct: f64,
    busiest: String,
    /// Sorted wake-up delays of the probe, ns.
    probe_late: Vec<u64>,
    probe_stalled_pct: f64,
}

/// Watches the machine until the feeder is done; exits the process if the daemon dies.
fn watch_machine(rig: &mut Rig, feeder: &std::thread::JoinHandle<Result<Fed>>) -> Result<Machine> {
    let pid = rig.child.id();
    let probe_stop = Arc::new(AtomicBool::new(false));
    let probe = jitter_probe(probe_stop.clone());
    let skip = [pid, std::process::id()];
    let feed_t0 = Instant::now();
    let mut prev = all_ticks(&skip);
    let mut other_ticks = 0u64;
    let mut busiest: HashMap<String, u64> = HashMap::new();
    while !feeder.is_finished() {
        std::thread::sleep(Duration::from_millis(POLL_MS));
        let now = all_ticks(&skip);
        for (p, t) in &now {
            let d = t.saturating_sub(prev.get(p).copied().unwrap_or(0));
            if d > 0 {
                other_ticks += d;
                let comm = std::fs::read_to_string(format!("/proc/{p}/comm")).unwrap_or_default();
                *busiest.entry(comm.trim().to_string()).or_default() += d;
            }
        }
        prev = now;
        if let Some(st) = rig.child.try_wait()? {
            // The feeder may block on a full pty; report and leave.
            eprintln!(
                "daemon exited during the run ({st}); log:\n{}",
                daemon_log(&rig.log_path)
            );
            std::process::exit(1);
        }
    }
    let others_pct = other_ticks as f64 / clk_tck() / feed_t0.elapsed().as_secs_f64() * 100.0;
    let mut busiest: Vec<(String, u64)> = busiest.into_iter().collect();
    busiest.sort_by_key(|b| std::cmp::Reverse(b.1));
    busiest.truncate(3);
    let busiest = busiest
        .iter()
        .map(|(c, t)| {
            format!(
                "{c} {:.0} %",
                *t as f64 / clk_tck() / feed_t0.elapsed().as_secs_f64() * 100.0
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    probe_stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut probe_late = probe.join().map_err(|_| anyhow!("probe panicked"))?;
    let probe_stalled_pct = probe_late.iter().filter(|&&l| l > 1_000_000).sum::<u64>() as f64
        / 1e9
        / feed_t0.elapsed().as_secs_f64()
        * 100.0;
    probe_late.sort_unstable();
    Ok(Machine {
        others_pct,
        busiest,
        probe_late,
        probe_stalled_pct,
    })
}

/// The daemon's process at the end of the feed.
struct Process {
    hwm_kb: u64,
    rss_kb: u64,
    switches: u64,
    threads: usize,
}

fn read_process(pid: u32) -> Result<Process> {
    Ok(Process {
        hwm_kb: status_kb(pid, "VmHWM:")?,
        rss_kb: status_kb(pid, "VmRSS:")?,
        switches: ctxt_switches(pid),
        threads: std::fs::read_dir(format!("/proc/{pid}/task")).map_or(0, |d| d.count()),
    })
}

/// How the daemon stopped on SIGTERM.
struct Exit {
    ms: f64,
    desc: String,
    clean: bool,
}

/// Sends SIGTERM and waits up to 10 s (then kills).
fn stop_daemon(rig: &mut Rig) -> Result<Exit> {
    let pid = rig.child.id();
    let term_at = Instant::now();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGTERM,
    )?;
    let mut exit = None;
    while term_at.elapsed() < Duration::from_secs(10) {
        if let Some(st) = rig.child.try_wait()? {
            exit = Some(st);
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let ms = term_at.elapsed().as_secs_f64() * 1e3;
    let desc = match exit {
        Some(st) => format!("{st}"),
        None => {
            let _ = rig.child.kill();
            let _ = rig.child.wait();
            "did not exit within 10 s of SIGTERM, killed".into()
        }
    };
    Ok(Exit {
        ms,
        desc,
        clean: exit.map(|s| s.success()).unwrap_or(false),
    })
}

/// Instant <-> Unix time, to split latency at the daemon's read stamp (same host clock).
type Anchor = (Instant, f64);

/// LATENCY_DUMP=DIR writes the raw stamps (ns since the first IMU write) for analysis.
fn dump(d: &Path, written: &[Instant], arrivals: &[Arrival], anchor: Anchor) -> Result<()> {
    std::fs::create_dir_all(d)?;
    let t0 = written[0];
    let ns = |t: Instant| {
        if t >= t0 {
            (t - t0).as_nanos() as i64
        } else {
            -((t0 - t).as_nanos() as i64)
        }
    };
    let mut w = String::from("k,written_ns\n");
    for (k, t) in written.iter().enumerate() {
        w += &format!("{k},{}\n", ns(*t));
    }
    std::fs::write(d.join("written.csv"), w)?;
    let mut a = String::from("imu_time_s,arrival_ns,read_ns,status\n");
    for x in arrivals {
        let read_ns = ((x.time_unix_s - anchor.1) * 1e9) as i64 - ns(anchor.0);
        a += &format!("{},{},{read_ns},{}\n", x.imu_time_s, ns(x.at), x.status);
    }
    std::fs::write(d.join("arrivals.csv"), a)?;
    eprintln!("latency: raw stamps written to {}", d.display());
    Ok(())
}

/// The samples matched to the frames they came from.
struct Matched {
    /// Frame offset j and how many samples agreed on it.
    offset: i64,
    offset_votes: u64,
    early: u64,
    off_grid: u64,
    out_of_order: u64,
    duplicates: u64,
    expected: usize,
    /// Latency of each measured frame's first sample, sorted, ns.
    lat_ns: Vec<u64>,
    statuses: HashMap<String, u64>,
    /// The split at the daemon's read stamp, µs.
    to_read_us: Vec<f64>,
    read_to_sub_us: Vec<f64>,
    /// The five worst (latency ns, frame).
    worst: Vec<(u64, usize)>,
}

/// Matches samples to frames (see the frame mapping in the header).
fn match_samples(
    arrivals: &[Arrival],
    written: &[Instant],
    anchor: Anchor,
    first_measured: usize,
    end_measured: usize,
    stride: usize,
) -> Result<Matched> {
    // Offset j (frames the daemon never decoded): the most common value of
    // (last frame stamped before arrival − n). Not the minimum: a feeder preempted between
    // its write and its stamp makes one sample look as if it came before its frame.
    let latest = |at: Instant| written.partition_point(|w| *w <= at) as i64 - 1;
    let mut votes: HashMap<i64, u64> = HashMap::new();
    for a in arrivals {
        *votes
            .entry(latest(a.at) - (a.imu_time_s * IMU_RATE_HZ).round() as i64)
            .or_default() += 1;
    }
    let (offset, offset_votes) = votes
        .iter()
        .map(|(&o, &n)| (o, n))
        .max_by_key(|&(o, n)| (n, -o))
        .ok_or_else(|| anyhow!("no samples to match"))?;
    let mut early = 0u64; // arrived before its frame's write stamp (stamp delayed by preemption)
    let mut off_grid = 0u64; // imu_time_s not a whole number of frames
    let mut seen: HashMap<usize, u32> = HashMap::new();
    let mut lat_ns: Vec<u64> = Vec::with_capacity(end_measured - first_measured);
    let mut out_of_order = 0u64;
    let mut last_k: i64 = -1;
    let mut statuses: HashMap<String, u64> = HashMap::new();
    let (mut to_read_us, mut read_to_sub_us) = (Vec::new(), Vec::new());
    let mut worst: Vec<(u64, usize)> = Vec::with_capacity(end_measured - first_measured);
    for a in arrivals {
        let x = a.imu_time_s * IMU_RATE_HZ;
        if (x - x.round()).abs() > 0.01 {
            off_grid += 1;
        }
        let k = x.round() as i64 + offset;
        if k < last_k {
            out_of_order += 1;
        }
        last_k = last_k.max(k);
        if k < 0 || k as usize >= written.len() {
            continue;
        }
        let k = k as usize;
        if !(first_measured..end_measured).contains(&k) {
            continue;
        }
        *statuses.entry(a.status.clone()).or_default() += 1;
        let n = seen.entry(k).or_default();
        *n += 1;
        if *n > 1 {
            continue;
        }
        if a.at < written[k] {
            early += 1;
        }
        let l = a.at.saturating_duration_since(written[k]).as_nanos() as u64;
        lat_ns.push(l);
        // Daemon read stamp relative to the write and to the arrival, µs.
        let read_us =
            (a.time_unix_s - anchor.1) * 1e6 - (written[k] - anchor.0).as_secs_f64() * 1e6;
        if read_us.is_finite() {
            to_read_us.push(read_us);
            read_to_sub_us.push(l as f64 / 1e3 - read_us);
        }
        worst.push((l, k));
    }
    if lat_ns.is_empty() {
        bail!("no samples in the measured window");
    }
    lat_ns.sort_unstable();
    // Worst samples, to see whether the tail clusters.
    worst.sort_unstable_by(|a, b| b.cmp(a));
    worst.truncate(5);
    Ok(Matched {
        offset,
        offset_votes,
        early,
        off_grid,
        out_of_order,
        duplicates: seen.values().map(|&n| u64::from(n - 1)).sum(),
        expected: (first_measured..end_measured)
            .filter(|k| k % stride == 0)
            .count(),
        lat_ns,
        statuses,
        to_read_us,
        read_to_sub_us,
        worst,
    })
}

/// The latency distribution, µs.
struct Latency {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
    mean: f64,
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn latency(sorted_ns: &[u64]) -> Latency {
    Latency {
        p50: us(pct(sorted_ns, 50.0)),
        p99: us(pct(sorted_ns, 99.0)),
        p999: us(pct(sorted_ns, 99.9)),
        max: us(*sorted_ns.last().unwrap_or(&0)),
        mean: sorted_ns.iter().sum::<u64>() as f64 / sorted_ns.len().max(1) as f64 / 1e3,
    }
}

/// The daemon's and the bench's CPU over the window, % of one core.
struct Cpu {
    wall_s: f64,
    daemon_pct: f64,
    bench_pct: f64,
}

fn cpu_over_window(cpu: [Option<CpuMark>; 2]) -> Result<Cpu> {
    let (Some(c0), Some(c1)) = (cpu[0], cpu[1]) else {
        bail!("CPU was not sampled at the window's edges");
    };
    let wall_s = (c1.at - c0.at).as_secs_f64();
    Ok(Cpu {
        wall_s,
        daemon_pct: (c1.daemon - c0.daemon) as f64 / clk_tck() / wall_s * 100.0,
        bench_pct: (c1.bench - c0.bench) as f64 / clk_tck() / wall_s * 100.0,
    })
}

fn run(rig: &mut Rig, plan: Plan) -> Result<()> {
    let pid = rig.child.id();
    let (window_s, first_measured, end_measured) =
        (plan.window_s, plan.first_measured, plan.end_measured);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;

    // 1. Daemon up: its zenoh listener accepts, then we connect and see its liveliness token.
    let deadline = Instant::now() + Duration::from_secs(30);
    rig.wait_for_listener(deadline)?;
    let capacity = (end_measured + 10_000).max(100_000);
    let sub = rt.block_on(Subscription::open(rig.zport, capacity, deadline))?;
    let queries = Queries::start(&rt, &sub.session, queriers()?);
    // 2. Both ports open in the daemon (so no frame is flushed by its serial open).
    rig.wait_for_ports(deadline)?;
    let up_s = rig.spawned_at.elapsed().as_secs_f64();
    eprintln!("latency: daemon pid {pid} up after {up_s:.2} s; feeding");

    let anchor: Anchor = (
        Instant::now(),
        attituded::daemon::input::serial::unix_now_s(),
    );
    // 3. Feed in real time; meanwhile watch the machine (it is shared) and the jitter probe.
    let stop = Arc::new(AtomicBool::new(false));
    let feeder = start_feeder(plan, rig, stop)?;
    let machine = watch_machine(rig, &feeder)?;
    let fed = feeder.join().map_err(|_| anyhow!("feeder panicked"))??;
    // Let the last samples in.
    std::thread::sleep(Duration::from_millis(200));
    let process = read_process(pid)?;

    // 4. Stop the daemon.
    let queried = queries.stop();
    let exit = stop_daemon(rig)?;
    let received = sub.close(&rt);

    // 5. Match samples to frames.
    if received.arrivals.is_empty() {
        bail!(
            "no attitude samples arrived; daemon log:\n{}",
            daemon_log(&rig.log_path)
        );
    }
    if let Ok(d) = std::env::var("LATENCY_DUMP") {
        dump(Path::new(&d), &fed.written, &received.arrivals, anchor)?;
    }
    let m = match_samples(
        &received.arrivals,
        &fed.written,
        anchor,
        first_measured,
        end_measured,
        stride()?,
    )?;
    let cpu = cpu_over_window(fed.cpu)?;
    let measured_s = (fed.written[end_measured - 1] - fed.written[first_measured]).as_secs_f64();
    report(&Report {
        window_s,
        measured_s,
        up_s,
        received: &received,
        fed: &fed,
        matched: &m,
        cpu: &cpu,
        machine: &machine,
        process: &process,
        exit: &exit,
        log_path: &rig.log_path,
        queried,
        stride: stride()?,
        drained: rig
            .drained
            .as_ref()
            .map(|c| c.load(std::sync::atomic::Ordering::Relaxed)),
    });
    Ok(())
}

/// Everything the report prints.
struct Report<'a> {
    window_s: f64,
    measured_s: f64,
    up_s: f64,
    received: &'a Received,
    fed: &'a Fed,
    matched: &'a Matched,
    cpu: &'a Cpu,
    machine: &'a Machine,
    process: &'a Process,
    exit: &'a Exit,
    log_path: &'a Path,
    queried: Queried,
    stride: usize,
    /// Datagrams of the byte-stream outputs drained (LATENCY_OUTPUTS=all).
    drained: Option<u64>,
}

/// The text report, then one line of JSON with the headline figures.
fn report(r: &Report<'_>) {
    let m = r.matched;
    let (window_s, measured_s) = (r.window_s, r.measured_s);
    let (offset, early, off_grid, out_of_order, duplicates) =
        (m.offset, m.early, m.off_grid, m.out_of_order, m.duplicates);
    let bad_payloads = r.received.bad_payloads;
    let expected = m.expected;
    let received = m.lat_ns.len();
    let missing = expected - received;
    let lat_ns = &m.lat_ns;
    let Latency {
        p50,
        p99,
        p999,
        max,
        mean,
    } = latency(lat_ns);
    let over = |t_us: u64| lat_ns.iter().filter(|&&l| l > t_us * 1000).count();
    let (cpu_pct, bench_pct, cpu_wall) = (r.cpu.daemon_pct, r.cpu.bench_pct, r.cpu.wall_s);
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    let hwm_mb = r.process.hwm_kb as f64 / 1024.0;
    let (others_pct, busiest) = (r.machine.others_pct, &r.machine.busiest);
    let probe_late = &r.machine.probe_late;
    let probe_stalled_pct = r.machine.probe_stalled_pct;
    let (switches, threads) = (r.process.switches, r.process.threads);
    let written = &r.fed.written;
    let (exit_ms, exit_desc) = (r.exit.ms, &r.exit.desc);
    let up_s = r.up_s;

    println!("attituded end-to-end latency (pty write of last byte -> zenoh subscriber, loopback)");
    println!(
        "  measured window     {measured_s:.2} s ({window_s} s requested, after {WARMUP_S} s warm-up)"
    );
    println!(
        "  samples             {received} of {expected} frames (missing {missing}, duplicates {duplicates}, \
         out of order {out_of_order}, bad payloads {bad_payloads}, off-grid imu_time {off_grid})"
    );
    println!(
        "  frame offset j      {offset} (frames before the daemon's first decoded one; expect 0), \
         agreed by {:.1} % of samples; {early} sample(s) arrived before their frame's write \
         stamp (feeder preempted between write and stamp; counted as 0 µs)",
        m.offset_votes as f64 / r.received.arrivals.len() as f64 * 100.0
    );
    println!("  feeder scheduling   {}", r.fed.sched);
    println!("  latency p50         {p50:.1} µs");
    println!("  latency p99         {p99:.1} µs");
    println!("  latency p99.9       {p999:.1} µs");
    println!("  latency max         {max:.1} µs   (mean {mean:.1} µs)");
    println!(
        "  tail                {} > 300 µs, {} > 1 ms, {} > 5 ms",
        over(300),
        over(1000),
        over(5000)
    );
    println!(
        "  worst (µs @ frame)  {}",
        m.worst
            .iter()
            .map(|(l, k)| format!("{:.0} @ {k}", us(*l)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !m.to_read_us.is_empty() {
        let fpct = |v: &[f64], p: f64| {
            let mut v = v.to_vec();
            v.sort_by(|a, b| a.total_cmp(b));
            let r = ((p / 100.0) * v.len() as f64).ceil() as usize;
            v[r.clamp(1, v.len()) - 1]
        };
        println!(
            "  split at daemon read  write->read p50 {:.0} / p99 {:.0} / max {:.0} µs; \
             read->subscriber p50 {:.0} / p99 {:.0} / max {:.0} µs (read stamp = time_unix_s; \
             a read carrying several frames stamps them all)",
            fpct(&m.to_read_us, 50.0),
            fpct(&m.to_read_us, 99.0),
            fpct(&m.to_read_us, 100.0),
            fpct(&m.read_to_sub_us, 50.0),
            fpct(&m.read_to_sub_us, 99.0),
            fpct(&m.read_to_sub_us, 100.0)
        );
    }
    if let Some(st) = &r.received.last_status {
        let g = |path: &str| st.pointer(path).cloned().unwrap_or(serde_json::Value::Null);
        println!(
            "  daemon's last status imu frames {}, seq_gaps {}, frames_lost {}, crc errors {}; \
             queue drops {}, max depth {}; health {}; filter {}",
            g("/imu/frames"),
            g("/imu/seq_gaps"),
            g("/imu/frames_lost"),
            g("/imu/checksum_errors"),
            g("/queue/drops"),
            g("/queue/max_depth"),
            g("/health"),
            g("/filter/kind")
        );
    } else {
        println!("  daemon's last status (none received)");
    }
    println!("  statuses in window  {:?}", m.statuses);
    if let Some(st) = &r.received.last_status {
        let outs = st["outputs"].as_array().cloned().unwrap_or_default();
        if !outs.is_empty() {
            let each: Vec<String> = outs
                .iter()
                .map(|o| {
                    format!(
                        "{} {} frames, {} dropped",
                        o["profile"], o["frames"], o["dropped"]
                    )
                })
                .collect();
            println!(
                "  outputs             {}; {} datagrams drained",
                each.join("; "),
                r.drained.unwrap_or(0)
            );
        }
    }
    println!(
        "  daemon CPU          {cpu_pct:.2} % of one core over {cpu_wall:.2} s ({:.1} µs a frame)",
        cpu_pct / 100.0 / IMU_RATE_HZ * 1e6
    );
    println!(
        "  publishing          attitude at {:.0} Hz (every {} frame(s)); {} querier(s): {} gets, {} replies",
        IMU_RATE_HZ / r.stride as f64,
        r.stride,
        r.queried.queriers,
        r.queried.gets,
        r.queried.replies
    );
    println!(
        "  machine CPU         ({ncpu} cores, % of one core) daemon {cpu_pct:.1}, this bench \
         {bench_pct:.1}, all other processes {others_pct:.1} (top: {busiest}){}",
        if others_pct > 20.0 {
            "  <- other load during the run"
        } else {
            ""
        }
    );
    println!(
        "  host jitter probe   1 ms sleeps in this process woke late by p50 {:.0} / p99 {:.0} / \
         p99.9 {:.0} / max {:.0} µs ({} wake-ups > 1 ms late); stalls here are the host's, not the daemon's",
        us(pct(probe_late, 50.0)),
        us(pct(probe_late, 99.0)),
        us(pct(probe_late, 99.9)),
        us(*probe_late.last().unwrap_or(&0)),
        probe_late.iter().filter(|&&l| l > 1_000_000).count()
    );
    println!(
        "                      time lost in wake-ups > 1 ms late: {:.2} % of the run \
         (compare: {:.2} % of samples > 1 ms)",
        probe_stalled_pct,
        over(1000) as f64 / received as f64 * 100.0
    );
    println!(
        "  daemon threads      {threads}; {:.1} context switches per IMU frame over the run \
         ({switches} in all)",
        switches as f64 / written.len().max(1) as f64
    );
    println!(
        "  daemon peak RSS     {hwm_mb:.1} MB (VmHWM; VmRSS at end {:.1} MB)",
        r.process.rss_kb as f64 / 1024.0
    );
    println!("  daemon start-up     {up_s:.2} s to zenoh + both ports open");
    println!("  daemon exit         {exit_ms:.1} ms after SIGTERM: {exit_desc}");
    println!(
        "  targets             p99 ≤ 1000 µs: {}, CPU ≤ 10 %: {}, RSS ≤ 50 MB: {}; \
         aim p99 ≤ 300 µs: {}, CPU ≤ 5 %: {}, RSS ≤ 30 MB: {}",
        ok(p99 <= 1000.0),
        ok(cpu_pct <= 10.0),
        ok(hwm_mb <= 50.0),
        ok(p99 <= 300.0),
        ok(cpu_pct <= 5.0),
        ok(hwm_mb <= 30.0)
    );
    let log = daemon_log(r.log_path);
    if !log.trim().is_empty() {
        println!("  daemon log (warn and above):");
        for l in log.lines().take(40) {
            println!("    {l}");
        }
    }
    let json = serde_json::json!({
        "bench": "latency",
        "rate_hz": IMU_RATE_HZ,
        "duration_s": (measured_s * 1000.0).round() / 1000.0,
        "samples": received,
        "expected": expected,
        "missing": missing,
        "duplicates": duplicates,
        "frame_offset": offset,
        "early_stamps": early,
        "p50_us": (p50 * 10.0).round() / 10.0,
        "p99_us": (p99 * 10.0).round() / 10.0,
        "p999_us": (p999 * 10.0).round() / 10.0,
        "max_us": (max * 10.0).round() / 10.0,
        "mean_us": (mean * 10.0).round() / 10.0,
        "cpu_pct": (cpu_pct * 100.0).round() / 100.0,
        "other_load_pct": others_pct.round(),
        "probe_p99_us": (us(pct(probe_late, 99.0)) * 10.0).round() / 10.0,
        "probe_stalled_pct": (probe_stalled_pct * 100.0).round() / 100.0,
        "probe_max_us": (us(*probe_late.last().unwrap_or(&0)) * 10.0).round() / 10.0,
        "ctxt_switches_per_frame": (switches as f64 / written.len().max(1) as f64 * 10.0).round() / 10.0,
        "peak_rss_mb": (hwm_mb * 10.0).round() / 10.0,
        "exit_ms": (exit_ms * 10.0).round() / 10.0,
        "exit_clean": r.exit.clean,
        "all_outputs": r.drained.is_some(),
        "attitude_hz": IMU_RATE_HZ / r.stride as f64,
        "queriers": r.queried.queriers,
        "gets": r.queried.gets,
    });
    println!("{json}");
    let _ = std::io::stdout().flush();
}

/// The simulated device should write on time whatever the host's load (a real IMU does), so
/// the feeder thread asks for SCHED_FIFO 10 (root or CAP_SYS_NICE); LATENCY_FEEDER_RT=0 keeps
/// it at normal priority. The daemon's own scheduling is left as configured.
fn feeder_realtime() -> String {
    if std::env::var("LATENCY_FEEDER_RT").is_ok_and(|v| v == "0") {
        return "normal (LATENCY_FEEDER_RT=0)".into();
    }
    let param = libc::sched_param { sched_priority: 10 };
    // SAFETY: plain syscall on the calling thread with a valid parameter.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        "SCHED_FIFO 10 (the simulated device writes on time under load)".into()
    } else {
        format!(
            "normal (SCHED_FIFO refused: {})",
            std::io::Error::from_raw_os_error(rc)
        )
    }
}

fn ok(b: bool) -> &'static str {
    if b { "ok" } else { "MISSED" }
}
