//! A userspace link emulator: a TCP relay that makes a loopback connection behave like a slow,
//! laggy, dropping 3G or wireless link (the kernel here has no `netem`). Each direction is
//! capped at `rate_bps` (bytes are taken from the sender only as fast as the link carries
//! them, so the backlog stays in the sender's own buffers, as on a link with a short queue),
//! a new connection's first bytes held one round trip more (the TCP handshake, which the relay
//! answers locally, would have crossed the link), delayed by `latency` ± `jitter` (order kept, as TCP keeps it), and the whole link can be
//! taken down: while it is down nothing moves either way and new connections are refused; when
//! it comes back, [`LinkEmulator::restore`] can close every connection of before (a modem that
//! re-attached), so the ends must reconnect on new ones.
//!
//! Its own tests below: what goes in comes out, at the rate and after the delay asked for,
//! and nothing passes while the link is down.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What the link does to every byte.
#[derive(Clone, Copy, Debug)]
pub struct Profile {
    /// Each direction's capacity, bit/s.
    pub rate_bps: f64,
    /// One-way delay and its spread (uniform in ± `jitter`), each byte's, in order.
    pub latency: Duration,
    pub jitter: Duration,
}

impl Profile {
    /// A 3G uplink of `kbit_s` with 300 ± 100 ms one way.
    pub fn cellular(kbit_s: f64) -> Self {
        Self {
            rate_bps: kbit_s * 1000.0,
            latency: Duration::from_millis(300),
            jitter: Duration::from_millis(100),
        }
    }
}

/// The two directions: from the side that connects (the vehicle) and towards it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dir {
    Up = 0,
    Down = 1,
}

struct Shared {
    profile: Profile,
    down: AtomicBool,
    /// Bumped by `restore(true)`: a connection of an older generation closes.
    generation: AtomicU64,
    /// Bytes delivered, per direction.
    bytes: [AtomicU64; 2],
    accepted: AtomicU64,
    refused: AtomicU64,
    /// Set when the emulator is dropped: every thread ends.
    stop: AtomicBool,
}

/// A relay on 127.0.0.1:[`port`](Self::port) to `upstream`.
pub struct LinkEmulator {
    port: u16,
    shared: Arc<Shared>,
}

/// The relay's receive buffer on each socket it reads: small, so that what the link cannot
/// carry yet waits in the sender's buffers, not in the relay's kernel (a link with a short
/// queue, the case where the sender's settings decide the backlog).
const RCVBUF: libc::c_int = 4096;
/// The most read at once: about one TCP segment.
const CHUNK: usize = 1400;
/// How often a waiting thread looks again at the link's state.
const POLL: Duration = Duration::from_millis(5);

