//! systemd's notify protocol: the daemon, started with NOTIFY_SOCKET pointing at a socket the
//! test owns and a 1 s watchdog, says READY=1 once its ports are open and zenoh is up, sends
//! WATCHDOG=1 while IMU frames flow, stops pinging when the IMU goes silent, and says
//! STOPPING=1 on SIGTERM.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use attituded::tools::sim::SimConfig;

use crate::fixture::{Daemon, Sensors, config_for, feed_in_background, free_port, simulate};

#[test]
fn ready_then_watchdog_while_frames_flow_and_silence_after() {
    let sensors = Sensors::new();
    let cfg = config_for(&sensors, free_port());
    let cfg_path = sensors.dir.path().join("attituded.toml");
    std::fs::write(&cfg_path, toml::to_string(&cfg).unwrap()).unwrap();
    let sock_path = sensors.dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let t0 = Instant::now();
    let mut daemon = Daemon::start_with_env(
        &cfg_path,
        &[
            ("NOTIFY_SOCKET", sock_path.display().to_string()),
            ("WATCHDOG_USEC", "1000000".into()),
        ],
    );
    let mut got: Vec<(Duration, String)> = Vec::new();
    let recv_until = |until: Duration, got: &mut Vec<(Duration, String)>| {
        let mut buf = [0u8; 512];
        while t0.elapsed() < until {
            if let Ok(n) = sock.recv(&mut buf) {
                got.push((t0.elapsed(), String::from_utf8_lossy(&buf[..n]).to_string()));
            }
        }
    };
    recv_until(Duration::from_secs(3), &mut got);
    assert!(
        got.iter().any(|(_, m)| m.starts_with("READY=1")),
        "no READY=1: {got:?}\n{}",
        daemon.stderr()
    );
    assert!(
        !got.iter().any(|(_, m)| m.contains("WATCHDOG=1")),
        "watchdog ping before any IMU frame: {got:?}"
    );

    let (chunks, _) = simulate(SimConfig {
        seed: 21,
        duration_s: 6.0,
        ..SimConfig::default()
    });
    let feeding_from = t0.elapsed();
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    )
    .join()
    .unwrap();
    let fed_until = t0.elapsed();
    recv_until(fed_until + Duration::from_secs(3), &mut got);

    let pings: Vec<Duration> = got
        .iter()
        .filter(|(_, m)| m == "WATCHDOG=1")
        .map(|(t, _)| *t)
        .collect();
    let during = pings
        .iter()
        .filter(|t| **t >= feeding_from && **t <= fed_until + Duration::from_millis(100))
        .count();
    // Half of the 1 s watchdog period: about 12 pings in 6 s of frames.
    assert!(during >= 8, "{during} pings while frames flowed: {pings:?}");
    let late = pings
        .iter()
        .filter(|t| **t > fed_until + Duration::from_millis(700))
        .count();
    assert_eq!(
        late, 0,
        "pings went on after the IMU went silent: {pings:?} (fed until {fed_until:?})"
    );

    let (st, _) = daemon.terminate();
    assert!(st.success());
    recv_until(t0.elapsed() + Duration::from_millis(300), &mut got);
    assert!(got.iter().any(|(_, m)| m == "STOPPING=1"), "{got:?}");
}
