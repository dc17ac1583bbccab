//! The secure telemetry link (config/zenoh): the committed shore-router.json5 run as an
//! in-process zenoh router on a loopback TLS port, the built daemon connected to it with the
//! committed vehicle-link.json5 (paths replaced), and shore and vehicle sessions with their
//! client certificates (mutual TLS). Proves that sessions without the right certificates are
//! refused, that the shore reads the vehicle's keys (subscribe, query, liveliness) with attitude
//! downsampled, and that the ACL refuses a shore put or delete into the vehicle's prefix while a vehicle put
//! on the same key passes.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use attituded::tools::sim::SimConfig;
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::fixture::{
    Daemon, Got, Recorder, Sensors, Subscriber, config_for, feed_in_background, free_port, simulate,
};

use crate::fixture::keys;
use attituded::contract::Topic;
const ROUTER_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/shore-router.json5"
);
const VEHICLE_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/zenoh/vehicle-link.json5"
);
/// The attitude limit of the committed vehicle file (what crosses the link), and the router's
/// ceiling (what leaves it, whatever a vehicle sends).
const LIMIT_HZ: f64 = 2.0;
const ROUTER_CEILING_HZ: f64 = 4.0;

pub(crate) struct Certs {
    pub(crate) ca: PathBuf,
    pub(crate) server: Id,
    pub(crate) umv1: Id,
    pub(crate) shore: Id,
    /// CN "shore" but signed by another CA.
    rogue: Id,
}

/// A certificate and its private key.
pub(crate) struct Id {
    pub(crate) cert: PathBuf,
    pub(crate) key: PathBuf,
}

/// The link's CA, the router's certificate for 127.0.0.1 and the clients' certificates (what
/// make-certs.sh makes with openssl), and a stranger's certificate from another CA.
pub(crate) fn make_certs(dir: &Path) -> Certs {
    use rcgen::{
        BasicConstraints, Certificate, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa,
        KeyPair, KeyUsagePurpose,
    };
    let new_ca = |cn: &str| {
        let key = KeyPair::generate().unwrap();
        let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
        p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        p.distinguished_name.push(DnType::CommonName, cn);
        p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        (p.self_signed(&key).unwrap(), key)
    };
    let issue =
        |name: &str, cn: &str, san: Vec<String>, server: bool, ca: &(Certificate, KeyPair)| {
            let key = KeyPair::generate().unwrap();
            let mut p = CertificateParams::new(san).unwrap();
            p.distinguished_name.push(DnType::CommonName, cn);
            p.extended_key_usages = vec![if server {
                ExtendedKeyUsagePurpose::ServerAuth
            } else {
                ExtendedKeyUsagePurpose::ClientAuth
            }];
            let cert = p.signed_by(&key, &ca.0, &ca.1).unwrap();
            let id = Id {
                cert: dir.join(format!("{name}.pem")),
                key: dir.join(format!("{name}.key")),
            };
            std::fs::write(&id.cert, cert.pem()).unwrap();
            std::fs::write(&id.key, key.serialize_pem()).unwrap();
            id
        };
    let ca = new_ca("attituded link test CA");
    let other = new_ca("someone else's CA");
    let c = Certs {
        ca: dir.join("ca.pem"),
        server: issue(
            "server",
            "shore-router",
            vec!["127.0.0.1".into()],
            true,
            &ca,
        ),
        umv1: issue("umv1", "umv1", vec![], false, &ca),
        shore: issue("shore", "shore", vec![], false, &ca),
        rogue: issue("rogue", "shore", vec![], false, &other),
    };
    std::fs::write(&c.ca, ca.0.pem()).unwrap();
    c
}

pub(crate) fn set(c: &mut zenoh::Config, key: &str, v: serde_json::Value) {
    c.insert_json5(key, &v.to_string())
        .unwrap_or_else(|e| panic!("{key} = {v}: {e}"));
}

