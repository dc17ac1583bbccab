//! One tokio task per serial port: open with the configured line settings, read, stamp each
//! read on arrival (monotonic and UTC) and queue it for the filter thread. A port that fails
//! to open, errors, returns EOF or goes silent is reported, marked lost, and reopened every
//! `reopen_interval_s` (gpsd reopens every 2 s) without touching the filter.
//!
//! A silence timeout is measured on the monotonic clock, which runs on while the process is
//! stopped (SIGSTOP, a loaded host, swap): on resuming, the timer and the bytes queued in the
//! kernel are both ready, and the timer may be seen first. So a timeout is only a silence when
//! the port has nothing for one more short read (`RECHECK`); otherwise the port was talking
//! all along and a reopen would only throw away the backlog and the seconds after it.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime};

use tokio::io::AsyncReadExt;
use tokio::sync::watch;
use tokio_serial::{DataBits, SerialPortBuilderExt, StopBits};

use crate::daemon::config::{Parity, SerialConfig};
use crate::daemon::input::health::PortHealth;
use crate::daemon::plumbing::queue::{DropOldestQueue, Urgency};
use crate::daemon::plumbing::ratelimit::RateLimit;
use crate::stream::{Chunk, Port};

/// What the filter thread receives.
#[derive(Debug)]
pub enum Input {
    /// Bytes from one read: `chunk.t_s` is the arrival in seconds since the daemon's
    /// monotonic epoch, `utc_s` the host UTC time of the same instant (s since 1970).
    Bytes {
        chunk: Chunk,
        utc_s: f64,
    },
    Shutdown,
}

