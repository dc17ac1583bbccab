//! The IMU port's own reading thread. Blocking reads on a thread of its own, not a tokio
//! task: the runtime's reactor is woken by every frame that reaches an edge-triggered poller,
//! read or not, so a reader that pauses costs nothing only when it polls the port itself.
//!
//! It paces its reads by the filter thread: when the filter next waits for a read far enough
//! ahead (the frame it will publish next, `DropOldestQueue::wake_from`), the reader sleeps
//! until shortly before it and then takes the frames that came meanwhile in one read. They are
//! stamped back from that read at the nominal rate (`pipeline::Pipeline::imu_bytes`), as a USB
//! adapter's 16 ms batches are; the frame due is read as it arrives. At 100 Hz attitude and a
//! 1 kHz IMU that is about three reads per ten frames instead of ten. With attitude at every
//! frame there is never a pause.

use std::io::Read;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::watch;

use crate::daemon::config::SerialConfig;
use crate::daemon::input::health::PortHealth;
use crate::daemon::input::serial::{Input, Line, LineLife, PortError, READ_BUF, builder};
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::pipeline::BACKLOG_S;
use crate::stream::Port;

/// How often a blocked read returns to look at the shutdown flag and the silence.
const POLL: Duration = Duration::from_millis(100);
/// The reader wakes this long before the read the filter thread waits for, so that the read of
/// the frames meanwhile does not wake the filter on its own (a thread's sleep here overruns by
/// 0.15 ms at p99; one that overruns more costs the filter an early wake-up, and only one that
/// overruns by more than half a frame more delays the frame due), s.
const PACE_MARGIN_S: f64 = 0.0002;
/// Pauses shorter than this are not worth a sleep, s.
const PACE_MIN_S: f64 = 0.001;
/// The longest pause: its backlog must stay well inside what the pipeline still takes for a
/// live read (`BACKLOG_S`), s.
const PACE_MAX_S: f64 = BACKLOG_S / 2.0;

/// How long to leave the frames in the port's buffer before the next read (None: read on).
fn pause(wake_from: Option<f64>, now_s: f64) -> Option<Duration> {
    let ahead = wake_from? - now_s - PACE_MARGIN_S;
    (ahead >= PACE_MIN_S).then(|| Duration::from_secs_f64(ahead.min(PACE_MAX_S)))
}

/// Reads IMU port `cfg` until `shutdown` turns true, reopening it on loss.
pub fn run(
    cfg: SerialConfig,
    epoch: Instant,
    queue: Arc<DropOldestQueue<Input>>,
    health: Arc<PortHealth>,
    shutdown: watch::Receiver<bool>,
) {
    // A thread is not cancelled with the runtime as a task is: a dropped sender (the daemon
    // gone without saying stop) is a stop too.
    let stopping = || *shutdown.borrow() || shutdown.has_changed().is_err();
    // Sleeps `d` in steps short enough to see a shutdown; true when it came.
    let wait = |d: Duration| {
        let end = Instant::now() + d;
        while !stopping() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            std::thread::sleep(left.min(POLL));
        }
        true
    };
    let line = Line::serial(Port::Imu, &cfg);
    let (silence, reopen) = (line.silence, line.reopen);
    let mut life = LineLife::new(line, epoch, queue, health);
    let mut buf = vec![0u8; READ_BUF];
    while !stopping() {
        let mut port = match builder(&cfg).timeout(POLL).open() {
            Ok(p) => p,
            Err(e) => {
                life.open_failed(&PortError::Open(e.into()));
                if wait(reopen) {
                    return;
                }
                continue;
            }
        };
        life.opened();
        let mut last_bytes = Instant::now();
        // A read that timed out past the silence is tried once more before the port counts
        // as lost: the first may have timed out while this process was stopped with bytes
        // queuing up, and the next one returns them at once.
        let mut recheck = false;
        let why = loop {
            if stopping() {
                return;
            }
            match port.read(&mut buf) {
                Ok(0) => break PortError::EndOfFile,
                Ok(n) => {
                    last_bytes = Instant::now();
                    recheck = false;
                    life.bytes(&buf[..n]);
                    let now_s = epoch.elapsed().as_secs_f64();
                    if let Some(d) = pause(life.queue.wake_from(), now_s) {
                        std::thread::sleep(d);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    if last_bytes.elapsed() >= silence {
                        if recheck {
                            break PortError::Silent {
                                silence_s: silence.as_secs_f64(),
                            };
                        }
                        recheck = true;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => break PortError::Read(e),
            }
        };
        drop(port);
        life.lost(&why);
        if wait(reopen) {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reader_pauses_until_shortly_before_the_read_the_filter_waits_for() {
        // Nothing asked, or the filter's read is already close: read on.
        assert_eq!(pause(None, 1.0), None);
        assert_eq!(pause(Some(1.0011), 1.0), None);
        assert_eq!(pause(Some(0.9), 1.0), None);
        // 8.5 ms ahead: sleep to 0.2 ms before it.
        let d = pause(Some(1.0085), 1.0).unwrap();
        assert!((d.as_secs_f64() - 0.0083).abs() < 1e-9, "{d:?}");
        // Far ahead (attitude at 1 Hz): never a backlog the pipeline would take for a stall.
        let d = pause(Some(2.0), 1.0).unwrap();
        assert!(d.as_secs_f64() <= BACKLOG_S / 2.0, "{d:?}");
    }

    #[test]
    fn the_reader_stops_on_a_stop_or_when_the_daemon_is_gone_without_one() {
        let cfg = SerialConfig {
            port: "/nonexistent/attituded-test-port".into(),
            reopen_interval_s: 60.0,
            ..crate::daemon::config::Config::default().imu.serial()
        };
        for say_stop in [true, false] {
            let (tx, rx) = watch::channel(false);
            let queue = Arc::new(DropOldestQueue::new(16));
            let health = Arc::new(PortHealth::new("imu", cfg.port.display().to_string()));
            let (c, h) = (cfg.clone(), health.clone());
            let t0 = Instant::now();
            let reader = std::thread::spawn(move || run(c, Instant::now(), queue, h, rx));
            std::thread::sleep(Duration::from_millis(200));
            if say_stop {
                tx.send(true).unwrap();
            } else {
                drop(tx);
            }
            reader.join().unwrap();
            // Well before the next reopen, 60 s away.
            assert!(
                t0.elapsed() < Duration::from_secs(5),
                "stop {say_stop}: {:?}",
                t0.elapsed()
            );
            assert!(
                health.last_error().starts_with("failed to open"),
                "{}",
                health.last_error()
            );
        }
    }
}
