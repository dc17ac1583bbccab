//! The byte-stream outputs against real clients: NMEA 0183 over UDP (turned on by
//! `run --nmea-udp`) read by Signal K's own NMEA parser (`@signalk/nmea0183-signalk`), by
//! `pynmea2` and by the `nmea` crate; TSS1 from the daemon's TCP server; Signal K deltas into
//! a real `signalk-server`, read back from its REST API. Every value is checked against the
//! daemon's own JSON attitude, in each format's units and signs.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, UdpSocket};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use attituded::contract::Topic;
use attituded::tools::sim::SimConfig;
use serde_json::Value;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};
use crate::real_clients;

/// Runs a client script (`real_clients::python()` or `node()`) with `input` on stdin; its
/// JSON lines.
pub fn run_client(mut program: Command, script: &str, input: &str) -> Vec<Value> {
    let mut child = program
        .arg(real_clients::dir().join(script))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{script}: {e}"));
    let mut stdin = child.stdin.take().unwrap();
    let text = input.to_string();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{script}: {e}: {l}")))
        .collect()
}

/// Collects what arrives on `socket` (datagrams) until `stop`.
fn collect_udp(socket: UdpSocket, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<String>> {
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    std::thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = [0u8; 2048];
        while !stop.load(Ordering::Relaxed) {
            if let Ok(n) = socket.recv(&mut buf) {
                got.push(String::from_utf8_lossy(&buf[..n]).into_owned());
            }
        }
        got
    })
}

/// The JSON attitude messages: (roll, pitch, yaw, heading rate deg/s, status).
struct Att {
    roll: f64,
    pitch: f64,
    yaw: f64,
    heading_rate_dps: f64,
    status: String,
}

fn attitudes(sub: &Subscriber) -> Vec<Att> {
    sub.of(Topic::Attitude)
        .iter()
        .map(|m| {
            let j = &m.json;
            let f = |k: &str| j[k].as_f64().unwrap();
            let rate = |i: usize| j["rate_dps"][i].as_f64().unwrap();
            let (roll, pitch) = (f("roll_deg").to_radians(), f("pitch_deg").to_radians());
            // The Euler heading rate, written out here independently of the daemon's.
            let heading_rate_dps = (rate(1) * roll.sin() + rate(2) * roll.cos()) / pitch.cos();
            Att {
                roll: f("roll_deg"),
                pitch: f("pitch_deg"),
                yaw: f("yaw_deg"),
                heading_rate_dps,
                status: j["status"].as_str().unwrap().to_string(),
            }
        })
        .collect()
}

