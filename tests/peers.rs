//! Peers that misbehave on the bus: a querier whose link stops reading must not stall the
//! filter thread or any other subscriber.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use attituded::tools::sim::SimConfig;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, simulate,
};
use crate::stalling_proxy::stalling_proxy;

use crate::fixture::keys;
use attituded::contract::Topic;

fn client_config(port: u16) -> zenoh::Config {
    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", "\"client\"").unwrap();
    zc.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zc
}

/// The gaps over 100 ms between consecutive arrivals in `[from, to)` (length, and start after
/// `from`), the largest gap, and how many arrived.
fn gaps(
    arrivals: &[Instant],
    from: Instant,
    to: Instant,
) -> (Vec<(Duration, Duration)>, Duration, usize) {
    let inside: Vec<Instant> = arrivals
        .iter()
        .copied()
        .filter(|t| *t >= from && *t < to)
        .collect();
    let gap = inside
        .windows(2)
        .map(|w| w[1] - w[0])
        .max()
        .unwrap_or(to - from);
    let long = inside
        .windows(2)
        .filter(|w| w[1] - w[0] > Duration::from_millis(100))
        .map(|w| (w[1] - w[0], w[0] - from))
        .collect();
    (long, gap, inside.len())
}

#[test]
fn a_stalled_querier_stalls_neither_the_filter_nor_another_subscriber() {
    let sensors = Sensors::new();
    let port = free_port();
    let cfg = config_for(&sensors, port);
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();

    let (chunks, _) = simulate(SimConfig {
        seed: 5,
        duration_s: 40.0,
        ..SimConfig::default()
    });
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        1.0,
    );
    sub.wait_for(Duration::from_secs(20), "attitude flowing", |m| {
        m.iter().filter(|m| m.is(Topic::Attitude)).count() > 200
    });

    // The querier reaches the daemon through the proxy and keeps asking.
    let proxy_port = free_port();
    let stall = Arc::new(AtomicBool::new(false));
    stalling_proxy(proxy_port, port, stall.clone());
    let querier = zenoh::Wait::wait(zenoh::open(client_config(proxy_port))).unwrap();
    let answered = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let asking = Arc::new(AtomicBool::new(true));
    let asker = {
        let (answered, asking) = (answered.clone(), asking.clone());
        std::thread::spawn(move || {
            while asking.load(Ordering::Relaxed) {
                let a = answered.clone();
                let _ = zenoh::Wait::wait(
                    querier
                        .get(keys().all())
                        .timeout(Duration::from_secs(30))
                        .callback(move |r| {
                            if r.result().is_ok() {
                                a.fetch_add(1, Ordering::Relaxed);
                            }
                        }),
                );
                std::thread::sleep(Duration::from_micros(500));
            }
            std::mem::forget(querier);
        })
    };
    let t0 = Instant::now();
    while answered.load(Ordering::Relaxed) < 20 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the querier got no replies through the proxy"
        );
        std::thread::sleep(Duration::from_millis(10));
    }

    // The shore link stops reading; the querier keeps asking for 12 s. Meanwhile a late joiner
    // on a good link asks too: its answer may wait behind the stalled one (up to zenoh's 5 s
    // block timeout), but it comes.
    stall.store(true, Ordering::Relaxed);
    let from = Instant::now();
    std::thread::sleep(Duration::from_secs(2));
    let asked = Instant::now();
    let late = sub.get(&keys().topic(Topic::Attitude));
    let answered_in = asked.elapsed();
    std::thread::sleep(Duration::from_secs(12).saturating_sub(from.elapsed()));
    let to = Instant::now();
    asking.store(false, Ordering::Relaxed);
    assert!(
        !feeder.is_finished(),
        "the 40 s feed ended before the measurement did"
    );

    let arrivals: Vec<Instant> = sub.of(Topic::Attitude).iter().map(|m| m.at).collect();
    let (long, gap, n) = gaps(&arrivals, from, to);
    let rate = n as f64 / (to - from).as_secs_f64();
    let status = sub.of(Topic::Status);
    let last = &status.last().unwrap().json;
    eprintln!(
        "stalled querier: attitude {rate:.1} Hz, largest gap {gap:?}, gaps over 100 ms {long:?}; \
         a late joiner answered in {answered_in:?}; status queue {} publish {}",
        last["queue"], last["publish"]
    );
    assert_eq!(late.len(), 1, "the late joiner got {late:?}");
    assert!(
        rate > 80.0,
        "attitude at {rate:.1} Hz while a querier stalled"
    );
    // At most two gaps over 100 ms (a loaded test machine stalls a thread now and then), and
    // none over 300 ms; before the fix there was one of 5 s.
    assert!(
        gap < Duration::from_millis(300) && long.len() <= 2,
        "attitude gaps (length, start) {long:?} while a querier stalled"
    );
    let depth = last["queue"]["max_depth"].as_u64().unwrap();
    assert!(
        depth < 1000,
        "the filter thread fell {depth} chunks behind while a querier stalled"
    );
    // The feed ends before the daemon goes (a pty with no reader would block the feeder).
    let _ = feeder.join();
    drop(daemon);
    // The querier's session is stuck behind the proxy: its thread is left to the process's end.
    drop(asker);
}