/// The committed router file with only the listening port and the file paths replaced.
pub(crate) fn router_config(certs: &Certs, port: u16) -> zenoh::Config {
    let mut c = zenoh::Config::from_file(ROUTER_FILE).unwrap();
    let endpoint = format!("tls/127.0.0.1:{port}");
    set(&mut c, "listen/endpoints", serde_json::json!([endpoint]));
    let tls = "transport/link/tls";
    set(
        &mut c,
        &format!("{tls}/listen_certificate"),
        serde_json::json!(certs.server.cert),
    );
    set(
        &mut c,
        &format!("{tls}/listen_private_key"),
        serde_json::json!(certs.server.key),
    );
    set(
        &mut c,
        &format!("{tls}/root_ca_certificate"),
        serde_json::json!(certs.ca),
    );
    c
}

/// A client of the router over TLS: `ca` None trusts only the system roots, `id` None presents
/// no client certificate.
pub(crate) fn client_config(ca: Option<&Path>, port: u16, id: Option<&Id>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", serde_json::json!("client"));
    set(
        &mut c,
        "connect/endpoints",
        serde_json::json!([format!("tls/127.0.0.1:{port}")]),
    );
    set(&mut c, "connect/timeout_ms", serde_json::json!(3000));
    set(&mut c, "listen/endpoints", serde_json::json!([]));
    set(
        &mut c,
        "scouting/multicast/enabled",
        serde_json::json!(false),
    );
    let tls = "transport/link/tls";
    if let Some(ca) = ca {
        set(
            &mut c,
            &format!("{tls}/root_ca_certificate"),
            serde_json::json!(ca),
        );
    }
    if let Some(id) = id {
        set(
            &mut c,
            &format!("{tls}/enable_mtls"),
            serde_json::json!(true),
        );
        set(
            &mut c,
            &format!("{tls}/connect_certificate"),
            serde_json::json!(id.cert),
        );
        set(
            &mut c,
            &format!("{tls}/connect_private_key"),
            serde_json::json!(id.key),
        );
    }
    c
}

