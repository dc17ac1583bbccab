//! `attituded demo`: the embedded default. The simulator writes the default trial (the source
//! report's sea trial, docs/source-report.md §3.7) with a 5 Hz GNSS receiver (unless
//! `--no-gnss`) into three pseudo-terminals in real time (× `--speed`), the full daemon reads
//! them with zenoh in peer mode on loopback, a zenoh subscriber prints a live line, and at the
//! end the estimate is compared with the simulator's truth. `--no-daemon` only feeds the
//! ports, for an `attituded run` of one's own.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde_json::Value;

use attituded::contract::{Keys, Topic};
use attituded::daemon;
use attituded::daemon::config::{Config, DEFAULT_LISTEN};
use attituded::settings::ReplaySettings;
use attituded::stream::pty::{self, Pty};
use attituded::stream::{PerPort, Port, feeder};
use attituded::tools::sim::{SimConfig, SimEvent, Simulator, TruthRow};

use crate::cli::DemoArgs;

/// The example configuration in config/, which the demo runs.
const EXAMPLE_CONFIG: &str = include_str!("../../config/attituded.toml");

/// Set while the live line is on the terminal without its newline: a log line clears it
/// first (and the next update draws it again, below the log line).
static LIVE_LINE: AtomicBool = AtomicBool::new(false);

/// stderr for the log lines, which never land glued onto the end of the live line.
struct LogWriter;

impl Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut err = std::io::stderr().lock();
        if LIVE_LINE.swap(false, Ordering::Relaxed) {
            err.write_all(b"\r\x1b[K")?;
        }
        err.write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Warnings and errors (or RUST_LOG's choice) to stderr, through `LogWriter`.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| LogWriter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
}

/// How to run this program again, as it was invoked: `target/release/attituded` when that
/// is how it was started, else `attituded`.
fn program() -> String {
    std::env::args()
        .next()
        .filter(|a| a.contains('/'))
        .unwrap_or_else(|| "attituded".to_string())
}

/// The daemon's endpoint: `--listen`, else the default one when it is free, else a free port
/// on loopback (said, with the reason).
fn endpoint(listen: Option<&str>) -> Result<String> {
    if let Some(e) = listen {
        return Ok(e.to_string());
    }
    let default = DEFAULT_LISTEN.trim_start_matches("tcp/");
    match std::net::TcpListener::bind(default) {
        Ok(l) => {
            drop(l);
            Ok(DEFAULT_LISTEN.to_string())
        }
        Err(e) => {
            let other = format!("tcp/127.0.0.1:{}", free_port()?);
            println!("demo: {DEFAULT_LISTEN} is taken ({e}; another daemon?): using {other}");
            Ok(other)
        }
    }
}

