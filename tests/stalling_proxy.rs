//! A TCP proxy that stops reading one direction on demand: a congested shore link. Shared by
//! the `peers` test and the `soak` bench (which includes this file by path).

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// A proxy on 127.0.0.1:`listen` to `upstream`. Both directions are copied until `stall` is
/// set; then the proxy stops reading what the upstream (the daemon) sends, while still passing
/// what the client sends. Returns the count of connections it has accepted.
pub fn stalling_proxy(listen: u16, upstream: u16, stall: Arc<AtomicBool>) -> Arc<AtomicU64> {
    proxy(listen, upstream, move |_| stall.load(Ordering::Relaxed))
}

/// The same, stalling each connection `after` it was accepted (a link that works long enough
/// for the client to learn the daemon's keys and ask at full rate, then stops reading).
#[allow(dead_code)]
pub fn proxy_stalling_after(listen: u16, upstream: u16, after: Duration) -> Arc<AtomicU64> {
    proxy(listen, upstream, move |opened: std::time::Instant| {
        opened.elapsed() >= after
    })
}

fn proxy(
    listen: u16,
    upstream: u16,
    stalled: impl Fn(std::time::Instant) -> bool + Clone + Send + 'static,
) -> Arc<AtomicU64> {
    let l = TcpListener::bind(("127.0.0.1", listen)).expect("proxy bind");
    let conns = Arc::new(AtomicU64::new(0));
    let counted = conns.clone();
    std::thread::spawn(move || {
        for client in l.incoming() {
            let Ok(client) = client else { return };
            let Ok(server) = TcpStream::connect(("127.0.0.1", upstream)) else {
                return;
            };
            counted.fetch_add(1, Ordering::Relaxed);
            // A small receive buffer so that a stalled reader backs the daemon up quickly.
            let small: libc::c_int = 4096;
            // SAFETY: a valid socket and a c_int option of the right size.
            unsafe {
                libc::setsockopt(
                    server.as_raw_fd(),
                    libc::SOL_SOCKET,
                    libc::SO_RCVBUF,
                    (&small as *const libc::c_int).cast(),
                    std::mem::size_of::<libc::c_int>() as libc::socklen_t,
                );
            }
            let (Ok(mut c_r), Ok(mut s_w)) = (client.try_clone(), server.try_clone()) else {
                return;
            };
            std::thread::spawn(move || {
                let mut buf = [0u8; 16384];
                while let Ok(n) = c_r.read(&mut buf) {
                    if n == 0 || s_w.write_all(&buf[..n]).is_err() {
                        break;
                    }
                }
            });
            let (mut s_r, mut c_w) = (server, client);
            let (stalled, opened) = (stalled.clone(), std::time::Instant::now());
            std::thread::spawn(move || {
                let mut buf = [0u8; 1024];
                loop {
                    if stalled(opened) {
                        // Holds the socket open and never reads again.
                        std::thread::sleep(Duration::from_secs(3600));
                        continue;
                    }
                    match s_r.read(&mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => {
                            if c_w.write_all(&buf[..n]).is_err() {
                                break;
                            }
                        }
                    }
                }
            });
        }
    });
    conns
}
