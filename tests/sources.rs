//! Two instruments on the compass port, as a NMEA multiplexer sends them: the simulated compass
//! (`$HCHDG`) and a second heading 6° off (`$IIHDT`). Offline, the second never moves the
//! estimate, and takes over only when the first falls silent; through the daemon, the status
//! lists both, says which is used and that they disagree, and the log says so once. Two GNSS
//! receivers on one stream (`GN` and a `GP` 1.5 m/s fast) likewise: one is used. A
//! dual-antenna receiver's `$GNHDT` on the GNSS stream, its baseline across the boat, is a
//! heading source once its offset is configured.

use std::time::Duration;

use attituded::contract::Topic;
use attituded::estimator::FilterKind;
use attituded::protocol::compass::{
    CompassCorrection, decode_sentence, encode_hdt, true_heading_deg,
};
use attituded::protocol::gnss::encode_rmc;
use attituded::replay;
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::stream::{Chunk, Port};
use attituded::tools::sim::{SimConfig, SimEvent};

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};

/// How far the second instrument reads from the first, deg.
const OFFSET_DEG: f64 = 6.0;

/// `chunks` with a second instrument's `$IIHDT` after each compass line, `OFFSET_DEG` off; the
/// first instrument's lines from `first_until_s` on are dropped.
fn multiplexed(chunks: Vec<Chunk>, first_until_s: f64) -> Vec<Chunk> {
    let mut out = Vec::with_capacity(chunks.len() * 2);
    for c in chunks {
        if c.port != Port::Compass {
            out.push(c);
            continue;
        }
        let line = std::str::from_utf8(&c.bytes).unwrap().trim_end();
        let s = decode_sentence(line).unwrap();
        let true_deg = true_heading_deg(&s, &CompassCorrection::default());
        let second = Chunk {
            t_s: c.t_s,
            port: Port::Compass,
            bytes: encode_hdt("II", (true_deg + OFFSET_DEG).rem_euclid(360.0)).into_bytes(),
        };
        if c.t_s < first_until_s {
            out.push(c);
        }
        out.push(second);
    }
    out
}

fn sim() -> SimConfig {
    SimConfig {
        duration_s: 120.0,
        seed: 21,
        ..SimConfig::default()
    }
}

fn capture(chunks: Vec<Chunk>) -> Capture {
    Capture::from_events(chunks.into_iter().map(SimEvent::Chunk))
}

#[test]
fn a_second_instrument_on_the_port_never_moves_the_estimate_until_the_first_stops() {
    let (chunks, _) = simulate(sim());
    let settings = ReplaySettings::for_simulation(&sim());
    let alone = replay::run(&capture(chunks.clone()), settings.pipeline(), 10.0);
    let mut pipeline = settings.pipeline();
    let both = replay::run_through(
        &capture(multiplexed(chunks.clone(), f64::INFINITY)),
        &mut pipeline,
        10.0,
    );
    // Not one estimate differs: the second instrument is counted, never used.
    assert_eq!(alone.estimates, both.estimates);
    let sel = &pipeline.heading_sources;
    assert_eq!(sel.selected().unwrap().as_str(), "HCHDG");
    let [hdg, hdt] = sel.sources() else {
        panic!("{:?}", sel.sources())
    };
    assert_eq!(hdt.name.as_str(), "IIHDT");
    assert_eq!((hdg.ignored, hdt.used), (0, 0));
    assert!(hdt.ignored > 1000, "{hdt:?}");
    assert!(hdt.disagrees, "{hdt:?}");
    assert!(
        (hdt.mean_difference_deg.unwrap() - OFFSET_DEG).abs() < 0.5,
        "{hdt:?}"
    );
    assert_eq!(sel.switches(), 0);

    // The first stops at 60 s: the second takes over within the failover time, once.
    let mut pipeline = settings.pipeline();
    let failed = replay::run_through(
        &capture(multiplexed(chunks.clone(), 60.0)),
        &mut pipeline,
        10.0,
    );
    let sel = &pipeline.heading_sources;
    assert_eq!(sel.selected().unwrap().as_str(), "IIHDT");
    assert_eq!(sel.switches(), 1);
    // Until then, the same estimates as the first alone.
    let before = |e: &[attituded::estimator::Estimate]| -> usize {
        e.iter().take_while(|e| e.imu_time_s < 60.0).count()
    };
    let n = before(&failed.estimates);
    assert!(n > 500);
    assert_eq!(failed.estimates[..n], alone.estimates[..n]);

    // Configured, the second is the one, from the start.
    let mut settings = settings.clone();
    settings.compass_source = Some("IIHDT".into());
    let mut pipeline = settings.pipeline();
    replay::run_through(
        &capture(multiplexed(chunks, f64::INFINITY)),
        &mut pipeline,
        10.0,
    );
    let sel = &pipeline.heading_sources;
    assert_eq!(sel.selected().unwrap().as_str(), "IIHDT");
    assert_eq!(sel.sources()[0].used, 0);
}

