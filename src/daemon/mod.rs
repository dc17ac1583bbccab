//! `attituded run`: the service. Serial tasks (tokio), one per stream of `Port::ALL`, read
//! the ports and queue stamped chunks; a dedicated filter thread runs the estimator and hands
//! its messages to a publishing thread, which puts them over one zenoh session. Grouped by
//! concern, in the order `run` starts them:
//!
//! - `config/`: the TOML file and the command-line overrides, each section with its checks
//!   in its own file;
//! - `input/`: one task per serial port with reopen on loss (`serial`, and `imu_reader` for the
//!   IMU), gpsd's socket (`gpsd`), each port's state (`health`), and the watch on IMU bytes that
//!   never decode (`input_watch`);
//! - `filter_thread`: pipeline, decimation in IMU time, status;
//! - `bus/`: the hand-over to the publishing thread and the answers to late joiners (`outbox`,
//!   `latest`), the zenoh session, publishers, tokens and queryable (`publish`), and the
//!   session's routers and peers (`zenoh_links`); the keys and messages are
//!   `crate::contract`'s;
//! - `outputs/`: the byte-stream outputs (NMEA 0183, TSS1, Signal K) on their own thread
//!   (`stream_out`), written to UDP, TCP clients or a serial port without ever blocking
//!   (`sinks`);
//! - `persist/`: the recording (`recorder`) and the warm-start state file (`state_file`);
//! - `plumbing/`: systemd's READY=1 / WATCHDOG=1 / STOPPING=1 (`notify`), log rate limits,
//!   SCHED_FIFO and pinning, capped file reads, and the bounded drop-oldest queue;
//! - `threads`: the filter, outputs, publishing and answering threads started and stopped as
//!   one group, and `input::ports` the port tasks likewise; `error` is why the service
//!   stopped.

pub mod bus;
pub mod config;
pub mod error;
pub mod filter_thread;
pub mod input;
pub mod outputs;
pub mod persist;
pub mod plumbing;
pub mod threads;

use std::future::Future;
use std::sync::Arc;
use std::time::Instant;

use config::Config;
use input::health::PortHealth;
use input::ports::Ports;
use input::serial::Input;
use plumbing::notify::Notifier;
use plumbing::queue::DropOldestQueue;
use threads::{Threads, Wiring};

use crate::stream::PerPort;

pub use error::{DaemonError, panic_text};

/// Runs the service until `shutdown` completes, or until a serial task ends first (then it
/// stops in order and returns the error, so a supervisor restarts it). What starts, in order:
pub async fn run(cfg: Config, shutdown: impl Future<Output = ()>) -> Result<(), DaemonError> {
    let epoch = Instant::now();
    let notifier = Notifier::from_env();
    // 1. zenoh: the session, its publishers, tokens and queryable; queries go to the outbox.
    let (outbox, questions) = bus::outbox::Outbox::new();
    let asked = outbox.clone();
    let z = bus::publish::open(&cfg, move |query| asked.ask(query)).await?;
    tracing::info!(
        "zenoh session {} up; publishing under {}/",
        z.session.zid(),
        cfg.key_prefix()
    );
    // 2. What the ports feed: the queue to the filter thread, and each port's state.
    let queue = Arc::new(DropOldestQueue::new(cfg.filter_thread.queue_capacity));
    let health = PerPort::from_fn(|port| {
        let path = cfg.serial(port).port.display().to_string();
        Arc::new(PortHealth::new(port.as_str(), path))
    });
    // 3. The threads: filter (with the recording and the state file), outputs, publishing,
    //    answering.
    let threads = Threads::start(
        &cfg,
        Wiring {
            publishers: z.publishers,
            latest: z.latest.clone(),
            connects_without_link_settings: z.connects_without_link_settings,
            outbox,
            questions,
            queue: queue.clone(),
            health: health.clone(),
        },
        epoch,
        &notifier,
    )?;
    // 4. The port tasks.
    let mut ports = Ports::start(&cfg, epoch, &queue, &health);
    // 5. The watchers: the zenoh links, and READY=1 once the required ports are open.
    let link_watch = tokio::spawn(bus::zenoh_links::watch(
        z.session.clone(),
        threads.links.clone(),
    ));
    let readiness = tokio::spawn(announce_ready(notifier.try_clone(), health.clone()));

    let failed = ports.until(shutdown).await;

    // The stop, in the order that loses nothing: the ports, the filter (which drains the
    // queue), the publishing of its last messages, then zenoh.
    tracing::info!("stopping");
    readiness.abort();
    link_watch.abort();
    if let Err(e) = notifier.notify("STOPPING=1") {
        tracing::warn!("sd_notify STOPPING=1: {e}");
    }
    let failed = failed.or(ports.stop().await);
    queue.push(Input::Shutdown);
    threads.stop(z.queryable).await?;
    drop(z.token);
    drop(z.id_token);
    if let Err(e) = z.session.close().await {
        tracing::warn!("zenoh close: {e}");
    }
    match failed {
        Some(e) => Err(e),
        None => {
            tracing::info!("stopped");
            Ok(())
        }
    }
}

/// Tells systemd that the service is up, once every required port is open (an optional one,
/// GNSS, aids the filter when it comes); zenoh is already up when this runs.
async fn announce_ready(notifier: Notifier, health: PerPort<Arc<PortHealth>>) {
    use input::health::PortState::Open;
    let required = || health.iter().filter(|(port, _)| port.required());
    while required().any(|(_, h)| h.state() != Open) {
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    let ports: Vec<String> = required()
        .map(|(port, h)| format!("{port} {}", h.path))
        .collect();
    let status = format!("READY=1\nSTATUS={} open; publishing", ports.join(" and "));
    match notifier.notify(&status) {
        Ok(()) if notifier.enabled() => tracing::info!("sd_notify: READY=1"),
        Ok(()) => {}
        Err(e) => tracing::warn!("sd_notify READY=1: {e}"),
    }
}

/// Completes on SIGINT or SIGTERM.
pub async fn termination_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    match (
        signal(SignalKind::terminate()),
        signal(SignalKind::interrupt()),
    ) {
        (Ok(mut term), Ok(mut int)) => {
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM"),
                _ = int.recv() => tracing::info!("SIGINT"),
            }
        }
        _ => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