fn small_rcvbuf(fd: &impl AsRawFd) {
    // SAFETY: a valid socket and a c_int option of the right size.
    unsafe {
        libc::setsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&RCVBUF as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

impl LinkEmulator {
    pub fn start(upstream: SocketAddr, profile: Profile) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").expect("emulator bind");
        small_rcvbuf(&listener);
        let port = listener.local_addr().unwrap().port();
        let shared = Arc::new(Shared {
            profile,
            down: AtomicBool::new(false),
            generation: AtomicU64::new(0),
            bytes: [AtomicU64::new(0), AtomicU64::new(0)],
            accepted: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let s = shared.clone();
        listener.set_nonblocking(true).unwrap();
        std::thread::spawn(move || {
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            while !s.stop.load(Ordering::Relaxed) {
                let client = match listener.accept() {
                    Ok((c, _)) => c,
                    Err(e) if e.kind() == ErrorKind::WouldBlock => {
                        std::thread::sleep(POLL);
                        continue;
                    }
                    Err(_) => return,
                };
                if s.down.load(Ordering::Relaxed) {
                    // No route: the connection is closed at once.
                    s.refused.fetch_add(1, Ordering::Relaxed);
                    drop(client);
                    continue;
                }
                let Ok(server) = TcpStream::connect(upstream) else {
                    s.refused.fetch_add(1, Ordering::Relaxed);
                    continue;
                };
                small_rcvbuf(&server);
                s.accepted.fetch_add(1, Ordering::Relaxed);
                let generation = s.generation.load(Ordering::Relaxed);
                client.set_nonblocking(false).unwrap();
                for (from, to, dir) in [
                    (
                        client.try_clone().unwrap(),
                        server.try_clone().unwrap(),
                        Dir::Up,
                    ),
                    (
                        server.try_clone().unwrap(),
                        client.try_clone().unwrap(),
                        Dir::Down,
                    ),
                ] {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    pump(s.clone(), from, to, dir, generation, seed);
                }
            }
        });
        Self { port, shared }
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    /// The link goes down: nothing moves, new connections are refused.
    pub fn cut(&self) {
        self.shared.down.store(true, Ordering::Relaxed);
    }

    /// The link comes back; `reset` closes every connection made before (they must reconnect).
    pub fn restore(&self, reset: bool) {
        if reset {
            self.shared.generation.fetch_add(1, Ordering::Relaxed);
        }
        self.shared.down.store(false, Ordering::Relaxed);
    }

    /// Bytes delivered in `dir` so far.
    pub fn bytes(&self, dir: Dir) -> u64 {
        self.shared.bytes[dir as usize].load(Ordering::Relaxed)
    }

    /// Connections carried, and refused (while down, or with the upstream closed).
    pub fn connections(&self) -> (u64, u64) {
        (
            self.shared.accepted.load(Ordering::Relaxed),
            self.shared.refused.load(Ordering::Relaxed),
        )
    }
}

impl Drop for LinkEmulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        self.shared.generation.fetch_add(1, Ordering::Relaxed);
    }
}

/// One direction: a reader that takes bytes at the link's rate and stamps each chunk with when
/// it arrives at the far end, and a writer that hands it over then.
fn pump(
    s: Arc<Shared>,
    mut from: TcpStream,
    mut to: TcpStream,
    dir: Dir,
    generation: u64,
    seed: u64,
) {
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    let closed = move |s: &Shared| {
        s.generation.load(Ordering::Relaxed) != generation || s.stop.load(Ordering::Relaxed)
    };
    let rs = s.clone();
    from.set_read_timeout(Some(POLL)).unwrap();
    std::thread::spawn(move || {
        let s = rs;
        let p = s.profile;
        let mut rng = seed | 1;
        // The handshake's round trip, before the first byte of the side that connected.
        let mut free_at = Instant::now()
            + if dir == Dir::Up {
                2 * p.latency
            } else {
                Duration::ZERO
            };
        let mut last_release = Instant::now();
        let mut buf = vec![0u8; CHUNK];
        loop {
            if closed(&s) {
                let _ = from.shutdown(Shutdown::Both);
                return;
            }
            if s.down.load(Ordering::Relaxed) {
                std::thread::sleep(POLL);
                continue;
            }
            // The link is busy until the last chunk has gone out.
            let now = Instant::now();
            if free_at > now {
                std::thread::sleep((free_at - now).min(POLL));
                continue;
            }
            let n = match from.read(&mut buf) {
                Ok(0) => return, // the sender closed: the writer ends when the channel does
                Ok(n) => n,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    continue;
                }
                Err(_) => return,
            };
            free_at = now.max(free_at) + Duration::from_secs_f64(n as f64 * 8.0 / p.rate_bps);
            // xorshift64: a jitter uniform in ± jitter.
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let u = (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let delay = p.latency.as_secs_f64() + u * p.jitter.as_secs_f64();
            let release = (free_at + Duration::from_secs_f64(delay.max(0.0))).max(last_release);
            last_release = release;
            if tx.send((release, buf[..n].to_vec())).is_err() {
                return;
            }
        }
    });
    std::thread::spawn(move || {
        loop {
            let (release, chunk) = match rx.recv_timeout(POLL) {
                Ok(c) => c,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if closed(&s) {
                        let _ = to.shutdown(Shutdown::Both);
                        return;
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    let _ = to.shutdown(Shutdown::Write);
                    return;
                }
            };
            // In flight: it lands when due, and not while the link is down.
            loop {
                if closed(&s) {
                    let _ = to.shutdown(Shutdown::Both);
                    return;
                }
                let now = Instant::now();
                if s.down.load(Ordering::Relaxed) || release > now {
                    std::thread::sleep(if release > now {
                        (release - now).min(POLL)
                    } else {
                        POLL
                    });
                    continue;
                }
                break;
            }
            if to.write_all(&chunk).is_err() {
                return;
            }
            s.bytes[dir as usize].fetch_add(chunk.len() as u64, Ordering::Relaxed);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An echo server: what comes in goes back.
    fn echo() -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        std::thread::spawn(move || {
            for c in l.incoming() {
                let Ok(mut c) = c else { return };
                std::thread::spawn(move || {
                    let mut r = c.try_clone().unwrap();
                    let _ = std::io::copy(&mut r, &mut c);
                });
            }
        });
        addr
    }

    fn read_exactly(c: &mut TcpStream, n: usize, timeout: Duration) -> Vec<u8> {
        c.set_read_timeout(Some(timeout)).unwrap();
        let mut got = vec![0u8; n];
        c.read_exact(&mut got).unwrap();
        got
    }

    #[test]
    fn what_goes_in_comes_out_in_order_at_the_rate_and_after_the_delay() {
        let link = LinkEmulator::start(echo(), Profile::cellular(32.0));
        let mut c = TcpStream::connect(("127.0.0.1", link.port())).unwrap();
        // One byte there and back: two one-way delays, 2 × (300 ± 100) ms, and on a new
        // connection the handshake's round trip (2 × 300 ms) before it.
        let round_trip = |c: &mut TcpStream| {
            let t0 = Instant::now();
            c.write_all(b"x").unwrap();
            assert_eq!(read_exactly(c, 1, Duration::from_secs(5)), b"x");
            t0.elapsed()
        };
        let (first, then) = (round_trip(&mut c), round_trip(&mut c));
        eprintln!(
            "link emulator: round trip of one byte {first:?} on a new connection, then {then:?}"
        );
        assert!(
            (Duration::from_millis(1000)..Duration::from_millis(1500)).contains(&first),
            "{first:?}"
        );
        assert!(
            (Duration::from_millis(400)..Duration::from_millis(900)).contains(&then),
            "{then:?}"
        );
        // 16 kB there and back at 32 kbit/s: 4 s each way, overlapped, plus the delay.
        let data: Vec<u8> = (0..16_000u32).map(|i| (i * 7 + i / 251) as u8).collect();
        let writer = {
            let mut w = c.try_clone().unwrap();
            let data = data.clone();
            std::thread::spawn(move || w.write_all(&data).unwrap())
        };
        let t0 = Instant::now();
        let back = read_exactly(&mut c, data.len(), Duration::from_secs(20));
        let took = t0.elapsed().as_secs_f64();
        writer.join().unwrap();
        assert!(back == data, "the bytes came back changed or out of order");
        let rate = data.len() as f64 * 8.0 / took;
        eprintln!("link emulator: 16 kB back in {took:.2} s ({rate:.0} bit/s)");
        assert!((4.0..6.5).contains(&took), "took {took:.2} s");
        // Each direction counts a chunk once its write returned: the echo of the last chunk
        // can reach us before the thread that wrote it upstream has counted it (a loaded
        // machine preempts it), so the counts are awaited, not read at once.
        let t_count = Instant::now();
        while (link.bytes(Dir::Up), link.bytes(Dir::Down)) != (16_002, 16_002)
            && t_count.elapsed() < Duration::from_secs(5)
        {
            std::thread::sleep(POLL);
        }
        assert_eq!(link.bytes(Dir::Up), 16_002);
        assert_eq!(link.bytes(Dir::Down), 16_002);
    }

    #[test]
    fn nothing_passes_while_down_and_a_reset_closes_the_old_connections() {
        let link = LinkEmulator::start(
            echo(),
            Profile {
                rate_bps: 1e6,
                latency: Duration::from_millis(20),
                jitter: Duration::ZERO,
            },
        );
        let mut c = TcpStream::connect(("127.0.0.1", link.port())).unwrap();
        c.write_all(b"a").unwrap();
        assert_eq!(read_exactly(&mut c, 1, Duration::from_secs(2)), b"a");
        link.cut();
        c.write_all(b"b").unwrap();
        c.set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let mut one = [0u8; 1];
        assert!(
            c.read(&mut one).is_err(),
            "a byte passed a link that is down"
        );
        // A new connection while down is closed at once.
        let mut late = TcpStream::connect(("127.0.0.1", link.port())).unwrap();
        late.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        assert!(matches!(late.read(&mut one), Ok(0) | Err(_)));
        // Back without a reset: what was held arrives.
        link.restore(false);
        assert_eq!(read_exactly(&mut c, 1, Duration::from_secs(2)), b"b");
        // Down and back with a reset: the old connection is closed, a new one works.
        link.cut();
        link.restore(true);
        c.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let _ = c.write_all(b"c");
        assert!(
            matches!(c.read(&mut one), Ok(0) | Err(_)),
            "the old connection outlived the reset"
        );
        let mut fresh = TcpStream::connect(("127.0.0.1", link.port())).unwrap();
        fresh.write_all(b"d").unwrap();
        assert_eq!(read_exactly(&mut fresh, 1, Duration::from_secs(2)), b"d");
        assert_eq!(link.connections(), (2, 1));
    }
}