#[test]
fn the_daemon_lists_the_instruments_uses_one_and_says_they_disagree() {
    let sensors = Sensors::new();
    let port = free_port();
    let cfg = config_for(&sensors, port);
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    let (chunks, _) = simulate(SimConfig {
        duration_s: 60.0,
        ..sim()
    });
    feed_in_background(
        multiplexed(chunks, 40.0),
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        4.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Status, 55.0, Duration::from_secs(10));
    let statuses: Vec<_> = sub.of(Topic::Status).into_iter().map(|m| m.json).collect();
    // While both talk: the first is used, the second disagrees, the daemon is degraded.
    let both = statuses
        .iter()
        .rfind(|s| (30.0..38.0).contains(&s["imu_time_s"].as_f64().unwrap_or(0.0)))
        .expect("a status between 30 and 38 s")
        .clone();
    let sources = both["compass"]["sources"].as_array().unwrap();
    assert_eq!(sources.len(), 2, "{both}");
    assert_eq!(sources[0]["name"], "HCHDG");
    assert_eq!(sources[0]["selected"], true);
    assert_eq!(sources[1]["name"], "IIHDT");
    assert_eq!(sources[1]["selected"], false);
    assert_eq!(sources[1]["disagrees"], true, "{both}");
    assert!(
        both["health_reasons"].as_array().unwrap().iter().any(|r| r
            .as_str()
            .unwrap()
            .starts_with("compass_sources_disagree: IIHDT is +6.")),
        "{both}"
    );
    assert_eq!(both["health"], "degraded");
    // After the first stopped: a failover to the second, counted.
    let last = statuses.last().unwrap();
    assert_eq!(last["compass"]["source_switches"], 1, "{last}");
    assert_eq!(last["compass"]["sources"][1]["selected"], true, "{last}");
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
    let log = daemon.stderr();
    assert!(log.contains("headings from HCHDG"), "{log}");
    assert!(
        log.contains("HCHDG gave no heading for 3 s; headings now from IIHDT"),
        "{log}"
    );
    assert_eq!(log.matches("compass_sources_disagree").count(), 1, "{log}");
}

/// `chunks` with a second receiver's RMC (`GP`, `SPEED_ERROR_MPS` fast) after each epoch of the
/// first (`GN`), whose epochs from `first_until_s` on are dropped.
fn two_receivers(chunks: Vec<Chunk>, first_until_s: f64) -> Vec<Chunk> {
    const SPEED_ERROR_MPS: f64 = 1.5;
    let mut out = Vec::with_capacity(chunks.len() * 2);
    for c in chunks {
        if c.port != Port::Gnss {
            out.push(c);
            continue;
        }
        let text = String::from_utf8(c.bytes.clone()).unwrap();
        let rmc = text.lines().find(|l| l.starts_with("$GNRMC")).unwrap();
        let r = attituded::protocol::gnss::decode_line(rmc.as_bytes()).unwrap();
        let second = Chunk {
            t_s: c.t_s,
            port: Port::Gnss,
            bytes: encode_rmc(
                "GP",
                r.time_unix_s.unwrap(),
                r.lat_lon_deg.unwrap(),
                r.speed_mps.unwrap() + SPEED_ERROR_MPS,
                r.track_deg.unwrap(),
                true,
            )
            .into_bytes(),
        };
        if c.t_s < first_until_s {
            out.push(c);
        }
        out.push(second);
    }
    out
}