pub fn run(args: &DemoArgs) -> Result<()> {
    init_logging();
    anyhow::ensure!(
        args.speed.is_finite() && args.speed > 0.0,
        "demo: --speed {}: must be > 0",
        args.speed
    );
    anyhow::ensure!(
        args.duration.is_finite() && args.duration > 0.0,
        "demo: --duration {}: must be > 0",
        args.duration
    );
    let ptys = PerPort::try_from_fn(|_| Pty::open()).context("demo: opening a pseudo-terminal")?;
    std::fs::create_dir_all(&args.link_dir)
        .with_context(|| format!("demo: {}", args.link_dir.display()))?;
    let links = PerPort::from_fn(|p| args.link_dir.join(p.as_str()));
    let mut shown = Vec::new();
    for (p, link) in links.iter() {
        pty::link(ptys[p].path(), link)
            .with_context(|| format!("demo: linking {}", link.display()))?;
        shown.push(format!(
            "{p} {} -> {}",
            link.display(),
            ptys[p].path().display()
        ));
    }
    println!("simulated sensors: {}", shown.join(", "));
    let sim_cfg = SimConfig {
        duration_s: args.duration,
        seed: args.seed,
        gnss_rate_hz: if args.no_gnss {
            0.0
        } else {
            attituded::tools::sweep::GNSS_RATE_HZ
        },
        ..SimConfig::default()
    };
    // What a boat with the simulated installation would have in its [estimator].
    let settings = ReplaySettings::for_simulation(&sim_cfg);
    let truth: Arc<Mutex<Vec<TruthRow>>> = Arc::default();
    let done = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    // With the daemon, nothing is lost (a pty's writer waits for its reader). Alone, the feed
    // keeps time whether or not anything reads, as a device does.
    let overflow = if args.no_daemon {
        feeder::Overflow::Drop
    } else {
        feeder::Overflow::Block
    };
    let feeder = {
        let (truth, done, stop, speed) = (truth.clone(), done.clone(), stop.clone(), args.speed);
        let masters = PerPort::try_from_fn(|p| ptys[p].master().try_clone())?;
        let links = links.clone();
        std::thread::spawn(move || {
            let sim = Simulator::new(sim_cfg);
            let chunks = sim.filter_map(|ev| match ev {
                SimEvent::Chunk(c) => Some(c),
                SimEvent::Truth(t) => {
                    if let Ok(mut v) = truth.lock() {
                        v.push(t);
                    }
                    None
                }
            });
            let outs = masters.map(|_, m| m);
            // The first chunk that finds a port's buffer full: nothing is reading that port.
            let mut said = PerPort::from_fn(|_| false);
            let r = feeder::feed_with(chunks, &outs, speed, overflow, &stop, |c, _, whole| {
                if !whole && !std::mem::replace(&mut said[c.port], true) {
                    println!(
                        "demo: nothing reads {} ({}): its buffer is full, and what does not fit is dropped, as a UART drops it",
                        c.port,
                        links[c.port].display()
                    );
                }
            });
            done.store(true, Ordering::Relaxed);
            r
        })
    };
    if args.no_daemon {
        let gnss = if args.no_gnss {
            " --no-gnss".to_string()
        } else {
            format!(" --gnss-port {}", links[Port::Gnss].display())
        };
        println!(
            "feeding {:.0} s at {}x for {:.1} s; run: {} run --config config/attituded.toml --imu-port {} --compass-port {}{gnss}",
            args.duration,
            args.speed,
            args.duration / args.speed,
            program(),
            links[Port::Imu].display(),
            links[Port::Compass].display(),
        );
        let stats = feeder
            .join()
            .map_err(|_| anyhow::anyhow!("demo: feeder panicked"))??;
        println!("done: {}", feed_summary(&stats, !args.no_gnss));
        return Ok(());
    }

    let endpoint = endpoint(args.listen.as_deref())?;
    let mut cfg = Config::parse(EXAMPLE_CONFIG, "config/attituded.toml (embedded)")?;
    cfg.estimator = settings.estimator;
    cfg.compass.deviation_deg = settings.compass_deviation_deg;
    cfg.compass.declination_deg = settings.compass_declination_deg;
    cfg.imu.port = ptys[Port::Imu].path().to_path_buf();
    cfg.compass.port = ptys[Port::Compass].path().to_path_buf();
    if args.no_gnss {
        cfg.gnss.source = attituded::daemon::config::GnssSource::None;
    } else {
        cfg.gnss.source = attituded::daemon::config::GnssSource::Serial;
        cfg.gnss.port = ptys[Port::Gnss].path().to_path_buf();
    }
    cfg.zenoh.listen = vec![endpoint.clone()];
    cfg.zenoh.multicast_scouting = Some(false);
    let flags = attituded::daemon::config::Overrides {
        nmea_udp: args.nmea_udp.clone(),
        record_dir: args.record.clone(),
        ..Default::default()
    };
    let mut cfg = cfg.with_overrides(&flags, "demo flags")?;
    // A demo's recording is there to be looked at.
    cfg.record.mcap = cfg.record.dir.is_some();
    if let Some(a) = &cfg.outputs.nmea0183.udp {
        println!("daemon: NMEA 0183 (HDT, ROT, XDR) to udp {a}");
    }
    if let Some(d) = &cfg.record.dir {
        println!(
            "daemon: recording under {} (per segment: the raw capture, and run.mcap to open in \
             Foxglove)",
            d.display()
        );
    }
    let prefix = cfg.key_prefix();
    // The motion key carries heave, on unless configured off.
    let names: Vec<&str> = Topic::ALL
        .into_iter()
        .filter(|&t| t != Topic::Motion || cfg.estimator.heave.enabled)
        .map(Topic::name)
        .collect();
    println!(
        "daemon: zenoh peer listening on {endpoint}, keys {prefix}/{{{}}}",
        names.join(",")
    );
    let connect = if endpoint == DEFAULT_LISTEN {
        String::new()
    } else {
        format!(" -e {endpoint}")
    };
    println!(
        "watch it from another terminal: {} monitor{connect}",
        program()
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let result = rt.block_on(async {
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let daemon = tokio::spawn(daemon::run(cfg, async {
            let _ = stop_rx.await;
        }));
        let watched = watch(&endpoint, &prefix, &done, args.duration, args.speed).await;
        stop.store(true, Ordering::Relaxed);
        let _ = stop_tx.send(());
        let stopped = daemon
            .await
            .map_err(|e| anyhow::anyhow!("demo: daemon task: {e}"))?;
        stopped?;
        watched
    });
    // A feed that has not ended is blocked on a port whose buffer nothing empties (the daemon
    // never opened it): it is left behind, for the process's exit to end, and said.
    if done.load(Ordering::Relaxed) || feeder.is_finished() {
        let _ = feeder.join();
    } else {
        println!(
            "demo: the feed did not end: a port's buffer is full and nothing reads it (did the daemon open the ports? its log says)"
        );
    }
    let seen = result?;
    let truth = truth.lock().map(|t| t.clone()).unwrap_or_default();
    report(&seen, &truth);
    Ok(())
}

/// What the subscriber saw.
#[derive(Default)]
struct Seen {
    attitude: Vec<(f64, [f64; 3])>,
    last_bias: Option<(f64, [f64; 3], [f64; 3])>,
    /// The last status published while the simulator was still feeding: the run's, not the
    /// silence after it (the ports go quiet when the feed ends, and the health with them).
    status_while_fed: Option<Value>,
    /// Status messages by health while the simulator was feeding.
    health_while_fed: std::collections::BTreeMap<String, u64>,
    /// Indexed by `Topic::index`.
    messages: [u64; 5],
}

fn arr3(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    Some([
        a.first()?.as_f64()?,
        a.get(1)?.as_f64()?,
        a.get(2)?.as_f64()?,
    ])
}

async fn watch(
    endpoint: &str,
    prefix: &str,
    done: &AtomicBool,
    duration_s: f64,
    speed: f64,
) -> Result<Seen> {
    let mut zc = zenoh::Config::default();
    let set = |zc: &mut zenoh::Config, k: &str, v: &str| {
        zc.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("demo: zenoh config {k}: {e}"))
    };
    set(&mut zc, "mode", "\"peer\"")?;
    set(&mut zc, "connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    set(&mut zc, "scouting/multicast/enabled", "false")?;
    set(&mut zc, "listen/endpoints", "[]")?;
    let session = zenoh::open(zc)
        .await
        .map_err(|e| anyhow::anyhow!("demo: zenoh subscriber: {e}"))?;
    let sub = session
        .declare_subscriber(Keys::new(prefix).all())
        .await
        .map_err(|e| anyhow::anyhow!("demo: subscribe: {e}"))?;
    let tty = std::io::stdout().is_terminal();
    let mut seen = Seen::default();
    let (mut last_print, mut done_at) = (Instant::now(), None::<Instant>);
    let print_every = Duration::from_millis(if tty { 250 } else { 5000 });
    let deadline = Instant::now() + Duration::from_secs_f64(duration_s / speed + 30.0);
    let mut line = String::new();
    loop {
        if done.load(Ordering::Relaxed) && done_at.is_none() {
            done_at = Some(Instant::now());
            // The live line is finished: what follows (the daemon noticing the silence, the
            // summary) goes below it.
            if tty && LIVE_LINE.swap(false, Ordering::Relaxed) {
                println!();
            }
        }
        // The last messages are in within a few ms; before the daemon's 1 s of IMU silence
        // (which it would log as the IMU lost) the demo stops it.
        if done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(800))
            || Instant::now() > deadline
        {
            break;
        }
        let sample = match tokio::time::timeout(Duration::from_millis(100), sub.recv_async()).await
        {
            Ok(Ok(s)) => s,
            Ok(Err(_)) => break,
            Err(_) => continue,
        };
        let Some(topic) = Topic::from_key(prefix, sample.key_expr().as_str()) else {
            continue;
        };
        let Ok(text) = sample.payload().try_to_string() else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<Value>(&text) else {
            continue;
        };
        let t = v["imu_time_s"].as_f64().unwrap_or(f64::NAN);
        seen.messages[topic.index()] += 1;
        if topic == Topic::Attitude {
            if let (Some(r), Some(p), Some(y)) = (
                v["roll_deg"].as_f64(),
                v["pitch_deg"].as_f64(),
                v["yaw_deg"].as_f64(),
            ) {
                seen.attitude.push((t, [r, p, y]));
                line = format!(
                    "t {t:7.1} s  roll {r:+6.2}  pitch {p:+6.2}  yaw {y:6.2} deg  [{}]",
                    v["status"].as_str().unwrap_or("?")
                );
            }
        } else if topic == Topic::GyroBias {
            if let (Some(b), Some(s)) = (arr3(&v["bias_dps"]), arr3(&v["std_dps"])) {
                seen.last_bias = Some((t, b, s));
            }
        } else if topic == Topic::Status && done_at.is_none() {
            let health = v["health"].as_str().unwrap_or("?").to_string();
            *seen.health_while_fed.entry(health).or_default() += 1;
            seen.status_while_fed = Some(v);
        }
        if done_at.is_none() && last_print.elapsed() >= print_every && !line.is_empty() {
            last_print = Instant::now();
            let bias = seen
                .last_bias
                .map(|(_, b, _)| format!("  bias {:+.4} {:+.4} {:+.4} deg/s", b[0], b[1], b[2]))
                .unwrap_or_default();
            if tty {
                print!("\r{line}{bias}  ");
                let _ = std::io::stdout().flush();
                LIVE_LINE.store(true, Ordering::Relaxed);
            } else {
                println!("{line}{bias}");
            }
        }
    }
    if tty && LIVE_LINE.swap(false, Ordering::Relaxed) {
        println!();
    }
    let _ = session.close().await;
    Ok(seen)
}