/// Sentence fields between the `$` and the `*`, with the checksum checked.
fn fields(sentence: &str) -> Vec<String> {
    let s = sentence
        .strip_suffix("\r\n")
        .expect("CR LF ends a sentence");
    let (body, sum) = s[1..].split_once('*').expect("a checksum");
    let want = body.bytes().fold(0u8, |a, b| a ^ b);
    assert_eq!(
        u8::from_str_radix(sum, 16).unwrap(),
        want,
        "checksum of {sentence}"
    );
    body.split(',').map(str::to_string).collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

#[test]
fn nmea_over_udp_reads_right_in_signal_ks_parser_pynmea2_and_the_nmea_crate_and_tss1_over_tcp() {
    let sensors = Sensors::new();
    let port = free_port();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let udp = rx.local_addr().unwrap().to_string();
    let tss1_port = free_port();
    let mut cfg = config_for(&sensors, port);
    cfg.outputs.nmea0183.phtro_hz = 10.0;
    cfg.outputs.nmea0183.hdg_hz = 10.0;
    cfg.compass.declination_deg = Some(-3.0);
    cfg.outputs.tss1.tcp_listen = Some(format!("127.0.0.1:{tss1_port}"));
    let path = sensors.dir.path().join("attituded.toml");
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let datagrams = collect_udp(rx, stop.clone());
    let sub = Subscriber::new(port, &keys().all());
    let mut daemon = Daemon::spawn(&path, &["--nmea-udp".as_ref(), udp.as_ref()], &[]);
    sub.wait_ports_open();
    let tss1 = TcpStream::connect(("127.0.0.1", tss1_port)).unwrap();
    tss1.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let tss1_lines: Arc<Mutex<Vec<String>>> = Arc::default();
    let tss1_reader = {
        let (lines, stop) = (tss1_lines.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut r = BufReader::new(tss1);
            let mut line = String::new();
            while !stop.load(Ordering::Relaxed) {
                match r.read_line(&mut line) {
                    Ok(0) => break,
                    Ok(_) if line.ends_with('\n') => {
                        lines.lock().unwrap().push(std::mem::take(&mut line))
                    }
                    _ => {}
                }
            }
        })
    };
    // The daemon takes the client once it looks (every 0.1 s).
    std::thread::sleep(Duration::from_millis(300));
    let (chunks, _) = simulate(SimConfig {
        duration_s: 40.0,
        seed: 3,
        ..SimConfig::default()
    });
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        2.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Status, 39.0, Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let sentences = datagrams.join().unwrap();
    tss1_reader.join().unwrap();
    let status = sub.of(Topic::Status).last().unwrap().json.clone();
    assert!(daemon.running(), "{}", daemon.stderr());
    let att = attitudes(&sub);
    assert!(att.len() > 3000, "{} attitude messages", att.len());

    // Every datagram is one whole sentence with a good checksum, and the kinds come at their
    // rates: 10 Hz each over ~40 s.
    let kinds = ["HEHDT", "HEROT", "HEXDR", "PHTRO", "HEHDG"];
    for s in &sentences {
        let f = fields(s);
        assert!(kinds.contains(&f[0].as_str()), "{s}");
    }
    let count = |k: &str| sentences.iter().filter(|s| s[1..].starts_with(k)).count();
    for k in kinds {
        assert!((300..=410).contains(&count(k)), "{k}: {}", count(k));
    }
    // Before the filter is out of initializing, ROT says V with no rate, the others wait.
    let first_hdt = sentences
        .iter()
        .position(|s| s.starts_with("$HEHDT"))
        .unwrap();
    assert!(
        sentences[..first_hdt]
            .iter()
            .all(|s| s.starts_with("$HEROT,,V*")),
        "{:?}",
        &sentences[..first_hdt]
    );

    // Each HDT starts the group of one estimate: HDT, ROT, XDR, PHTRO, HDG. Every group is an
    // estimate the daemon published, found by all its values at once, and a trusted one. Under
    // load the subscriber may miss a sample (its publisher drops rather than blocks) and the
    // UDP receiver a datagram: a few groups may go unmatched or be cut, never wrong.
    let order = ["HEHDT", "HEROT", "HEXDR", "PHTRO", "HEHDG"];
    let mut groups: Vec<&[String]> = Vec::new();
    let mut cut = 0;
    for (i, s) in sentences.iter().enumerate() {
        if !s.starts_with("$HEHDT") {
            continue;
        }
        let g = &sentences[i..(i + 5).min(sentences.len())];
        if g.len() == 5 && g.iter().zip(order).all(|(s, k)| s[1..].starts_with(k)) {
            groups.push(g);
        } else {
            cut += 1;
        }
    }
    let tol = 0.0051;
    let mut unmatched = 0;
    for g in &groups {
        let (hdt, rot, xdr, phtro, hdg) = (
            fields(&g[0]),
            fields(&g[1]),
            fields(&g[2]),
            fields(&g[3]),
            fields(&g[4]),
        );
        assert_eq!(hdt[2], "T");
        assert_eq!(rot[2], "A", "a trusted estimate: {g:?}");
        assert_eq!(
            (
                xdr[1].as_str(),
                xdr[3].as_str(),
                xdr[4].as_str(),
                xdr[5].as_str(),
                xdr[7].as_str(),
                xdr[8].as_str()
            ),
            ("A", "D", "PTCH", "A", "D", "ROLL")
        );
        let pitch_letter_sign = if phtro[2] == "M" {
            1.0
        } else {
            assert_eq!(phtro[2], "P");
            -1.0
        };
        // Our roll, starboard down positive, is port up: T.
        let roll_letter_sign = if phtro[4] == "T" {
            1.0
        } else {
            assert_eq!(phtro[4], "B");
            -1.0
        };
        let m = att.iter().find(|a| {
            (a.yaw - num(&hdt[1])).abs() < tol
                && (a.pitch - num(&xdr[2])).abs() < tol
                && (a.roll - num(&xdr[6])).abs() < tol
                && (num(&rot[1]) - a.heading_rate_dps * 60.0).abs() < tol
        });
        let Some(m) = m else {
            eprintln!("no published estimate has {g:?}");
            unmatched += 1;
            continue;
        };
        assert!(
            m.status == "converging" || m.status == "converged",
            "{}",
            m.status
        );
        assert!(
            (pitch_letter_sign * num(&phtro[1]) - m.pitch).abs() < tol,
            "{g:?}"
        );
        assert!(
            (roll_letter_sign * num(&phtro[3]) - m.roll).abs() < tol,
            "{g:?}"
        );
        // HDG: magnetic + deviation (0, E) + variation (3 W) is true.
        assert_eq!(
            (
                hdg[2].as_str(),
                hdg[3].as_str(),
                hdg[4].as_str(),
                hdg[5].as_str()
            ),
            ("0.00", "E", "3.00", "W")
        );
        let true_from_hdg = (num(&hdg[1]) - 3.0).rem_euclid(360.0);
        let d = (true_from_hdg - m.yaw + 540.0).rem_euclid(360.0) - 180.0;
        assert!(d.abs() < tol, "{g:?} vs yaw {}", m.yaw);
    }
    assert!(groups.len() > 300, "{} groups", groups.len());
    assert!(
        (unmatched + cut) * 20 <= groups.len(),
        "{unmatched} groups unmatched and {cut} cut of {}",
        groups.len()
    );

    // The nmea crate reads HDT.
    for s in sentences.iter().filter(|s| s.starts_with("$HEHDT")) {
        match nmea::parse_str(s.trim_end()) {
            Ok(nmea::ParseResult::HDT(h)) => {
                let f = fields(s);
                assert!(
                    (f64::from(h.heading.unwrap()) - num(&f[1])).abs() < 1e-3,
                    "{s}"
                );
            }
            other => panic!("{s}: {other:?}"),
        }
    }

    // pynmea2, checksums checked, reads XDR and $PHTRO into the same fields and signs.
    let input: String = sentences
        .iter()
        .map(|s| s.trim_end().to_string() + "\n")
        .collect();
    let parsed = run_client(real_clients::python(), "nmea_pynmea2.py", &input);
    assert_eq!(parsed.len(), sentences.len());
    for (p, s) in parsed.iter().zip(&sentences) {
        assert!(p.get("error").is_none(), "{p}");
        let f = fields(s);
        let data: Vec<&str> = p["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        if f[0] == "PHTRO" {
            // pynmea2 reads a proprietary sentence as P + a 3-letter maker + its data.
            assert_eq!(p["manufacturer"], "HTR", "{p}");
            assert_eq!(
                data[1..],
                f[1..].iter().map(String::as_str).collect::<Vec<_>>()[..],
                "{p}"
            );
        } else {
            assert_eq!(p["talker"], "HE", "{p}");
            assert_eq!(p["type"], &f[0][2..], "{p}");
            assert_eq!(
                data,
                f[1..].iter().map(String::as_str).collect::<Vec<_>>(),
                "{p}"
            );
        }
    }

    // Signal K's own NMEA 0183 parser: headingTrue from HDT, rateOfTurn from ROT, in rad and
    // rad/s, positive to starboard.
    let input: String = sentences
        .iter()
        .filter(|s| s.starts_with("$HEHDT") || s.starts_with("$HEROT"))
        .map(|s| s.trim_end().to_string() + "\n")
        .collect();
    let deltas = run_client(real_clients::node(), "nmea0183_signalk.js", &input);
    let mut seen = (0, 0, 0);
    for d in &deltas {
        assert!(d.get("error").is_none(), "{d}");
        let line = d["line"].as_str().unwrap();
        let f = fields(&(line.to_string() + "\r\n"));
        if f[0] == "HEROT" && f[2] == "V" {
            // Not valid: the parser gives nothing, as a plotter should show nothing.
            assert!(d["delta"].is_null(), "{d}");
            seen.2 += 1;
            continue;
        }
        let values = d["delta"]["updates"][0]["values"]
            .as_array()
            .unwrap_or_else(|| panic!("{d}"));
        let value = |path: &str| {
            values
                .iter()
                .find(|v| v["path"] == path)
                .map(|v| v["value"].as_f64().unwrap())
        };
        if f[0] == "HEHDT" {
            let v = value("navigation.headingTrue").unwrap_or_else(|| panic!("{d}"));
            assert!((v - num(&f[1]).to_radians()).abs() < 1e-6, "{d}");
            seen.0 += 1;
        } else {
            let v = value("navigation.rateOfTurn").unwrap_or_else(|| panic!("{d}"));
            assert!((v - (num(&f[1]) / 60.0).to_radians()).abs() < 1e-7, "{d}");
            seen.1 += 1;
        }
    }
    // (The filter leaves initializing within its first published estimate here, so the
    // sentences of an untrusted estimate are checked by the encoder's unit tests.)
    assert!(seen.0 > 300 && seen.1 > 300, "{seen:?}");

    // TSS1 over TCP: 27-character strings at the attitude rate, every one an estimate the
    // daemon published, with TSS1's signs (roll port up positive, pitch bow up positive).
    let lines = tss1_lines.lock().unwrap().clone();
    assert!(lines.len() > 3000, "{} TSS1 strings", lines.len());
    let mut tss1_unmatched = 0;
    for l in &lines {
        assert_eq!(l.len(), 27, "{l:?}");
        assert!(l.starts_with(":000000 ") && l.ends_with("\r\n"), "{l:?}");
        // Heave is on (the default) and settling all through these 30 s: every string says
        // so in lower case, whatever the filter.
        let q = &l[13..14];
        assert_eq!(q, "u", "{l:?}");
        let signed = |s: &str| {
            let v = num(s[1..].trim()) / 100.0;
            if s.starts_with('-') { -v } else { v }
        };
        let heave_cm = &l[8..13];
        assert!(
            [" ", "-"].contains(&&heave_cm[..1])
                && heave_cm[1..].bytes().all(|b| b.is_ascii_digit()),
            "heave field: {l:?}"
        );
        let (roll, pitch) = (signed(&l[14..19]), signed(&l[20..25]));
        let found = att.iter().any(|a| {
            (a.roll - roll).abs() < 0.0051
                && (a.pitch - pitch).abs() < 0.0051
                && a.status != "initializing"
        });
        tss1_unmatched += usize::from(!found);
    }
    assert!(
        tss1_unmatched * 20 <= lines.len(),
        "{tss1_unmatched} of {} TSS1 strings match no published estimate",
        lines.len()
    );

    // The status counts what went where.
    let outs = status["outputs"].as_array().unwrap();
    let by_sink = |sink: &str| {
        outs.iter()
            .find(|o| o["sink"] == sink)
            .unwrap_or_else(|| panic!("{status}"))
    };
    let n = by_sink(&format!("udp {udp}"));
    assert_eq!(n["profile"], "nmea0183");
    assert!(n["frames"].as_u64().unwrap() >= 1500, "{n}");
    assert_eq!(n["dropped"], 0, "{n}");
    let t = by_sink(&format!("tcp 127.0.0.1:{tss1_port}"));
    assert_eq!(
        (
            t["profile"].as_str(),
            t["clients"].as_u64(),
            t["open"].as_bool()
        ),
        (Some("tss1"), Some(1), Some(true)),
        "{t}"
    );
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
}

