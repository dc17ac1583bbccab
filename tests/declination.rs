//! The declination of a magnetic compass (HDM, 7.3° W on the simulated site), from nothing
//! configured: the GNSS receiver's stated variation, else the World Magnetic Model 2025 at its
//! position, else none, which the status and the log say. Offline against the truth, and
//! through the daemon.

use std::time::Duration;

use attituded::contract::Topic;
use attituded::estimator::declination::DeclinationSource;
use attituded::protocol::compass::DeclinationUse;
use attituded::protocol::sentence::encode;
use attituded::replay::{self, accuracy};
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::stream::{Chunk, Port};
use attituded::tools::sim::{CompassSentence, SimConfig, SimEvent};

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};

const VARIATION_DEG: f64 = -7.3;

fn sim(gnss_rate_hz: f64) -> SimConfig {
    SimConfig {
        duration_s: 150.0,
        seed: 8,
        compass_sentence: CompassSentence::Hdm,
        compass_variation_deg: VARIATION_DEG,
        gnss_rate_hz,
        ..SimConfig::default()
    }
}

/// The trial's settings with nothing said of the declination.
fn untold(sim: &SimConfig) -> ReplaySettings {
    ReplaySettings {
        compass_declination_deg: None,
        ..ReplaySettings::for_simulation(sim)
    }
}

/// `chunks` with the receiver's RMC variation left empty (a receiver that states none).
fn without_stated_variation(chunks: Vec<Chunk>) -> Vec<Chunk> {
    chunks
        .into_iter()
        .map(|mut c| {
            if c.port == Port::Gnss {
                let text = String::from_utf8(c.bytes).unwrap();
                let mut out = String::new();
                for line in text.split_inclusive('\n') {
                    let body = line.trim_end();
                    if body.contains("RMC,") {
                        let fields: Vec<&str> = body[1..body.len() - 3].split(',').collect();
                        let mut f: Vec<String> = fields.iter().map(|s| s.to_string()).collect();
                        f[10].clear();
                        f[11].clear();
                        out.push_str(&encode(&f.join(",")));
                    } else {
                        out.push_str(line);
                    }
                }
                c.bytes = out.into_bytes();
            }
            c
        })
        .collect()
}

fn yaw_rms(
    sim: &SimConfig,
    chunks: Vec<Chunk>,
    settings: &ReplaySettings,
) -> (f64, attituded::pipeline::Pipeline) {
    let (_, truth) = simulate(sim.clone());
    let mut pipeline = settings.pipeline();
    let run = replay::run_through(
        &Capture::from_events(chunks.into_iter().map(SimEvent::Chunk)),
        &mut pipeline,
        10.0,
    );
    (accuracy(&run.estimates, &truth).att_rms_deg[2], pipeline)
}

#[test]
fn a_magnetic_compass_is_declined_by_the_receiver_then_the_model_and_never_silently_not() {
    // The receiver states the variation: the yaw is as good as with it configured.
    let s = sim(5.0);
    let (chunks, _) = simulate(s.clone());
    let (configured, _) = yaw_rms(&s, chunks.clone(), &ReplaySettings::for_simulation(&s));
    let (stated, p) = yaw_rms(&s, chunks.clone(), &untold(&s));
    assert_eq!(
        p.declination.current(),
        (Some(VARIATION_DEG), DeclinationSource::Gnss)
    );
    assert_eq!(p.last_declination_use, Some(DeclinationUse::Given));
    assert!(
        stated < configured + 0.2,
        "stated {stated} configured {configured}"
    );
    assert!(stated < 1.5, "{stated}");

    // It states none: the model at its position (the site's real declination, which this
    // trial's 7.3° W approximates).
    let (modelled, p) = yaw_rms(&s, without_stated_variation(chunks), &untold(&s));
    let (d, source) = p.declination.current();
    assert_eq!(source, DeclinationSource::Wmm2025);
    assert!((-9.0..-6.0).contains(&d.unwrap()), "{d:?}");
    assert!(
        modelled < stated + (d.unwrap() - VARIATION_DEG).abs() + 0.2,
        "{modelled} {stated}"
    );

    // No receiver, nothing configured: magnetic taken as true, and said.
    let s = sim(0.0);
    let (chunks, _) = simulate(s.clone());
    let (bare, p) = yaw_rms(&s, chunks, &untold(&s));
    assert_eq!(p.declination.current(), (None, DeclinationSource::None));
    assert_eq!(p.last_declination_use, Some(DeclinationUse::Missing));
    assert!(bare > 5.0, "{bare}: the missing 7.3 deg");
    println!(
        "yaw RMS 60-150 s, deg: configured {configured:.2}, stated by the receiver {stated:.2}, \
         WMM2025 ({:.2} deg) {modelled:.2}, none {bare:.2}",
        d.unwrap()
    );
}

#[test]
fn the_daemon_says_which_declination_it_uses_and_warns_once_without_one() {
    for gnss in [false, true] {
        let sensors = Sensors::new();
        let port = free_port();
        let mut cfg = config_for(&sensors, port);
        cfg.compass.declination_deg = None;
        if gnss {
            cfg = crate::fixture::with_gnss(cfg);
        }
        let mut daemon = Daemon::start(&cfg, sensors.dir.path());
        let sub = Subscriber::new(port, &keys().all());
        sub.wait_ports_open();
        let (chunks, _) = simulate(SimConfig {
            duration_s: 40.0,
            ..sim(if gnss { 5.0 } else { 0.0 })
        });
        feed_in_background(
            chunks,
            sensors.imu.as_ref().unwrap(),
            &sensors.compass,
            &sensors.gnss,
            4.0,
        )
        .join()
        .unwrap();
        sub.wait_for_imu_time(Topic::Status, 35.0, Duration::from_secs(10));
        let st = sub.of(Topic::Status).last().unwrap().json.clone();
        let reasons = st["health_reasons"].to_string();
        let (exit, _) = daemon.terminate();
        assert!(exit.success(), "{}", daemon.stderr());
        let log = daemon.stderr();
        if gnss {
            assert_eq!(st["compass"]["declination_source"], "gnss", "{st}");
            assert_eq!(st["compass"]["declination_deg"], VARIATION_DEG, "{st}");
            assert!(!reasons.contains("compass_no_declination"), "{st}");
            assert!(log.contains("declination of -7.30 deg (gnss)"), "{log}");
        } else {
            assert_eq!(st["compass"]["declination_source"], "none", "{st}");
            assert!(st["compass"]["declination_deg"].is_null(), "{st}");
            assert!(reasons.contains("compass_no_declination"), "{st}");
            assert_eq!(st["health"], "degraded", "{st}");
            assert_eq!(log.matches("compass_no_declination").count(), 1, "{log}");
        }
    }
}
