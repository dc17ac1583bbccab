//! `attituded run`: the service. Serial tasks (tokio) read the two ports and queue stamped
//! chunks; a dedicated filter thread runs the estimator and publishes over one zenoh session.
//!
//! - `config`: the TOML file and the command-line overrides;
//! - `serial`: one task per port, with reopen on loss;
//! - `queue`: the bounded drop-oldest queue to the filter thread;
//! - `filter_thread`: pipeline, decimation in IMU time, status;
//! - `publish`: zenoh session, publishers, liveliness token, queryable;
//! - `messages`: the JSON payloads (the contract of SPEC §4);
//! - `health`, `ratelimit`, `realtime`: port state, log rate limits, SCHED_FIFO and pinning.

pub mod config;
pub mod filter_thread;
pub mod health;
pub mod messages;
pub mod publish;
pub mod queue;
pub mod ratelimit;
pub mod realtime;
pub mod serial;

use std::future::Future;
use std::sync::Arc;
use std::time::Instant;

use tokio::sync::watch;

use config::Config;
use filter_thread::FilterThread;
use health::PortHealth;
use queue::DropOldestQueue;
use serial::Input;

use crate::sim::Port;

/// Why the service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Zenoh(#[from] publish::ZenohError),
    #[error("filter thread: {0}")]
    Thread(String),
}

/// Hooks for embedding (the demo, the watchdog): called once the service is up, and per frame.
#[derive(Default)]
pub struct Hooks {
    pub on_ready: Option<Box<dyn FnOnce() + Send>>,
    pub on_frame: Option<Box<dyn FnMut(f64) + Send>>,
    pub recorder: Option<crate::capture::CaptureWriter>,
}

/// Runs the service until `shutdown` completes.
pub async fn run(
    cfg: Config,
    shutdown: impl Future<Output = ()>,
    hooks: Hooks,
) -> Result<(), DaemonError> {
    let epoch = Instant::now();
    let prefix = cfg.key_prefix();
    let z = publish::open(&cfg).await?;
    tracing::info!(
        "zenoh session {} up; publishing under {prefix}/",
        z.session.zid()
    );

    let queue = Arc::new(DropOldestQueue::new(cfg.filter_thread.queue_capacity));
    let imu_health = Arc::new(PortHealth::new("imu", cfg.imu.port.display().to_string()));
    let compass_health = Arc::new(PortHealth::new(
        "compass",
        cfg.compass.port.display().to_string(),
    ));
    let (stop_tx, stop_rx) = watch::channel(false);

    let thread = FilterThread {
        cfg: cfg.clone(),
        queue: queue.clone(),
        publishers: z.publishers,
        imu_health: imu_health.clone(),
        compass_health: compass_health.clone(),
        epoch,
        on_frame: hooks.on_frame,
        recorder: hooks.recorder,
    };
    let filter = std::thread::Builder::new()
        .name("filter".into())
        .spawn(move || thread.run())
        .map_err(|e| DaemonError::Thread(e.to_string()))?;

    let tasks = [
        tokio::spawn(serial::port_task(
            Port::Imu,
            cfg.imu.serial(),
            epoch,
            queue.clone(),
            imu_health.clone(),
            stop_rx.clone(),
        )),
        tokio::spawn(serial::port_task(
            Port::Compass,
            cfg.compass.serial(),
            epoch,
            queue.clone(),
            compass_health.clone(),
            stop_rx,
        )),
    ];
    if let Some(ready) = hooks.on_ready {
        ready();
    }
    shutdown.await;
    tracing::info!("stopping");
    let _ = stop_tx.send(true);
    for t in tasks {
        let _ = t.await;
    }
    queue.push(Input::Shutdown);
    let joined = tokio::task::spawn_blocking(move || filter.join()).await;
    if !matches!(joined, Ok(Ok(()))) {
        return Err(DaemonError::Thread("panicked".into()));
    }
    drop(z.queryable);
    drop(z.token);
    if let Err(e) = z.session.close().await {
        tracing::warn!("zenoh close: {e}");
    }
    tracing::info!("stopped");
    Ok(())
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
