//! Instructions of the daemon's own work per IMU frame, repeatable whatever else the machine
//! does (`scripts/count-frame.sh` runs it under callgrind). One process plays the filter
//! thread in its thread: each frame's read goes through the daemon's read queue
//! (`DropOldestQueue`, as the IMU reader hands it over), the pipeline (framing, arrival stamp,
//! estimator), and every `ATTITUDE_EVERY`-th estimate becomes an attitude message handed to
//! the daemon's own publishing thread (`outbox::run_publisher`: JSON, the latest value kept for
//! the queryable, the zenoh put) on a session opened by `publish::open` as the daemon opens it,
//! connected to a subscriber in another process (not counted). Bias and telemetry go out once
//! a second, as shipped.
//!
//! `COUNT_FRAMES` frames are counted (0 gives the baseline to subtract); `COUNT_STAGE` stops the
//! path after `read` (queue + pipeline), `message` (+ building the messages) or `put` (all).
//! Not counted: the kernel (reads, futex wake-ups, context switches), which callgrind does not
//! see, and the pacing of a real feed (frames go through as fast as the process runs).
//!
//! Each message handed over is followed by a sleep of `COUNT_PACE_US` (1000 µs), the time the
//! publishing thread has to put it: a run whose outbox dropped a message is refused by the script.
//!
//! `COUNT_HEAVE=1` turns `[estimator.heave]` on (the wave model and its 90 s delayed heave),
//! for its cost per frame: `COUNT_HEAVE=1 COUNT_STAGE=read`, minus the same without, over
//! `COUNT_FRAMES=110000` (past the delayed heave's 100 s of held steps) in a `COUNT_SIM_S=120`
//! simulation for both the run and its baseline (`scripts/count-heave.sh`).
//!
//! The filter is the daemon's default, the inertial navigator; `COUNT_REPORT=1` runs the
//! source report's EKF (`[estimator] filter = "report"`) in its place:
//! `COUNT_REPORT=1 scripts/count-frame.sh` gives that one's cost per frame.
//!
//! `frame_count subscribe PORT N` is the subscriber: it listens on 127.0.0.1:PORT and prints
//! how many attitude samples it got once N came or 60 s of silence passed.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use attituded::contract::encode::Message;
use attituded::contract::messages::{AttitudeMsg, GyroBiasMsg, TelemetryMsg};
use attituded::daemon::bus::outbox::{self, Outbox};
use attituded::daemon::bus::publish;
use attituded::daemon::config::{Config, ZenohMode, ZenohSection};
use attituded::daemon::input::serial::Input;
use attituded::daemon::plumbing::queue::DropOldestQueue;
use attituded::pipeline::{Event, Pipeline};
use attituded::stream::capture::Capture;
use attituded::stream::{Chunk, Port};
use attituded::tools::sim::{SimConfig, Simulator};

/// Frames before the counted ones, so that the filter has converged (the same in every run).
const WARM_FRAMES: usize = 5_000;

#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Stage {
    Read,
    Message,
    Put,
}

fn env_usize(var: &str, default: usize) -> Result<usize> {
    match std::env::var(var) {
        Ok(v) => v.parse().with_context(|| format!("{var}={v}: not a count")),
        Err(_) => Ok(default),
    }
}

