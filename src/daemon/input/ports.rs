//! The port tasks as one group: started together, one per stream of `Port::ALL` that is on,
//! watched while the service runs (a task ends only when told to, so one that ends first has
//! failed), and stopped together.

use std::future::Future;
use std::sync::Arc;
use std::time::Instant;

use tokio::sync::watch;
use tokio::task::{JoinError, JoinSet};

use crate::daemon::config::{Config, GnssSource};
use crate::daemon::error::{DaemonError, panic_text};
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::stream::{PerPort, Port};

use super::health::PortHealth;
use super::serial::Input;

/// The running port tasks and the channel that tells them to stop.
pub struct Ports {
    tasks: JoinSet<(Port, Result<(), JoinError>)>,
    stop: watch::Sender<bool>,
}

impl Ports {
    /// Starts a task for each stream that is on; a stream that is off (`gnss.source =
    /// "none"`) is marked so in its health.
    pub fn start(
        cfg: &Config,
        epoch: Instant,
        queue: &Arc<DropOldestQueue<Input>>,
        health: &PerPort<Arc<PortHealth>>,
    ) -> Self {
        let (stop, stop_rx) = watch::channel(false);
        let mut tasks = JoinSet::new();
        for port in Port::ALL {
            let Some(task) = port_task(
                cfg,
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
        Self { tasks, stop }
    }

    /// Waits for `shutdown`, or for a port task to end first: that is the error returned.
    pub async fn until(&mut self, shutdown: impl Future<Output = ()>) -> Option<DaemonError> {
        tokio::pin!(shutdown);
        tokio::select! {
            _ = &mut shutdown => None,
            Some(Ok((port, ended))) = self.tasks.join_next() => {
                let early = DaemonError::SerialTask { port, why: "ended before the stop".into() };
                Some(serial_end(port, ended).unwrap_or_else(|| {
                    tracing::error!("{early}");
                    early
                }))
            }
        }
    }

    /// Tells every task to stop and waits for them: the first that panicked is the error.
    pub async fn stop(mut self) -> Option<DaemonError> {
        let _ = self.stop.send(true);
        let mut failed = None;
        while let Some(done) = self.tasks.join_next().await {
            if let Ok((port, ended)) = done {
                let err = serial_end(port, ended);
                failed = failed.or(err);
            }
        }
        failed
    }
}

/// The task that reads stream `port`, or None for a stream that is off.
fn port_task(
    cfg: &Config,
    port: Port,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    stop: watch::Receiver<bool>,
) -> Option<tokio::task::JoinHandle<()>> {
    let serial =
        |sc| super::serial::port_task(port, sc, epoch, queue.clone(), health.clone(), stop.clone());
    Some(match (port, cfg.gnss.source) {
        (Port::Gnss, GnssSource::None) => return None,
        (Port::Gnss, GnssSource::Gpsd) => tokio::spawn(super::gpsd::gpsd_task(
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
                super::imu_reader::run(sc, epoch, queue, health, stop)
            })
        }
        _ => tokio::spawn(serial(cfg.serial(port))),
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

#[cfg(test)]
mod tests {
    use super::*;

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