fn report(seen: &Seen, truth: &[TruthRow]) {
    println!(
        "received {} attitude, {} gyro_bias, {} status, {} telemetry, {} motion messages",
        seen.messages[Topic::Attitude.index()],
        seen.messages[Topic::GyroBias.index()],
        seen.messages[Topic::Status.index()],
        seen.messages[Topic::Telemetry.index()],
        seen.messages[Topic::Motion.index()]
    );
    if let Some(s) = &seen.status_while_fed {
        let reasons: Vec<&str> = s["health_reasons"]
            .as_array()
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        let reasons = if reasons.is_empty() {
            String::new()
        } else {
            format!(" ({})", reasons.join("; "))
        };
        println!(
            "status as the feed ended: health {}{reasons}, imu {} frames ({} crc errors), compass {} headings",
            s["health"], s["imu"]["frames"], s["imu"]["checksum_errors"], s["compass"]["frames"]
        );
        tracing::debug!("status as the feed ended: {s}");
    }
    if !seen.health_while_fed.is_empty() {
        println!(
            "health over the run: {}",
            health_summary(&seen.health_while_fed)
        );
    }
    let at = |t: f64| {
        truth
            .get((t * 100.0).round() as usize)
            .filter(|r| (r.t_s - t).abs() < 0.006)
    };
    if let Some((t, b, s)) = seen.last_bias {
        if let Some(r) = at(t) {
            println!(
                "gyro bias at {t:.1} s: [{:+.4}, {:+.4}, {:+.4}] ± [{:.4}, {:.4}, {:.4}] deg/s; error vs truth [{:+.4}, {:+.4}, {:+.4}] deg/s (target ≤ 0.05)",
                b[0],
                b[1],
                b[2],
                s[0],
                s[1],
                s[2],
                b[0] - r.bias_dps[0],
                b[1] - r.bias_dps[1],
                b[2] - r.bias_dps[2]
            );
        }
    }
    let (mut sq, mut n) = ([0.0f64; 3], 0usize);
    for (t, a) in seen.attitude.iter().filter(|(t, _)| *t >= 30.0) {
        if let Some(r) = at(*t) {
            let e = [
                a[0] - r.roll_deg,
                a[1] - r.pitch_deg,
                (a[2] - r.yaw_deg + 540.0).rem_euclid(360.0) - 180.0,
            ];
            for i in 0..3 {
                sq[i] += e[i] * e[i];
            }
            n += 1;
        }
    }
    if n > 0 {
        let rms = sq.map(|s| (s / n as f64).sqrt());
        println!(
            "attitude RMS error from 30 s ({n} samples): roll {:.3}  pitch {:.3}  yaw {:.3} deg",
            rms[0], rms[1], rms[2]
        );
    }
}