#[test]
fn a_second_gnss_receiver_on_the_stream_is_counted_and_used_only_when_the_first_stops() {
    let s = SimConfig {
        gnss_rate_hz: 2.0,
        ..sim()
    };
    let (chunks, _) = simulate(s.clone());
    let settings = ReplaySettings::for_simulation(&s);
    let alone = replay::run(&capture(chunks.clone()), settings.pipeline(), 10.0);
    let mut pipeline = settings.pipeline();
    let both = replay::run_through(
        &capture(two_receivers(chunks.clone(), f64::INFINITY)),
        &mut pipeline,
        10.0,
    );
    assert_eq!(alone.estimates, both.estimates);
    let sel = &pipeline.gnss_sources;
    assert_eq!(sel.selected().unwrap().as_str(), "GN");
    let [gn, gp] = sel.sources() else {
        panic!("{:?}", sel.sources())
    };
    assert_eq!((gn.ignored, gp.used), (0, 0));
    assert!(gp.ignored > 200, "{gp:?}");
    // The first stops at 60 s: the second takes over, once.
    let mut pipeline = settings.pipeline();
    replay::run_through(&capture(two_receivers(chunks, 60.0)), &mut pipeline, 10.0);
    assert_eq!(pipeline.gnss_sources.selected().unwrap().as_str(), "GP");
    assert_eq!(pipeline.gnss_sources.switches(), 1);
}

/// `chunks` without the compass, and a `$GNHDT` in each GNSS epoch from a baseline
/// `BASELINE_DEG` clockwise from the bow (the compass's last true heading, less that).
fn dual_antenna(chunks: Vec<Chunk>) -> Vec<Chunk> {
    const BASELINE_DEG: f64 = 90.0;
    let mut last_true = None;
    let mut out = Vec::with_capacity(chunks.len());
    for mut c in chunks {
        match c.port {
            Port::Compass => {
                let line = std::str::from_utf8(&c.bytes).unwrap().trim_end();
                let s = decode_sentence(line).unwrap();
                last_true = Some(true_heading_deg(&s, &CompassCorrection::default()));
            }
            Port::Gnss => {
                if let Some(t) = last_true {
                    let hdt = encode_hdt("GN", (t - BASELINE_DEG).rem_euclid(360.0));
                    c.bytes.extend_from_slice(hdt.as_bytes());
                }
                out.push(c);
            }
            Port::Imu => out.push(c),
        }
    }
    out
}

#[test]
fn a_dual_antenna_heading_on_the_gnss_stream_is_used_once_its_baseline_is_configured() {
    let s = SimConfig {
        gnss_rate_hz: 5.0,
        ..sim()
    };
    let (chunks, truth) = simulate(s.clone());
    let yaw_rms = |settings: &ReplaySettings| {
        let mut pipeline = settings.pipeline();
        let run = replay::run_through(&capture(dual_antenna(chunks.clone())), &mut pipeline, 10.0);
        (
            replay::accuracy(&run.estimates, &truth).att_rms_deg[2],
            pipeline,
        )
    };
    let mut settings = ReplaySettings::for_simulation(&s);
    let compass = replay::run(&capture(chunks.clone()), settings.pipeline(), 10.0);
    let compass_yaw = replay::accuracy(&compass.estimates, &truth).att_rms_deg[2];
    // Not configured: counted by the GNSS reader, not used.
    let (_, p) = yaw_rms(&settings);
    assert!(
        p.heading_sources.sources().is_empty(),
        "{:?}",
        p.heading_sources.sources()
    );
    assert!(p.gnss.stats().reports > 1000);
    // Configured: the heading source, as good as the compass it stands in for.
    settings.gnss_heading_offset_deg = Some(90.0);
    let (yaw, p) = yaw_rms(&settings);
    assert_eq!(p.heading_sources.selected().unwrap().as_str(), "GNHDT");
    assert!(
        yaw < compass_yaw + 0.1,
        "dual antenna {yaw} compass {compass_yaw}"
    );
    println!(
        "yaw RMS 60-120 s: dual-antenna HDT on the GNSS stream {yaw:.3} deg, the compass {compass_yaw:.3} deg"
    );
}

