//! systemd's notify protocol (sd_notify(3)) without libsystemd: datagrams to $NOTIFY_SOCKET.
//! READY=1 once both ports are open and zenoh is up; WATCHDOG=1 from the filter thread's data
//! path at half of $WATCHDOG_USEC while IMU frames flow (so a dead IMU or a stalled filter
//! lets systemd's watchdog restart the service); STOPPING=1 on shutdown.

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::time::Duration;

/// A connection to the service manager, or nothing when not run under systemd.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<(UnixDatagram, Target)>,
    watchdog: Option<Duration>,
}

#[derive(Debug, Clone)]
enum Target {
    Path(PathBuf),
    Abstract(Vec<u8>),
}

impl Notifier {
    /// From $NOTIFY_SOCKET and $WATCHDOG_USEC (honouring $WATCHDOG_PID when set).
    pub fn from_env() -> Self {
        let target = std::env::var_os("NOTIFY_SOCKET").and_then(|s| {
            let s = s.to_string_lossy().to_string();
            if let Some(name) = s.strip_prefix('@') {
                Some(Target::Abstract(name.as_bytes().to_vec()))
            } else if s.starts_with('/') {
                Some(Target::Path(PathBuf::from(s)))
            } else {
                None
            }
        });
        let socket = target.and_then(|t| UnixDatagram::unbound().ok().map(|s| (s, t)));
        let pid_ok = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|p| p == std::process::id());
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|us| *us > 0 && pid_ok)
            .map(Duration::from_micros);
        Self { socket, watchdog }
    }

    /// Whether a service manager listens.
    pub fn enabled(&self) -> bool {
        self.socket.is_some()
    }

    /// The watchdog timeout systemd set, if any.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends one notification ("READY=1", "WATCHDOG=1", "STATUS=…"); errors are returned, not fatal.
    pub fn notify(&self, state: &str) -> std::io::Result<()> {
        let Some((sock, target)) = &self.socket else {
            return Ok(());
        };
        match target {
            Target::Path(p) => sock.send_to(state.as_bytes(), p).map(|_| ()),
            Target::Abstract(name) => {
                use std::os::linux::net::SocketAddrExt;
                let addr = std::os::unix::net::SocketAddr::from_abstract_name(name)?;
                sock.send_to_addr(state.as_bytes(), &addr).map(|_| ())
            }
        }
    }

    /// A clone sharing nothing but the target (for the filter thread).
    pub fn try_clone(&self) -> Self {
        Self {
            socket: self
                .socket
                .as_ref()
                .and_then(|(_, t)| UnixDatagram::unbound().ok().map(|s| (s, t.clone()))),
            watchdog: self.watchdog,
        }
    }
}

/// Sends WATCHDOG=1 at most every half watchdog period, driven by the data path.
pub struct WatchdogPinger {
    notifier: Notifier,
    interval_s: f64,
    last_s: f64,
}

impl WatchdogPinger {
    /// None when systemd asked for no watchdog.
    pub fn new(notifier: Notifier) -> Option<Self> {
        let interval_s = notifier.watchdog()?.as_secs_f64() / 2.0;
        notifier.enabled().then_some(Self {
            notifier,
            interval_s,
            last_s: f64::NEG_INFINITY,
        })
    }

    /// Called with the monotonic time of each IMU frame the filter processed.
    pub fn on_frame(&mut self, mono_s: f64) {
        if mono_s - self.last_s >= self.interval_s {
            self.last_s = mono_s;
            if let Err(e) = self.notifier.notify("WATCHDOG=1") {
                tracing::warn!("sd_notify WATCHDOG=1: {e}");
            }
        }
    }
}