/// A real `signalk-server` with one Signal K input: UDP on `udp_port`; REST on `http_port`.
pub(crate) struct SignalKServer {
    child: std::process::Child,
    _dir: tempfile::TempDir,
    http_port: u16,
}

impl SignalKServer {
    pub(crate) fn start(http_port: u16, udp_port: u16) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let settings = serde_json::json!({
            "ssl": false,
            "mdns": false,
            "interfaces": {},
            "pipedProviders": [{
                "id": "attituded",
                "enabled": true,
                "pipeElements": [{
                    "type": "providers/simple",
                    "options": {
                        "logging": false,
                        "type": "SignalK",
                        "subOptions": {"type": "udp", "port": udp_port.to_string()}
                    }
                }]
            }]
        });
        std::fs::write(dir.path().join("settings.json"), settings.to_string()).unwrap();
        std::fs::write(dir.path().join("package.json"), "{}").unwrap();
        let mut node = real_clients::node();
        let server = real_clients::dir().join("node_modules/signalk-server/bin/signalk-server");
        let child = node
            .arg(server)
            .arg("-c")
            .arg(dir.path())
            .args(["-s", "settings.json"])
            .env("PORT", http_port.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let s = Self {
            child,
            _dir: dir,
            http_port,
        };
        let t0 = std::time::Instant::now();
        while s.get("/signalk").is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "signalk-server did not answer on port {http_port} within 60 s"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        s
    }