/// `chunks` without the compass, and in each GNSS epoch a dual-antenna `$GNHDT` of the true
/// heading `latency_s` before the line, with white noise of `std_deg`, from a baseline across
/// the boat (90° clockwise from the bow).
fn true_dual_antenna(
    chunks: Vec<Chunk>,
    truth: &[attituded::stream::TruthRow],
    std_deg: f64,
    latency_s: f64,
) -> Vec<Chunk> {
    let mut rng = attituded::tools::sim::rng::Rng::new(7);
    let mut out = Vec::with_capacity(chunks.len());
    for mut c in chunks {
        match c.port {
            Port::Compass => {}
            Port::Gnss => {
                let at = c.t_s - latency_s;
                // The true heading at `at`, between the two rows about it.
                let i = truth
                    .partition_point(|t| t.t_s < at)
                    .clamp(1, truth.len() - 1);
                let (a, b) = (&truth[i - 1], &truth[i]);
                let w = ((at - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
                let step = (b.yaw_deg - a.yaw_deg + 180.0).rem_euclid(360.0) - 180.0;
                let deg = a.yaw_deg + w * step - 90.0 + std_deg * rng.normal();
                c.bytes
                    .extend_from_slice(encode_hdt("GN", deg.rem_euclid(360.0)).as_bytes());
                out.push(c);
            }
            Port::Imu => out.push(c),
        }
    }
    out
}

#[test]
fn a_dual_antenna_heading_is_weighed_by_its_own_sigma_and_latency() {
    for seed in [21, 6] {
        let s = SimConfig {
            gnss_rate_hz: 5.0,
            seed,
            ..sim()
        };
        let (chunks, truth) = simulate(s.clone());
        let mut settings = ReplaySettings::for_simulation(&s);
        // A receiver of 0.1 deg that sends its heading 0.3 s late.
        let bytes = capture(true_dual_antenna(chunks.clone(), &truth, 0.1, 0.3));
        for filter in [FilterKind::Report, FilterKind::Ins] {
            settings.estimator.filter = filter;
            settings.gnss_heading_offset_deg = None;
            let compass = replay::run(&capture(chunks.clone()), settings.pipeline(), 10.0);
            let compass = replay::accuracy(&compass.estimates, &truth).att_rms_deg;
            settings.gnss_heading_offset_deg = Some(90.0);
            settings.gnss_heading_std_deg = 0.1;
            settings.gnss_heading_latency_s = 0.3;
            let run = replay::run(&bytes, settings.pipeline(), 10.0);
            let rms = replay::accuracy(&run.estimates, &truth).att_rms_deg;
            // Within 3σ, from the minute on.
            let (mut inside, mut all) = (0, 0);
            let mut ti = 0;
            for e in run.estimates.iter().filter(|e| e.imu_time_s >= 60.0) {
                while ti + 1 < truth.len() && truth[ti + 1].t_s <= e.imu_time_s + 1e-6 {
                    ti += 1;
                }
                let err = (e.yaw_deg - truth[ti].yaw_deg + 180.0).rem_euclid(360.0) - 180.0;
                all += 1;
                inside += usize::from(err.abs() <= 3.0 * e.std_deg[2]);
            }
            let within = inside as f64 / all as f64;
            println!(
                "seed {seed} {filter:?}: RMS 60-120 s, roll/pitch/yaw, a 0.1 deg dual antenna \
                 0.3 s late, its sigma and latency configured: {rms:.3?} deg (yaw within 3 \
                 sigma {:.1} %); the compass: {compass:.3?}",
                100.0 * within
            );
            assert!(rms[2] < 0.04, "seed {seed} {filter:?}: yaw RMS {}", rms[2]);
            assert!(
                within >= 0.95,
                "seed {seed} {filter:?}: within 3 sigma {within}"
            );
            // The precise heading leaves the roll and pitch as they were.
            for axis in 0..2 {
                assert!(
                    rms[axis] < compass[axis] + 0.01,
                    "seed {seed} {filter:?}: axis {axis} {} against {}",
                    rms[axis],
                    compass[axis]
                );
            }
        }
    }
}
