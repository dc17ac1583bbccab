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
//!   SCHED_FIFO and pinning, capped file reads, and the bounded drop-oldest queue.

pub mod bus;
pub mod config;
pub mod filter_thread;
pub mod input;
pub mod outputs;
pub mod persist;
pub mod plumbing;

use std::any::Any;
use std::future::Future;
use std::sync::Arc;
use std::time::Instant;

use tokio::sync::watch;
use tokio::task::{JoinError, JoinSet};

use config::{Config, SerialConfig};
use filter_thread::FilterThread;
use input::health::PortHealth;
use input::serial::Input;
use plumbing::queue::DropOldestQueue;

use crate::stream::{PerPort, Port};

/// Why the service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Zenoh(#[from] bus::publish::ZenohError),
    #[error("cannot start the {thread} thread: {source}")]
    Spawn {
        thread: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A thread of the service panicked; `payload` is what it panicked with.
    #[error("{thread} thread panicked: {payload}")]
    Panicked {
        thread: &'static str,
        payload: String,
    },
    /// A serial task panicked (`why` has the payload), or ended before the service was told
    /// to stop: its stream was not read from then on.
    #[error("{port} serial task {why}")]
    SerialTask { port: Port, why: String },
}

impl DaemonError {
    /// A configuration error found while applying the configuration (exit code 2).
    pub fn is_config(&self) -> bool {
        matches!(self, Self::Zenoh(z) if z.is_config())
    }
}

/// The text of a panic's payload (`panic!` gives a `&str` or a `String`).
pub fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(a payload that is not text)".to_string()
    }
}

/// The serial line settings of stream `port`: its config section.
fn serial_config(cfg: &Config, port: Port) -> SerialConfig {
    match port {
        Port::Imu => cfg.imu.serial(),
        Port::Compass => cfg.compass.serial(),
        Port::Gnss => cfg.gnss.serial(),
    }
}

/// The task that reads stream `port`, or None for a stream that is off (`gnss.source =
/// "none"`).
fn port_task(
    cfg: &Config,
    port: Port,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    stop: watch::Receiver<bool>,
) -> Option<tokio::task::JoinHandle<()>> {
    use config::GnssSource;
    let serial =
        |sc| input::serial::port_task(port, sc, epoch, queue.clone(), health.clone(), stop.clone());
    Some(match (port, cfg.gnss.source) {
        (Port::Gnss, GnssSource::None) => return None,
        (Port::Gnss, GnssSource::Gpsd) => tokio::spawn(input::gpsd::gpsd_task(
            cfg.gnss.clone(),
            epoch,
            queue.clone(),
            health.clone(),
            stop.clone(),
        )),
        // The IMU on a thread of its own that paces its reads (see `imu_reader`).
        (Port::Imu, _) => {
            let (sc, queue, health, stop) = (cfg.imu.serial(), queue, health, stop);
            tokio::task::spawn_blocking(move || {
                input::imu_reader::run(sc, epoch, queue, health, stop)
            })
        }
        _ => tokio::spawn(serial(serial_config(cfg, port))),
    })
}

/// What a serial task's end says: None when it ended as asked, else the error.
fn serial_end(port: Port, ended: Result<(), JoinError>) -> Option<DaemonError> {
    let payload = match ended {
        Ok(()) => return None,
        Err(e) if e.is_panic() => panic_text(&*e.into_panic()),
        Err(e) => e.to_string(),
    };
    let err = DaemonError::SerialTask {
        port,
        why: format!("panicked: {payload}"),
    };
    tracing::error!("{err}");
    Some(err)
}

