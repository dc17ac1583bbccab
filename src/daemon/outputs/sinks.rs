//! Where the byte-stream outputs (`crate::outputs`) are written: UDP datagrams, a TCP server,
//! a serial port. Every write is non-blocking: a frame that cannot go now (a full socket
//! buffer, a slow TCP client, a serial line nobody drains) is dropped and counted, never
//! waited for, so no reader can hold up the outputs thread, let alone the filter. A sink
//! that cannot open (an address in use, a port not plugged in) says why in its status and
//! tries again every `RETRY`.

use std::io::{ErrorKind, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::contract::messages::OutputStatus;

/// Wait between attempts to open a sink that failed.
pub const RETRY: Duration = Duration::from_secs(2);
/// The most a TCP client may have waiting to be sent, bytes; beyond it frames are dropped
/// for that client (a few seconds of NMEA at the default rates).
pub const CLIENT_BACKLOG: usize = 16 * 1024;
/// The most TCP clients at once; more are refused (closed at once).
pub const MAX_CLIENTS: usize = 16;

/// One destination and its counters.
pub struct Sink {
    kind: Kind,
    status: OutputStatus,
    /// When to try opening again (None: open, or never tried).
    retry_at: Option<Instant>,
}

enum Kind {
    Udp {
        target: String,
        socket: Option<(UdpSocket, SocketAddr)>,
    },
    Tcp {
        listen: String,
        listener: Option<TcpListener>,
        clients: Vec<Client>,
    },
    Serial {
        path: PathBuf,
        baud: u32,
        port: Option<Box<dyn Write + Send>>,
    },
}

struct Client {
    stream: TcpStream,
    /// Bytes accepted but not yet taken by the socket.
    pending: Vec<u8>,
}

impl Sink {
    pub fn udp(profile: &str, target: &str) -> Self {
        Self::new(
            profile,
            format!("udp {target}"),
            Kind::Udp {
                target: target.to_string(),
                socket: None,
            },
        )
    }

    pub fn tcp(profile: &str, listen: &str) -> Self {
        Self::new(
            profile,
            format!("tcp {listen}"),
            Kind::Tcp {
                listen: listen.to_string(),
                listener: None,
                clients: Vec::new(),
            },
        )
    }

    pub fn serial(profile: &str, path: PathBuf, baud: u32) -> Self {
        Self::new(
            profile,
            format!("serial {} {baud}", path.display()),
            Kind::Serial {
                path,
                baud,
                port: None,
            },
        )
    }

    fn new(profile: &str, sink: String, kind: Kind) -> Self {
        Self {
            kind,
            status: OutputStatus {
                profile: profile.to_string(),
                sink,
                ..Default::default()
            },
            retry_at: None,
        }
    }

    pub fn status(&self) -> &OutputStatus {
        &self.status
    }

    /// Opens what is not open (when its retry is due) and takes new TCP clients.
    pub fn service(&mut self, now: Instant) {
        if self.retry_at.is_some_and(|t| now < t) {
            return;
        }
        let opened = match &mut self.kind {
            Kind::Udp { target, socket } if socket.is_none() => open_udp(target).map(|s| {
                *socket = Some(s);
            }),
            Kind::Tcp {
                listen, listener, ..
            } if listener.is_none() => open_tcp(listen).map(|l| *listener = Some(l)),
            Kind::Serial { path, baud, port } if port.is_none() => {
                open_serial(path, *baud).map(|p| *port = Some(p))
            }
            _ => Ok(()),
        };
        match opened {
            Ok(()) => {
                self.retry_at = None;
                if !self.status.open {
                    self.status.open = true;
                    self.status.opens += 1;
                    tracing::info!("{} output: {} open", self.status.profile, self.status.sink);
                }
            }
            Err(e) => self.failed(now, e),
        }
        if let Kind::Tcp {
            listener: Some(l),
            clients,
            ..
        } = &mut self.kind
        {
            accept(l, clients, &mut self.status);
        }
    }

    /// Writes each frame (one datagram each over UDP), dropping what cannot go now.
    pub fn write(&mut self, frames: &[Vec<u8>], now: Instant) {
        if frames.is_empty() {
            return;
        }
        let st = &mut self.status;
        let mut failure = None;
        match &mut self.kind {
            Kind::Udp { socket: None, .. }
            | Kind::Tcp { listener: None, .. }
            | Kind::Serial { port: None, .. } => st.dropped += frames.len() as u64,
            Kind::Udp {
                socket: Some((s, to)),
                ..
            } => {
                for f in frames {
                    match s.send_to(f, *to) {
                        Ok(_) => sent(st, f),
                        Err(e) if e.kind() == ErrorKind::WouldBlock => st.dropped += 1,
                        // An ICMP "unreachable" from an earlier datagram, reported on this one.
                        Err(e) if e.kind() == ErrorKind::ConnectionRefused => st.dropped += 1,
                        Err(e) => {
                            st.dropped += 1;
                            failure = Some(e);
                        }
                    }
                }
            }
            Kind::Tcp { clients, .. } => {
                for f in frames {
                    let mut any = false;
                    clients.retain_mut(|c| match c.send(f) {
                        Ok(true) => {
                            any = true;
                            true
                        }
                        Ok(false) => {
                            st.dropped += 1;
                            true
                        }
                        Err(e) => {
                            tracing::info!("{} output: a TCP client left: {e}", st.profile);
                            false
                        }
                    });
                    if any {
                        sent(st, f);
                    }
                }
                st.clients = clients.len() as u64;
            }
            Kind::Serial { port: Some(p), .. } => {
                for f in frames {
                    match p.write(f) {
                        Ok(n) if n == f.len() => sent(st, f),
                        // Part of a sentence on the line: the reader's checksum drops it.
                        Ok(_) => st.dropped += 1,
                        Err(e)
                            if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
                        {
                            st.dropped += 1
                        }
                        Err(e) => {
                            st.dropped += 1;
                            failure = Some(e);
                            break;
                        }
                    }
                }
            }
        }
        if let Some(e) = failure {
            // Reopened on the next retry (a serial adapter unplugged, a network gone).
            match &mut self.kind {
                Kind::Udp { socket, .. } => *socket = None,
                Kind::Serial { port, .. } => *port = None,
                Kind::Tcp { .. } => {}
            }
            self.failed(now, e.to_string());
        }
    }

    fn failed(&mut self, now: Instant, why: String) {
        let st = &mut self.status;
        st.errors += 1;
        if st.open || st.last_error != why {
            tracing::warn!("{} output: {}: {why}", st.profile, st.sink);
        }
        st.open = false;
        st.last_error = why;
        self.retry_at = Some(now + RETRY);
    }
}

fn sent(st: &mut OutputStatus, f: &[u8]) {
    st.frames += 1;
    st.bytes += f.len() as u64;
}

impl Client {
    /// Ok(true): taken (now or queued); Ok(false): dropped, the client is too far behind;
    /// Err: the client is gone.
    fn send(&mut self, frame: &[u8]) -> std::io::Result<bool> {
        self.flush()?;
        if !self.pending.is_empty() {
            if self.pending.len() + frame.len() > CLIENT_BACKLOG {
                return Ok(false);
            }
            self.pending.extend_from_slice(frame);
            return Ok(true);
        }
        match self.stream.write(frame) {
            Ok(0) => Err(ErrorKind::WriteZero.into()),
            Ok(n) => {
                self.pending.extend_from_slice(&frame[n..]);
                Ok(true)
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                self.pending.extend_from_slice(frame);
                Ok(true)
            }
            Err(e) => Err(e),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        while !self.pending.is_empty() {
            match self.stream.write(&self.pending) {
                Ok(0) => return Err(ErrorKind::WriteZero.into()),
                Ok(n) => {
                    self.pending.drain(..n);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

fn open_udp(target: &str) -> Result<(UdpSocket, SocketAddr), String> {
    let to = target
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve {target}: {e}"))?
        .next()
        .ok_or_else(|| format!("{target} resolves to no address"))?;
    let any: SocketAddr = if to.is_ipv4() {
        ([0, 0, 0, 0], 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let s = UdpSocket::bind(any).map_err(|e| format!("bind {any}: {e}"))?;
    s.set_nonblocking(true).map_err(|e| e.to_string())?;
    // A broadcast address (192.168.1.255:10110) is refused without it.
    if to.is_ipv4() {
        s.set_broadcast(true).map_err(|e| e.to_string())?;
    }
    Ok((s, to))
}

fn open_tcp(listen: &str) -> Result<TcpListener, String> {
    let l = TcpListener::bind(listen).map_err(|e| format!("listen on {listen}: {e}"))?;
    l.set_nonblocking(true).map_err(|e| e.to_string())?;
    Ok(l)
}

fn open_serial(path: &std::path::Path, baud: u32) -> Result<Box<dyn Write + Send>, String> {
    // A zero timeout: a write the line cannot take at once fails with TimedOut (dropped).
    let port = tokio_serial::new(path.to_string_lossy(), baud)
        .timeout(Duration::ZERO)
        .open_native()
        .map_err(|e| format!("open {}: {e}", path.display()))?;
    Ok(Box::new(port))
}

fn accept(l: &TcpListener, clients: &mut Vec<Client>, st: &mut OutputStatus) {
    loop {
        match l.accept() {
            Ok((stream, peer)) => {
                if clients.len() >= MAX_CLIENTS {
                    st.refused += 1;
                    continue; // dropped: closed
                }
                if stream.set_nonblocking(true).is_err() {
                    continue;
                }
                let _ = stream.set_nodelay(true);
                tracing::info!("{} output: TCP client {peer}", st.profile);
                clients.push(Client {
                    stream,
                    pending: Vec::new(),
                });
                st.clients = clients.len() as u64;
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => return,
            Err(e) => {
                // ECONNABORTED and the like: that one client, not the listener.
                tracing::debug!("{} output: accept: {e}", st.profile);
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader, Read};

    fn frames(n: usize) -> Vec<Vec<u8>> {
        (0..n)
            .map(|i| format!("$X,{i}*00\r\n").into_bytes())
            .collect()
    }

    #[test]
    fn udp_sends_one_datagram_per_frame() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut s = Sink::udp("nmea0183", &rx.local_addr().unwrap().to_string());
        let now = Instant::now();
        s.service(now);
        assert!(s.status().open);
        s.write(&frames(3), now);
        let mut buf = [0u8; 64];
        for i in 0..3 {
            let n = rx.recv(&mut buf).unwrap();
            assert_eq!(&buf[..n], format!("$X,{i}*00\r\n").as_bytes());
        }
        assert_eq!((s.status().frames, s.status().dropped), (3, 0));
    }

    #[test]
    fn tcp_serves_every_client_and_a_stalled_one_never_blocks() {
        let probe = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = probe.local_addr().unwrap().to_string();
        drop(probe);
        let mut s = Sink::tcp("nmea0183", &addr);
        let now = Instant::now();
        s.service(now);
        assert!(s.status().open, "{}", s.status().last_error);
        let reader = TcpStream::connect(&addr).unwrap();
        let stalled = TcpStream::connect(&addr).unwrap(); // never reads
        std::thread::sleep(Duration::from_millis(50));
        s.service(now);
        assert_eq!(s.status().clients, 2);
        // Far more than the stalled client's socket buffers and backlog hold.
        let big: Vec<Vec<u8>> = (0..50_000).map(|_| vec![b'x'; 1000]).collect();
        let t0 = Instant::now();
        s.write(&frames(1), now);
        s.write(&big, now);
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "a stalled client blocked"
        );
        assert!(
            s.status().dropped > 0,
            "the stalled client's excess is dropped"
        );
        let mut line = String::new();
        BufReader::new(&reader).read_line(&mut line).unwrap();
        assert_eq!(line, "$X,0*00\r\n");
        drop(stalled);
        drop(reader);
    }

    #[test]
    fn a_tcp_client_that_leaves_is_forgotten() {
        let probe = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = probe.local_addr().unwrap().to_string();
        drop(probe);
        let mut s = Sink::tcp("nmea0183", &addr);
        let now = Instant::now();
        s.service(now);
        let mut c = TcpStream::connect(&addr).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        s.service(now);
        s.write(&frames(1), now);
        let mut buf = [0u8; 16];
        assert!(c.read(&mut buf).unwrap() > 0);
        drop(c);
        for _ in 0..50 {
            s.write(&frames(1), now);
            if s.status().clients == 0 {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(s.status().clients, 0);
    }

    #[test]
    fn an_address_in_use_is_an_error_retried_later() {
        let taken = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = taken.local_addr().unwrap().to_string();
        let mut s = Sink::tcp("tss1", &addr);
        let now = Instant::now();
        s.service(now);
        assert!(!s.status().open);
        assert_eq!(s.status().errors, 1);
        assert!(
            s.status().last_error.contains(&addr),
            "{}",
            s.status().last_error
        );
        s.write(&frames(2), now);
        assert_eq!(s.status().dropped, 2);
        s.service(now + Duration::from_millis(10));
        assert_eq!(s.status().errors, 1, "not retried before RETRY");
        drop(taken);
        s.service(now + RETRY);
        assert!(s.status().open);
        assert_eq!(s.status().opens, 1);
    }

    #[test]
    fn a_serial_line_gets_the_frames_and_a_full_one_drops_them_without_waiting() {
        let pty = crate::stream::pty::Pty::open().unwrap();
        let mut s = Sink::serial("tss1", pty.path().to_path_buf(), 19200);
        let now = Instant::now();
        s.service(now);
        assert!(s.status().open, "{}", s.status().last_error);
        s.write(&frames(2), now);
        let mut got = vec![0u8; 18];
        std::io::Read::read_exact(&mut pty.master(), &mut got).unwrap();
        assert_eq!(got, b"$X,0*00\r\n$X,1*00\r\n");
        // Nobody reads now: the line fills, and the rest is dropped at once.
        let big: Vec<Vec<u8>> = (0..2000).map(|_| vec![b'x'; 1000]).collect();
        let t0 = Instant::now();
        s.write(&big, now);
        assert!(t0.elapsed() < Duration::from_secs(2), "a full line blocked");
        assert!(s.status().dropped > 0);
        assert!(s.status().open);
    }
}