/// The committed zenoh file `file` with each placeholder path (once in it, quoted) replaced,
/// written as `dir/name` and checked to load.
pub(crate) fn with_paths(file: &str, paths: &[(&str, &Path)], dir: &Path, name: &str) -> PathBuf {
    let mut text = std::fs::read_to_string(file).unwrap();
    for (placeholder, path) in paths {
        let quoted = format!("\"{placeholder}\"");
        assert_eq!(text.matches(&quoted).count(), 1, "{placeholder}");
        text = text.replace(&quoted, &serde_json::json!(path).to_string());
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    zenoh::Config::from_file(&path).unwrap();
    path
}

/// The committed vehicle file with its paths replaced, written into `dir`.
pub(crate) fn vehicle_file(dir: &Path, certs: &Certs) -> PathBuf {
    with_paths(
        VEHICLE_FILE,
        &[
            ("/etc/attituded/zenoh/ca.pem", &certs.ca),
            ("/etc/attituded/zenoh/umv1.pem", &certs.umv1.cert),
            ("/etc/attituded/zenoh/umv1.key", &certs.umv1.key),
        ],
        dir,
        "vehicle-link.json5",
    )
}

/// Attitude samples that arrived in [from, to), per second of wall time.
fn wall_rate(msgs: &[Got], from: Instant, to: Instant) -> (usize, f64) {
    let n = msgs
        .iter()
        .filter(|m| m.is(Topic::Attitude) && m.at >= from && m.at < to)
        .count();
    (n, n as f64 / (to - from).as_secs_f64())
}

fn open_fails(what: &str, c: zenoh::Config) {
    let t0 = Instant::now();
    let r = zenoh::open(c).wait();
    assert!(r.is_err(), "{what}: the session opened");
    assert!(
        t0.elapsed() < Duration::from_secs(15),
        "{what}: took {:?}",
        t0.elapsed()
    );
}

#[test]
fn tls_link_refuses_strangers_and_shore_writes_and_downsamples_attitude() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let certs = make_certs(dir);
    let nonce = format!(
        "{:x}{:x}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    );

    // The shore router, in process, from the committed file.
    let port = free_port();
    let router = zenoh::open(router_config(&certs, port)).wait().unwrap();
    // The router's own subscriber sees what arrives over the link (before its egress rules).
    let at_router = Recorder::new(&router, &keys().all());

    // 3. Sessions without a certificate of the link's CA, or not trusting it, are refused.
    let ca = Some(certs.ca.as_path());
    open_fails("no client certificate", client_config(ca, port, None));
    open_fails(
        "CN shore from another CA",
        client_config(ca, port, Some(&certs.rogue)),
    );
    open_fails(
        "router's CA not trusted",
        client_config(None, port, Some(&certs.shore)),
    );

    let shore = zenoh::open(client_config(ca, port, Some(&certs.shore)))
        .wait()
        .unwrap();
    let at_shore = Recorder::new(&shore, &keys().all());
    let vehicle = zenoh::open(client_config(ca, port, Some(&certs.umv1)))
        .wait()
        .unwrap();
    let at_vehicle = Recorder::new(&vehicle, &keys().all());

    // The daemon: a peer listening on loopback TCP for the boat's own consumers, connected to the
    // router over TLS with the committed vehicle file.
    let sensors = Sensors::new();
    let local_port = free_port();
    let mut cfg = config_for(&sensors, local_port);
    cfg.zenoh.connect = vec![format!("tls/127.0.0.1:{port}")];
    cfg.zenoh.config_file = Some(vehicle_file(dir, &certs));
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    let on_boat = Subscriber::new(local_port, &keys().all());

    // Feed as soon as both ports are open (an IMU silent for 1 s is reopened).
    on_boat.wait_ports_open();
    // 1. 20 s of IMU time at 2x real time: 100 Hz on the boat, <= 2 Hz over the link.
    let (chunks, _) = simulate(SimConfig {
        seed: 21,
        duration_s: 20.0,
        ..SimConfig::default()
    });
    let t_start = Instant::now();
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        2.0,
    )
    .join()
    .unwrap();
    let t_end = Instant::now();
    on_boat.wait_for(
        Duration::from_secs(10),
        "attitude at 19.9 s on the boat",
        |m| {
            m.iter().any(|m| {
                m.is(Topic::Attitude) && m.json["imu_time_s"].as_f64().unwrap_or(0.0) >= 19.9
            })
        },
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        // Status crosses the link once every 5 s (the vehicle file's rule).
        at_shore.of(Topic::Status).len() >= 2,
        "status at the shore: {}",
        at_shore.of(Topic::Status).len()
    );

    let boat_att: Vec<f64> = on_boat
        .of(Topic::Attitude)
        .iter()
        .map(|m| m.json["imu_time_s"].as_f64().unwrap())
        .collect();
    let boat_hz = boat_att.iter().filter(|t| (2.0..18.0).contains(*t)).count() as f64 / 16.0;
    // From the first attitude at the shore (the daemon connects to the router in background).
    let first = at_shore
        .of(Topic::Attitude)
        .first()
        .map(|m| m.at)
        .expect("no attitude at the shore");
    let from = first.max(t_start + Duration::from_secs(1));
    let (n_router, router_hz) = wall_rate(&at_router.of(Topic::Attitude), from, t_end);
    let (n_shore, shore_hz) = wall_rate(&at_shore.of(Topic::Attitude), from, t_end);
    let shore_imu_s: Vec<f64> = at_shore
        .of(Topic::Attitude)
        .iter()
        .filter_map(|m| serde_json::from_str::<serde_json::Value>(&m.text).ok())
        .filter_map(|v| v["imu_time_s"].as_f64())
        .collect();
    let telemetry = at_shore.of(Topic::Telemetry);
    eprintln!(
        "link: boat {boat_hz:.1} Hz per IMU s ({} msgs); over {:.1} s wall: router got {n_router} \
         ({router_hz:.2} Hz), shore got {n_shore} ({shore_hz:.2} Hz), {} attitude, {} telemetry in all",
        boat_att.len(),
        (t_end - from).as_secs_f64(),
        shore_imu_s.len(),
        telemetry.len()
    );
    assert!(boat_hz > 95.0, "boat sees {boat_hz} Hz per IMU second");
    // The vehicle's own rule (what crosses the 3G link) and the router's (what reaches the shore).
    let margin = 0.5;
    assert!(router_hz <= LIMIT_HZ + margin, "router got {router_hz} Hz");
    assert!(shore_hz <= LIMIT_HZ + margin, "shore got {shore_hz} Hz");
    assert!(
        shore_hz >= 0.5,
        "shore got {shore_hz} Hz: the link carries no attitude"
    );
    assert!(
        shore_imu_s.windows(2).all(|w| w[1] > w[0]),
        "attitude out of order at the shore"
    );
    // Telemetry (1 Hz of IMU time) is not downsampled: all ~20 of the trial arrive.
    let t_times: Vec<f64> = telemetry
        .iter()
        .filter_map(|m| serde_json::from_str::<serde_json::Value>(&m.text).ok())
        .filter_map(|v| v["t"].as_f64())
        .filter(|t| (1.0..19.0).contains(t))
        .collect();
    assert!(
        t_times.len() >= 17,
        "{} telemetry in 1..19 s",
        t_times.len()
    );

    // The shore may query the vehicle's queryable and see its liveliness token.
    let replies: Vec<String> = shore
        .get(keys().all())
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap()
        .iter()
        .filter_map(|r| r.result().ok().map(|s| s.key_expr().as_str().to_string()))
        .collect();
    for k in ["attitude", "gyro_bias", "status", "telemetry"] {
        assert!(
            replies.contains(&format!("{}/{k}", keys().prefix())),
            "{k} missing from the shore's query: {replies:?}"
        );
    }
    let alive = shore
        .liveliness()
        .get(keys().alive())
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap()
        .iter()
        .filter(|r| r.result().is_ok())
        .count();
    assert_eq!(
        alive, 1,
        "the shore does not see the daemon's liveliness token"
    );

    // 2. The ACL. The daemon is quiet now (no IMU data), so nothing on the attitude key is
    // within a downsampling period of the probes: only the ACL can stop them.
    let inject = format!("{{\"probe\":\"shore-inject-{nonce}\"}}");
    let control = format!("{{\"probe\":\"vehicle-control-{nonce}\"}}");
    for key in [
        keys().topic(Topic::Attitude),
        format!("{}/cmd", keys().prefix()),
    ] {
        shore.put(key.clone(), inject.clone()).wait().unwrap();
        shore.delete(key).wait().unwrap();
    }
    std::thread::sleep(Duration::from_millis(1500));
    let writer = zenoh::open(client_config(ca, port, Some(&certs.umv1)))
        .wait()
        .unwrap();
    writer
        .put(keys().topic(Topic::Attitude), control.clone())
        .wait()
        .unwrap();
    at_vehicle.wait_for(
        Duration::from_secs(5),
        "the vehicle's own put on the attitude key at a vehicle session",
        |m| m.iter().any(|m| m.text == control),
    );
    at_shore.wait_for(
        Duration::from_secs(5),
        "the vehicle's put at the shore",
        |m| m.iter().any(|m| m.text == control),
    );
    std::thread::sleep(Duration::from_millis(500));
    for (who, rec) in [("vehicle session", &at_vehicle), ("router", &at_router)] {
        let got = rec.got.lock().unwrap();
        assert!(
            !got.iter().any(|m| m.text.contains("shore-inject")),
            "the shore's put reached the {who}"
        );
        assert!(
            !got.iter().any(|m| m.kind == SampleKind::Delete),
            "the shore's delete reached the {who}"
        );
    }

    // The router's own rule, whatever a vehicle sends: a vehicle session without downsampling
    // puts 100 attitude samples at 50 Hz; the shore gets about 4 Hz of them.
    let t0 = Instant::now();
    for i in 0..100 {
        writer
            .put(
                keys().topic(Topic::Attitude),
                format!("{{\"probe\":\"burst-{nonce}\",\"i\":{i}}}"),
            )
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let burst_s = t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(500));
    let burst = |rec: &Recorder| {
        rec.got
            .lock()
            .unwrap()
            .iter()
            .filter(|m| m.text.contains("burst-"))
            .count()
    };
    let (b_router, b_shore) = (burst(&at_router), burst(&at_shore));
    eprintln!("link: burst of 100 in {burst_s:.1} s: router got {b_router}, shore got {b_shore}");
    assert!(b_router >= 95, "router got {b_router} of 100");
    assert!(
        b_shore as f64 <= ROUTER_CEILING_HZ * burst_s + 2.0 && b_shore >= 2,
        "shore got {b_shore} of the burst in {burst_s:.1} s"
    );

    let (st, _) = daemon.terminate();
    assert!(st.success(), "daemon exit {st:?}");
    drop((writer, vehicle, shore));
    router.close().wait().unwrap();
}