/// Runs the service until `shutdown` completes, or until a serial task panics (then it stops
/// in order and returns the error, so a supervisor restarts it).
pub async fn run(cfg: Config, shutdown: impl Future<Output = ()>) -> Result<(), DaemonError> {
    let epoch = Instant::now();
    let prefix = cfg.key_prefix();
    let notifier = plumbing::notify::Notifier::from_env();
    let (outbox, questions) = bus::outbox::Outbox::new();
    let asked = outbox.clone();
    let mut z = bus::publish::open(&cfg, move |query| asked.ask(query)).await?;
    tracing::info!(
        "zenoh session {} up; publishing under {prefix}/",
        z.session.zid()
    );

    let queue = Arc::new(DropOldestQueue::new(cfg.filter_thread.queue_capacity));
    let recorder = match &cfg.record.dir {
        Some(dir) => match persist::recorder::Recorder::create(
            dir,
            cfg.replay_settings().to_toml(),
            cfg.record.segment_bytes(),
            cfg.record.max_bytes(),
            cfg.record.mcap.then(|| cfg.replay_settings()),
        ) {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::error!("recording disabled: {e}");
                None
            }
        },
        None => None,
    };
    let health = PerPort::from_fn(|port| {
        let path = serial_config(&cfg, port).port.display().to_string();
        Arc::new(PortHealth::new(port.as_str(), path))
    });
    let (stop_tx, stop_rx) = watch::channel(false);
    let state = persist::state_file::Persistence::start(cfg.state.dir.clone(), &cfg, epoch);

    let publishers = z.publishers;
    let thread = FilterThread {
        cfg: cfg.clone(),
        queue: queue.clone(),
        outbox: outbox.clone(),
        health: health.clone(),
        epoch,
        on_frame: with_watchdog(&notifier),
        recorder,
        state: Some(state),
    };
    let spawn = |thread: &'static str, f: Box<dyn FnOnce() + Send>| {
        std::thread::Builder::new()
            .name(thread.into())
            .spawn(f)
            .map_err(|source| DaemonError::Spawn { thread, source })
    };
    let streams =
        outputs::stream_out::StreamOutputs::start(&cfg.outputs, cfg.compass.declination_deg)
            .map_err(|source| DaemonError::Spawn {
                thread: "outputs",
                source,
            })?;
    let links = Arc::new(bus::zenoh_links::LinkWatch::new(std::mem::take(
        &mut z.connects_without_link_settings,
    )));
    let publisher = {
        let (o, l, w) = (outbox.clone(), z.latest.clone(), links.clone());
        spawn(
            "publish",
            Box::new(move || bus::outbox::run_publisher(o, publishers, l, streams, w)),
        )?
    };
    let answers = {
        let (o, l) = (outbox.clone(), z.latest.clone());
        spawn(
            "answers",
            Box::new(move || bus::outbox::run_answers(o, questions, l)),
        )?
    };
    let filter = spawn("filter", Box::new(move || thread.run()))?;

    let mut tasks = JoinSet::new();
    for port in Port::ALL {
        let Some(task) = port_task(
            &cfg,
            port,
            epoch,
            queue.clone(),
            health[port].clone(),
            stop_rx.clone(),
        ) else {
            health[port].set_off();
            continue;
        };
        // The wrapper only awaits: it never panics, and says which port's task ended.
        tasks.spawn(async move { (port, task.await) });
    }
    let link_watch = tokio::spawn(bus::zenoh_links::watch(z.session.clone(), links));
    drop(stop_rx);
    let readiness = tokio::spawn(announce_ready(notifier.try_clone(), health.clone()));
    // A serial task ends only when told to: one that ends first has panicked.
    let mut failed = None;
    tokio::pin!(shutdown);
    tokio::select! {
        _ = &mut shutdown => {}
        Some(Ok((port, ended))) = tasks.join_next() => {
            let early = DaemonError::SerialTask { port, why: "ended before the stop".into() };
            failed = Some(serial_end(port, ended).unwrap_or_else(|| {
                tracing::error!("{early}");
                early
            }));
        }
    }
    tracing::info!("stopping");
    readiness.abort();
    link_watch.abort();
    if let Err(e) = notifier.notify("STOPPING=1") {
        tracing::warn!("sd_notify STOPPING=1: {e}");
    }
    let _ = stop_tx.send(true);
    while let Some(done) = tasks.join_next().await {
        if let Ok((port, ended)) = done {
            let err = serial_end(port, ended);
            failed = failed.or(err);
        }
    }
    queue.push(Input::Shutdown);
    let joined = tokio::task::spawn_blocking(move || filter.join()).await;
    // The filter's last status is in the outbox: the publishing thread puts it, then stops.
    drop(z.queryable);
    outbox.stop();
    let rest = tokio::task::spawn_blocking(move || (publisher.join(), answers.join())).await;
    let panicked = |thread: &'static str, p: Box<dyn Any + Send>| {
        let payload = panic_text(&*p);
        tracing::error!("{thread} thread panicked: {payload}");
        DaemonError::Panicked { thread, payload }
    };
    let joined_err = |thread: &'static str, e: JoinError| DaemonError::Panicked {
        thread,
        payload: e.to_string(),
    };
    match joined {
        Ok(Ok(())) => {}
        Ok(Err(p)) => return Err(panicked("filter", p)),
        Err(e) => return Err(joined_err("filter", e)),
    }
    match rest {
        Ok((Ok(()), Ok(()))) => {}
        Ok((Err(p), _)) => return Err(panicked("publish", p)),
        Ok((_, Err(p))) => return Err(panicked("answers", p)),
        Err(e) => return Err(joined_err("publish", e)),
    }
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
async fn announce_ready(notifier: plumbing::notify::Notifier, health: PerPort<Arc<PortHealth>>) {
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

/// The per-frame hook of the filter thread: the systemd watchdog ping, when systemd asks for
/// one.
fn with_watchdog(notifier: &plumbing::notify::Notifier) -> Option<Box<dyn FnMut(f64) + Send>> {
    let mut pinger = plumbing::notify::WatchdogPinger::new(notifier.try_clone())?;
    tracing::info!(
        "systemd watchdog: pinging every {:.1} s while IMU frames flow",
        notifier.watchdog().map_or(0.0, |d| d.as_secs_f64() / 2.0)
    );
    Some(Box::new(move |t| pinger.on_frame(t)))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_payload_is_kept_as_text() {
        let s = std::panic::catch_unwind(|| panic!("static text")).unwrap_err();
        assert_eq!(panic_text(&*s), "static text");
        let n = 7;
        let f = std::panic::catch_unwind(|| panic!("formatted {n}")).unwrap_err();
        assert_eq!(panic_text(&*f), "formatted 7");
        let other = std::panic::catch_unwind(|| std::panic::panic_any(42u8)).unwrap_err();
        assert_eq!(panic_text(&*other), "(a payload that is not text)");
    }

    #[test]
    fn a_panicked_serial_task_is_an_error_naming_its_port_and_payload() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let ended = rt.block_on(async { tokio::spawn(async { panic!("port on fire") }).await });
        let err = serial_end(Port::Compass, ended).unwrap();
        assert!(
            matches!(
                &err,
                DaemonError::SerialTask {
                    port: Port::Compass,
                    ..
                }
            ),
            "{err:?}"
        );
        assert_eq!(
            err.to_string(),
            "compass serial task panicked: port on fire"
        );
        let fine = rt.block_on(async { tokio::spawn(async {}).await });
        assert!(serial_end(Port::Imu, fine).is_none());
    }
}