    /// GET `path` on the server's REST API: the JSON, or None (not there yet, not up).
    pub(crate) fn get(&self, path: &str) -> Option<Value> {
        let mut c = TcpStream::connect(("127.0.0.1", self.http_port)).ok()?;
        c.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
        write!(
            c,
            "GET {path} HTTP/1.0\r\nHost: 127.0.0.1\r\nAccept: application/json\r\n\r\n"
        )
        .ok()?;
        let mut text = String::new();
        std::io::Read::read_to_string(&mut c, &mut text).ok()?;
        let (head, body) = text.split_once("\r\n\r\n")?;
        if !head.starts_with("HTTP/1.1 200") && !head.starts_with("HTTP/1.0 200") {
            return None;
        }
        serde_json::from_str(body).ok()
    }
}

impl Drop for SignalKServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn signal_k_deltas_reach_a_real_signalk_server_and_read_back_as_the_estimate() {
    let sensors = Sensors::new();
    let port = free_port();
    let (http_port, udp_port) = (free_port(), free_port());
    let server = SignalKServer::start(http_port, udp_port);
    let mut cfg = config_for(&sensors, port);
    cfg.outputs.signalk.udp = Some(format!("127.0.0.1:{udp_port}"));
    cfg.outputs.signalk.source = "attituded.test".into();
    let sub = Subscriber::new(port, &keys().all());
    let mut daemon = Daemon::start(&cfg, sensors.dir.path());
    sub.wait_ports_open();
    let (chunks, _) = simulate(SimConfig {
        duration_s: 30.0,
        seed: 4,
        ..SimConfig::default()
    });
    feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        2.0,
    )
    .join()
    .unwrap();
    sub.wait_for_imu_time(Topic::Status, 29.0, Duration::from_secs(10));
    // The sensors are quiet now: what the server holds is the daemon's last delta.
    std::thread::sleep(Duration::from_millis(500));
    let base = "/signalk/v1/api/vessels/self/navigation";
    let attitude = server
        .get(&format!("{base}/attitude"))
        .unwrap_or_else(|| panic!("no navigation.attitude on the server\n{}", daemon.stderr()));
    let heading = server.get(&format!("{base}/headingTrue")).unwrap();
    let rot = server.get(&format!("{base}/rateOfTurn")).unwrap();
    for v in [&attitude, &heading, &rot] {
        assert_eq!(v["$source"], "attituded.test", "{v}");
    }
    let stamp = attitude["timestamp"].as_str().unwrap();
    assert_eq!(heading["timestamp"], stamp);
    // The one published estimate with that time stamp and those values, in radians.
    let msgs = sub.of(Topic::Attitude);
    let m = msgs
        .iter()
        .find(|m| {
            attituded::outputs::signalk::iso8601(m.json["time_unix_s"].as_f64().unwrap()) == stamp
                && (m.json["roll_deg"].as_f64().unwrap().to_radians()
                    - attitude["value"]["roll"].as_f64().unwrap())
                .abs()
                    < 1e-9
        })
        .unwrap_or_else(|| panic!("no published estimate at {stamp}: {attitude}"));
    let j = &m.json;
    let rad = |k: &str| j[k].as_f64().unwrap().to_radians();
    let near = |a: &Value, b: f64| (a.as_f64().unwrap() - b).abs() < 1e-9;
    assert!(
        near(&attitude["value"]["pitch"], rad("pitch_deg")),
        "{attitude} vs {j}"
    );
    assert!(
        near(&attitude["value"]["yaw"], rad("yaw_deg")),
        "{attitude} vs {j}"
    );
    assert!(near(&heading["value"], rad("yaw_deg")), "{heading} vs {j}");
    let (r, p) = (rad("roll_deg"), rad("pitch_deg"));
    let rate = |i: usize| j["rate_dps"][i].as_f64().unwrap().to_radians();
    let heading_rate = (rate(1) * r.sin() + rate(2) * r.cos()) / p.cos();
    assert!(
        (rot["value"].as_f64().unwrap() - heading_rate).abs() < 1e-9,
        "{rot} vs {j}"
    );
    assert!(
        j["status"] == "converging" || j["status"] == "converged",
        "{j}"
    );
    let status = sub.of(Topic::Status).last().unwrap().json.clone();
    let out = &status["outputs"][0];
    assert_eq!(out["profile"], "signalk", "{status}");
    // 10 Hz over the trusted part of 30 s.
    assert!(out["frames"].as_u64().unwrap() >= 250, "{out}");
    let (exit, _) = daemon.terminate();
    assert!(exit.success(), "{}", daemon.stderr());
}