/// "ok in 118 of 120 status messages, initializing 2", the commonest first.
fn health_summary(counts: &std::collections::BTreeMap<String, u64>) -> String {
    let total: u64 = counts.values().sum();
    let mut v: Vec<(&String, &u64)> = counts.iter().collect();
    v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let mut out = String::new();
    for (i, (health, n)) in v.iter().enumerate() {
        if i == 0 {
            out = format!("{health} in {n} of {total} status messages");
        } else {
            out.push_str(&format!(", {health} {n}"));
        }
    }
    out
}

/// "1234 IMU bytes, 56 compass bytes, 78 GNSS bytes", with what was dropped on each port
/// that nothing read ("IMU 2.1 MB dropped: nothing read it").
fn feed_summary(stats: &feeder::FeedStats, gnss: bool) -> String {
    let mut parts = vec![
        format!("{} IMU bytes", stats.bytes[Port::Imu]),
        format!("{} compass bytes", stats.bytes[Port::Compass]),
    ];
    if gnss {
        parts.push(format!("{} GNSS bytes", stats.bytes[Port::Gnss]));
    }
    let mut text = parts.join(", ");
    for (p, &dropped) in stats.bytes_dropped.iter() {
        if dropped > 0 {
            text.push_str(&format!(
                "; {p}: {dropped} bytes in {} chunks dropped (nothing read them)",
                stats.chunks_dropped[p]
            ));
        }
    }
    text
}

fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("demo: finding a free port")?;
    Ok(l.local_addr()?.port())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_demo_listens_on_the_default_endpoint_unless_it_is_taken() {
        assert_eq!(
            endpoint(Some("tcp/127.0.0.1:1234")).unwrap(),
            "tcp/127.0.0.1:1234"
        );
        // Held here (or by someone else already): the demo takes another port on loopback.
        let _held = std::net::TcpListener::bind(DEFAULT_LISTEN.trim_start_matches("tcp/"));
        let e = endpoint(None).unwrap();
        assert_ne!(e, DEFAULT_LISTEN);
        assert!(e.starts_with("tcp/127.0.0.1:"), "{e}");
    }
}
