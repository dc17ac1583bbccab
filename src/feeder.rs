//! Paced writing of port chunks into pseudo-terminals: the demo, the pty replay, the tests and
//! the latency benchmark feed the daemon with it as the serial ports would, at real time or
//! `speed` times faster.

use std::fs::File;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::sim::{Chunk, Port};

/// What a feed wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FeedStats {
    pub imu_bytes: u64,
    pub compass_bytes: u64,
    pub chunks: u64,
}

/// Writes each chunk to its port's pty master at `start + t_s / speed`; stops early when
/// `stop` turns true. `on_write` hears each chunk just after its last byte was written.
pub fn feed(
    chunks: impl IntoIterator<Item = Chunk>,
    imu: &File,
    compass: &File,
    speed: f64,
    stop: &AtomicBool,
    mut on_write: impl FnMut(&Chunk, Instant),
) -> io::Result<FeedStats> {
    let start = Instant::now();
    let mut stats = FeedStats::default();
    let mut first_t: Option<f64> = None;
    for c in chunks {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let t0 = *first_t.get_or_insert(c.t_s);
        let due = start + Duration::from_secs_f64(((c.t_s - t0) / speed).max(0.0));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let mut out = match c.port {
            Port::Imu => imu,
            Port::Compass => compass,
        };
        out.write_all(&c.bytes)?;
        match c.port {
            Port::Imu => stats.imu_bytes += c.bytes.len() as u64,
            Port::Compass => stats.compass_bytes += c.bytes.len() as u64,
        }
        stats.chunks += 1;
        on_write(&c, Instant::now());
    }
    Ok(stats)
}
