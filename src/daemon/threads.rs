//! The service's threads as one group: the filter thread (with the recording and the
//! warm-start state file it feeds), the byte-stream outputs, the publishing thread and the
//! answering thread. Started after zenoh is up, stopped in the order that loses nothing: the
//! filter drains its queue and puts its last status in the outbox, then the publishing thread
//! puts it and ends.

use std::any::Any;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use tokio::task::JoinError;
use zenoh::query::Queryable;

use super::bus::latest::Latest;
use super::bus::outbox::{Outbox, Questions};
use super::bus::publish::Publishers;
use super::bus::zenoh_links::LinkWatch;
use super::config::Config;
use super::error::{DaemonError, panic_text};
use super::filter_thread::FilterThread;
use super::input::health::PortHealth;
use super::input::serial::Input;
use super::outputs::stream_out::StreamOutputs;
use super::persist::{recorder::Recorder, state_file::Persistence};
use super::plumbing::notify::{Notifier, WatchdogPinger};
use super::plumbing::queue::DropOldestQueue;
use crate::stream::PerPort;

/// The running threads, and the links the publishing thread reports on.
pub struct Threads {
    filter: JoinHandle<()>,
    publisher: JoinHandle<()>,
    answers: JoinHandle<()>,
    outbox: Outbox,
    /// The session's links, shared by the publishing thread and `zenoh_links::watch`.
    pub links: Arc<LinkWatch>,
}

/// What the threads are given: from zenoh, the publishers, the late joiners' latest values
/// and the links to watch; the outbox and its questions; the ports' queue and health.
pub struct Wiring {
    pub publishers: Publishers,
    pub latest: Arc<Mutex<Latest>>,
    pub connects_without_link_settings: Vec<String>,
    pub outbox: Outbox,
    pub questions: Questions,
    pub queue: Arc<DropOldestQueue<Input>>,
    pub health: PerPort<Arc<PortHealth>>,
}

impl Threads {
    /// Starts the threads.
    pub fn start(
        cfg: &Config,
        wiring: Wiring,
        epoch: Instant,
        notifier: &Notifier,
    ) -> Result<Self, DaemonError> {
        let Wiring {
            publishers,
            latest,
            connects_without_link_settings,
            outbox,
            questions,
            queue,
            health,
        } = wiring;
        let thread = FilterThread {
            cfg: cfg.clone(),
            queue,
            outbox: outbox.clone(),
            health,
            epoch,
            on_frame: with_watchdog(notifier),
            recorder: recording(cfg),
            state: Some(Persistence::start(cfg.state.dir.clone(), cfg, epoch)),
        };
        let streams =
            StreamOutputs::start(&cfg.outputs, cfg.compass.declination_deg.unwrap_or(0.0))
                .map_err(|source| DaemonError::Spawn {
                    thread: "outputs",
                    source,
                })?;
        let links = Arc::new(LinkWatch::new(connects_without_link_settings));
        let publisher = {
            let (o, l, w) = (outbox.clone(), latest.clone(), links.clone());
            spawn(
                "publish",
                Box::new(move || super::bus::outbox::run_publisher(o, publishers, l, streams, w)),
            )?
        };
        let answers = {
            let (o, l) = (outbox.clone(), latest.clone());
            spawn(
                "answers",
                Box::new(move || super::bus::outbox::run_answers(o, questions, l)),
            )?
        };
        let filter = spawn("filter", Box::new(move || thread.run()))?;
        Ok(Self {
            filter,
            publisher,
            answers,
            outbox,
            links,
        })
    }

    /// Stops the threads in order, once the ports' queue has its `Input::Shutdown`: the
    /// filter first, then (with no more questions taken: the `queryable` is dropped) the
    /// publishing and answering threads. A thread that panicked is the error.
    pub async fn stop(self, queryable: Queryable<()>) -> Result<(), DaemonError> {
        let Self {
            filter,
            publisher,
            answers,
            outbox,
            ..
        } = self;
        let joined = tokio::task::spawn_blocking(move || filter.join()).await;
        // The filter's last status is in the outbox: the publishing thread puts it, then stops.
        drop(queryable);
        outbox.stop();
        let rest = tokio::task::spawn_blocking(move || (publisher.join(), answers.join())).await;
        match joined {
            Ok(Ok(())) => {}
            Ok(Err(p)) => return Err(panicked("filter", p)),
            Err(e) => return Err(joined_err("filter", e)),
        }
        match rest {
            Ok((Ok(()), Ok(()))) => Ok(()),
            Ok((Err(p), _)) => Err(panicked("publish", p)),
            Ok((_, Err(p))) => Err(panicked("answers", p)),
            Err(e) => Err(joined_err("publish", e)),
        }
    }
}

fn spawn(thread: &'static str, f: Box<dyn FnOnce() + Send>) -> Result<JoinHandle<()>, DaemonError> {
    std::thread::Builder::new()
        .name(thread.into())
        .spawn(f)
        .map_err(|source| DaemonError::Spawn { thread, source })
}

fn panicked(thread: &'static str, p: Box<dyn Any + Send>) -> DaemonError {
    let payload = panic_text(&*p);
    tracing::error!("{thread} thread panicked: {payload}");
    DaemonError::Panicked { thread, payload }
}

fn joined_err(thread: &'static str, e: JoinError) -> DaemonError {
    DaemonError::Panicked {
        thread,
        payload: e.to_string(),
    }
}

/// The recording `[record]` asks for, or None (a directory that cannot be made is an error
/// in the log, and the service runs without it).
fn recording(cfg: &Config) -> Option<Recorder> {
    let dir = cfg.record.dir.as_ref()?;
    match Recorder::create(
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
    }
}

/// The per-frame hook of the filter thread: the systemd watchdog ping, when systemd asks for
/// one.
fn with_watchdog(notifier: &Notifier) -> Option<Box<dyn FnMut(f64) + Send>> {
    let mut pinger = WatchdogPinger::new(notifier.try_clone())?;
    tracing::info!(
        "systemd watchdog: pinging every {:.1} s while IMU frames flow",
        notifier.watchdog().map_or(0.0, |d| d.as_secs_f64() / 2.0)
    );
    Some(Box::new(move |t| pinger.on_frame(t)))
}