/// Why a port is not delivering bytes: it did not open, or it was lost.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    #[error("failed to open: {0}")]
    Open(#[source] std::io::Error),
    #[error("end of file")]
    EndOfFile,
    #[error("read failed: {0}")]
    Read(#[source] std::io::Error),
    #[error("silent for {silence_s:.1} s")]
    Silent { silence_s: f64 },
    #[error("failed to connect: {0}")]
    Connect(#[source] std::io::Error),
    #[error("failed to ask for reports: {0}")]
    Watch(#[source] std::io::Error),
}

/// Largest single read.
pub(super) const READ_BUF: usize = 4096;
/// After a silence timeout, how long one more read may take before the port counts as silent.
const RECHECK: Duration = Duration::from_millis(100);

pub fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// The port as `cfg` describes it, to open either way.
pub(super) fn builder(cfg: &SerialConfig) -> tokio_serial::SerialPortBuilder {
    let parity = match cfg.parity {
        Parity::None => tokio_serial::Parity::None,
        Parity::Odd => tokio_serial::Parity::Odd,
        Parity::Even => tokio_serial::Parity::Even,
    };
    let data_bits = match cfg.data_bits {
        5 => DataBits::Five,
        6 => DataBits::Six,
        7 => DataBits::Seven,
        _ => DataBits::Eight,
    };
    let stop_bits = if cfg.stop_bits == 2 {
        StopBits::Two
    } else {
        StopBits::One
    };
    tokio_serial::new(cfg.port.to_string_lossy(), cfg.baud)
        .parity(parity)
        .data_bits(data_bits)
        .stop_bits(stop_bits)
        .flow_control(tokio_serial::FlowControl::None)
}

fn open(cfg: &SerialConfig) -> Result<tokio_serial::SerialStream, PortError> {
    builder(cfg)
        .open_native_async()
        .map_err(|e| PortError::Open(e.into()))
}

/// Runs the serial port of stream `port` until `shutdown` turns true.
pub async fn port_task(
    port: Port,
    cfg: SerialConfig,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    shutdown: watch::Receiver<bool>,
) {
    let opener = || {
        let opened = open(&cfg).map(|s| Box::new(s) as Box<dyn Source>);
        std::future::ready(opened)
    };
    read_task(
        Line::serial(port, &cfg),
        opener,
        epoch,
        queue,
        health,
        shutdown,
    )
    .await;
}

/// A byte source a reading task reads (a serial port, a socket).
pub trait Source: tokio::io::AsyncRead + Unpin + Send {}
impl<T: tokio::io::AsyncRead + Unpin + Send> Source for T {}

impl Line {
    /// Serial port `cfg` carrying stream `port`.
    pub fn serial(port: Port, cfg: &SerialConfig) -> Self {
        Self {
            port,
            path: cfg.port.display().to_string(),
            silence: Duration::from_secs_f64(cfg.silence_timeout_s),
            reopen: Duration::from_secs_f64(cfg.reopen_interval_s),
            opened: format!("at {} baud", cfg.baud),
        }
    }
}

/// What a reading task needs to know of its line besides how to open it.
pub struct Line {
    pub port: Port,
    /// The device or address, as logs and the status name it.
    pub path: String,
    /// No bytes for this long is a loss.
    pub silence: Duration,
    /// Wait between (re)open attempts.
    pub reopen: Duration,
    /// Said in the log once open ("at 4800 baud").
    pub opened: String,
}

/// What every reading loop does at each step of its line's life, whichever way it reads: the
/// log lines, the port's health and the queue (the async tasks here, the IMU's thread in
/// `imu_reader`).
pub(super) struct LineLife {
    pub line: Line,
    pub epoch: Instant,
    pub queue: Arc<DropOldestQueue<Input>>,
    pub health: Arc<PortHealth>,
    open_warn: RateLimit,
}

impl LineLife {
    pub fn new(
        line: Line,
        epoch: Instant,
        queue: Arc<DropOldestQueue<Input>>,
        health: Arc<PortHealth>,
    ) -> Self {
        Self {
            line,
            epoch,
            queue,
            health,
            open_warn: RateLimit::new(Duration::from_secs(60)),
        }
    }

    /// The line did not open (warned at most once a minute).
    pub fn open_failed(&mut self, e: &PortError) {
        let msg = e.to_string();
        if let Some(held) = self.open_warn.allow(Instant::now()) {
            tracing::warn!(
                "{} {}: {msg} (retrying every {:.1} s; {held} similar held back)",
                self.line.port.as_str(),
                self.line.path,
                self.line.reopen.as_secs_f64()
            );
        }
        self.health.set_error(&msg);
    }

    pub fn opened(&self) {
        tracing::info!(
            "{} {}: open {}",
            self.line.port.as_str(),
            self.line.path,
            self.line.opened
        );
        self.health.set_open();
    }

    /// Stamps a read of `bytes` now and queues it. IMU bytes wake the filter thread once it
    /// waits for them (its next frame to publish); the other streams' lines can wait for that
    /// wake-up.
    pub fn bytes(&self, bytes: &[u8]) {
        let t_s = self.epoch.elapsed().as_secs_f64();
        self.health
            .bytes
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        let port = self.line.port;
        let urgency = match port {
            Port::Imu => Urgency::At(t_s),
            Port::Compass | Port::Gnss => Urgency::Whenever,
        };
        let chunk = Chunk {
            t_s,
            port,
            bytes: bytes.to_vec(),
        };
        let utc_s = unix_now_s();
        self.queue.push_at(Input::Bytes { chunk, utc_s }, urgency);
    }

    pub fn lost(&self, why: &PortError) {
        tracing::warn!(
            "{} {}: lost ({why}); reopening in {:.1} s",
            self.line.port.as_str(),
            self.line.path,
            self.line.reopen.as_secs_f64()
        );
        self.health.set_lost(&why.to_string());
    }
}

/// Opens with `open`, reads, stamps and queues each read as stream `line.port`, and reopens on
/// loss, until `shutdown` turns true. Shared by the compass and GNSS ports and the gpsd socket.
pub async fn read_task<F, Fut>(
    line: Line,
    mut open: F,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    mut shutdown: watch::Receiver<bool>,
) where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<Box<dyn Source>, PortError>>,
{
    let (silence, reopen) = (line.silence, line.reopen);
    let mut life = LineLife::new(line, epoch, queue, health);
    let mut buf = vec![0u8; READ_BUF];
    while !*shutdown.borrow() {
        let opened = tokio::select! {
            _ = shutdown.changed() => return,
            r = open() => r,
        };
        let mut stream = match opened {
            Ok(s) => s,
            Err(e) => {
                life.open_failed(&e);
                if wait_or_shutdown(&mut shutdown, reopen).await {
                    return;
                }
                continue;
            }
        };
        life.opened();
        let why = loop {
            let mut read = tokio::select! {
                _ = shutdown.changed() => return,
                r = tokio::time::timeout(silence, stream.read(&mut buf)) => r,
            };
            if read.is_err() {
                // Silent, or this process was stopped while the bytes queued up.
                read = tokio::select! {
                    _ = shutdown.changed() => return,
                    r = tokio::time::timeout(RECHECK, stream.read(&mut buf)) => r,
                };
            }
            match read {
                Ok(Ok(0)) => break PortError::EndOfFile,
                Ok(Ok(n)) => life.bytes(&buf[..n]),
                Ok(Err(e)) => break PortError::Read(e),
                Err(_) => {
                    break PortError::Silent {
                        silence_s: silence.as_secs_f64(),
                    };
                }
            }
        };
        drop(stream);
        life.lost(&why);
        if wait_or_shutdown(&mut shutdown, reopen).await {
            return;
        }
    }
}

/// Sleeps `d`; true when shutdown came first.
async fn wait_or_shutdown(shutdown: &mut watch::Receiver<bool>, d: Duration) -> bool {
    if *shutdown.borrow() {
        return true;
    }
    tokio::select! {
        _ = shutdown.changed() => true,
        _ = tokio::time::sleep(d) => *shutdown.borrow(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_that_cannot_open_is_a_typed_error_with_the_os_reason() {
        let cfg = SerialConfig {
            port: "/nonexistent/attituded-test-port".into(),
            ..crate::daemon::config::Config::default().imu.serial()
        };
        let err = open(&cfg).map(|_| ()).unwrap_err();
        assert!(matches!(err, PortError::Open(_)), "{err:?}");
        assert!(err.to_string().starts_with("failed to open: "), "{err}");
        assert_eq!(
            PortError::Silent { silence_s: 1.0 }.to_string(),
            "silent for 1.0 s"
        );
    }
}