fn subscribe(port: u16, expect: usize) -> Result<()> {
    let rt = tokio::runtime::Runtime::new()?;
    rt.block_on(async {
        let section = ZenohSection {
            mode: ZenohMode::Peer,
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            connect: Vec::new(),
            multicast_scouting: Some(false),
            config_file: None,
        };
        let zc = attituded::daemon::config::zenoh_config(&section)?;
        let session = zenoh::open(zc).await.map_err(|e| anyhow::anyhow!("{e}"))?;
        let got = Arc::new(Mutex::new((0usize, Instant::now())));
        let g = got.clone();
        let _sub = session
            .declare_subscriber("umv/umv1/nav/attitude")
            .callback(move |_| {
                if let Ok(mut g) = g.lock() {
                    g.0 += 1;
                    g.1 = Instant::now();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        println!("listening");
        loop {
            tokio::time::sleep(Duration::from_millis(100)).await;
            let (n, last) = *got.lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
            if n >= expect || (n > 0 && last.elapsed() > Duration::from_secs(60)) {
                println!("received {n}");
                return Ok(());
            }
        }
    })
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("subscribe") {
        let port = args.get(2).context("subscribe PORT N")?.parse()?;
        let expect = args.get(3).context("subscribe PORT N")?.parse()?;
        return subscribe(port, expect);
    }
    let frames = env_usize("COUNT_FRAMES", 20_000)?;
    let every = env_usize("ATTITUDE_EVERY", 10)?.max(1);
    let stage = match std::env::var("COUNT_STAGE").as_deref() {
        Ok("read") => Stage::Read,
        Ok("message") => Stage::Message,
        Ok("put") | Err(_) => Stage::Put,
        Ok(s) => bail!("COUNT_STAGE={s}: read, message or put"),
    };
    let pace = Duration::from_micros(env_usize("COUNT_PACE_US", 1000)? as u64);
    let sub_port: u16 = env_usize("COUNT_SUBSCRIBER_PORT", 0)?
        .try_into()
        .context("COUNT_SUBSCRIBER_PORT")?;

    // The same capture in every run, long enough for the largest count.
    let sim = SimConfig {
        // COUNT_SIM_S: the same in the N-frame run and its 0-frame baseline (the simulation is
        // counted too).
        duration_s: env_usize("COUNT_SIM_S", 60)? as f64,
        seed: 1,
        ..SimConfig::default()
    };
    let capture = Capture::from_events(Simulator::new(sim.clone()));
    let mut cfg = Config::default();
    cfg.estimator.latitude_deg = sim.latitude_deg;
    cfg.estimator.lever_arm_m = sim.lever_arm_m;
    cfg.estimator.speed_mps = Some(sim.speed_mps);
    // COUNT_HEAVE=1: with `[estimator.heave]` on (its cost per frame).
    cfg.estimator.heave.enabled = env_usize("COUNT_HEAVE", 0)? != 0;
    // COUNT_REPORT=1: the report's EKF (`filter = "report"`) instead of the navigator.
    if env_usize("COUNT_REPORT", 0)? != 0 {
        cfg.estimator.filter = attituded::estimator::FilterKind::Report;
    }
    cfg.zenoh.listen = Vec::new();
    if sub_port != 0 {
        cfg.zenoh.connect = vec![format!("tcp/127.0.0.1:{sub_port}")];
    }

    let rt = tokio::runtime::Runtime::new()?;
    let (out, questions) = Outbox::new();
    let side = rt
        .block_on(publish::open(&cfg, {
            let asked = out.clone();
            move |q| asked.ask(q)
        }))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    // Wait for the subscriber's declaration to arrive before anything is put.
    std::thread::sleep(Duration::from_secs(2));
    let publisher = {
        let (o, l) = (out.clone(), side.latest.clone());
        std::thread::spawn(move || {
            outbox::run_publisher(o, side.publishers, l, None, Default::default())
        })
    };
    drop(questions);

    let queue: DropOldestQueue<Input> = DropOldestQueue::new(1024);
    let mut batch = VecDeque::new();
    let mut pipeline = Pipeline::new(
        cfg.imu.format,
        cfg.compass.correction(),
        cfg.estimator.clone(),
    );
    let mut offsets: attituded::stream::PerPort<usize> = Default::default();
    let (mut imu_frames, mut attitudes) = (0usize, 0usize);
    let total = WARM_FRAMES + frames;
    for row in &capture.timeline {
        let port = row.port;
        let bytes = &capture.bytes[port][offsets[port]..offsets[port] + row.len as usize];
        offsets[port] += row.len as usize;
        if port == Port::Imu {
            if imu_frames == total {
                break;
            }
            imu_frames += 1;
        }
        let counted = imu_frames > WARM_FRAMES;
        let chunk = Chunk {
            t_s: row.t_s,
            port,
            bytes: bytes.to_vec(),
        };
        let utc_s = 1.8e9 + row.t_s;
        queue.push(Input::Bytes { chunk, utc_s });
        queue.take_due(f64::NEG_INFINITY, Instant::now(), &mut batch);
        while let Some(Input::Bytes { chunk, utc_s }) = batch.pop_front() {
            let mut pubs: Vec<Message> = Vec::new();
            pipeline.push(chunk.port, &chunk.bytes, chunk.t_s, |ev| {
                let Event::Frame(est) = ev else { return };
                if !counted || stage < Stage::Message {
                    return;
                }
                let Some(e) = est.estimate() else { return };
                let n = imu_frames - WARM_FRAMES;
                if n % every == 0 {
                    pubs.push(Message::Attitude(AttitudeMsg::new(&e, utc_s)));
                }
                if n % 1000 == 0 {
                    pubs.push(Message::GyroBias(GyroBiasMsg::new(&e, utc_s)));
                    pubs.push(Message::Telemetry(TelemetryMsg::new(&e, utc_s, true, true)));
                }
            });
            for m in pubs {
                if matches!(m, Message::Attitude(_)) {
                    attitudes += 1;
                }
                if stage == Stage::Put {
                    out.push(m);
                    // Time for the publishing thread to put it (a real feed paces itself).
                    std::thread::sleep(pace);
                } else {
                    std::hint::black_box(m);
                }
            }
        }
    }
    if imu_frames < total {
        bail!("the capture holds {imu_frames} frames, fewer than {total}");
    }
    out.stop();
    publisher
        .join()
        .map_err(|_| anyhow::anyhow!("the publishing thread panicked"))?;
    let status = out.status();
    println!(
        "frames {frames} attitudes {attitudes} drops {} put_failures {}",
        status.drops, status.put_failures
    );
    Ok(())
}
