//! The GNSS receiver read through gpsd: connect to gpsd's TCP port, ask for its JSON reports
//! (`?WATCH={"enable":true,"json":true}`), and queue what it sends as the GNSS stream, as a
//! serial task queues a port's bytes. The reports are decoded by the filter thread
//! (`protocol::gnss`), so a recording holds gpsd's lines and replays them. A gpsd that is not
//! running, refuses, closes or goes silent is reported and reconnected every
//! `gnss.reopen_interval_s`, like a lost serial port.

use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;
use tokio::sync::watch;

use crate::daemon::config::GnssSection;
use crate::daemon::input::health::PortHealth;
use crate::daemon::input::serial::{Input, Line, PortError, Source, read_task};
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::stream::Port;

/// What the daemon asks gpsd for: every device's reports, as JSON, one per line.
pub const WATCH: &[u8] = b"?WATCH={\"enable\":true,\"json\":true}\n";

/// The longest a connection attempt may take, s (a host that drops packets).
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Connects to gpsd at `addr` and asks for its reports.
async fn connect(addr: String) -> Result<Box<dyn Source>, PortError> {
    let timed_out = || std::io::Error::new(std::io::ErrorKind::TimedOut, "timed out");
    let mut stream = tokio::time::timeout(CONNECT_TIMEOUT, TcpStream::connect(&addr))
        .await
        .map_err(|_| PortError::Connect(timed_out()))?
        .map_err(PortError::Connect)?;
    // Latency over throughput: reports are small and each is wanted at once.
    let _ = stream.set_nodelay(true);
    stream.write_all(WATCH).await.map_err(PortError::Watch)?;
    Ok(Box::new(stream))
}

/// Runs the gpsd connection until `shutdown` turns true.
pub async fn gpsd_task(
    cfg: GnssSection,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    shutdown: watch::Receiver<bool>,
) {
    let addr = cfg.gpsd.clone();
    let line = Line {
        port: Port::Gnss,
        path: format!("gpsd://{addr}"),
        silence: Duration::from_secs_f64(cfg.silence_timeout_s),
        reopen: Duration::from_secs_f64(cfg.reopen_interval_s),
        opened: "(gpsd JSON reports)".into(),
    };
    read_task(
        line,
        || connect(addr.clone()),
        epoch,
        queue,
        health,
        shutdown,
    )
    .await;
}
