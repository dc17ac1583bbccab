//! The ROS 2 profile against real clients: the built daemon on pty sensors with
//! `[outputs.ros2] enabled`, and `tests/clients/ros2_sub.py` subscribing with eclipse-zenoh,
//! deserialising with rosbags' CDR codec as sensor_msgs/msg/Imu, decoding the attachment with
//! zenoh's own deserializer and listing the @ros2_lv tokens. Compared with the daemon's JSON
//! attitude of the same instants.

use std::io::BufRead;
use std::process::{Child, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use attituded::contract::Topic;
use attituded::outputs::ros2;
use attituded::tools::sim::SimConfig;
use serde_json::Value;

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, keys, simulate,
};

/// Samples the client waits for: 10 Hz from the end of initialisation (a few seconds in) over
/// most of a 120 s trial, which converges in about a minute.
const COUNT: usize = 1000;
const CLIENT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/clients/ros2_sub.py");
/// std_msgs/msg/String's hash in rmw_zenoh's design document (its `chatter` example).
const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

/// The client process, killed on drop; its stdout lines collected.
struct Client {
    child: Child,
    lines: Arc<Mutex<Vec<Value>>>,
}

impl Client {
    fn start(port: u16, key: &str, count: usize) -> Self {
        // eclipse-zenoh and rosbags, from tests/clients/requirements.txt.
        let mut python = crate::real_clients::python();
        let mut child = python
            .arg(CLIENT)
            .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
            .args([
                "--key",
                key,
                "--count",
                &count.to_string(),
                "--timeout",
                "90",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let lines: Arc<Mutex<Vec<Value>>> = Arc::default();
        let sink = lines.clone();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(out).lines() {
                let Ok(l) = l else { break };
                let v = serde_json::from_str(&l).unwrap_or(Value::String(l));
                sink.lock().unwrap().push(v);
            }
        });
        Self { child, lines }
    }

    fn find(&self, field: &str) -> Option<Value> {
        let l = self.lines.lock().unwrap();
        l.iter().find_map(|v| v.get(field).cloned())
    }

    fn wait_for(&self, field: &str, timeout: Duration) -> Value {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(v) = self.find(field) {
                return v;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!(
            "client: no {field:?} line within {timeout:?}; got {:?}",
            self.lines.lock().unwrap()
        );
    }

    fn samples(&self) -> Vec<Value> {
        let l = self.lines.lock().unwrap();
        l.iter().filter_map(|v| v.get("sample").cloned()).collect()
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn fs(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

#[test]
fn a_ros2_subscriber_reads_imu_messages_that_match_the_json_attitude() {
    let sensors = Sensors::new();
    let port = free_port();
    let mut cfg = config_for(&sensors, port);
    cfg.outputs.ros2.enabled = true;
    cfg.outputs.ros2.rate_hz = 10.0;
    let rcfg = cfg.outputs.ros2.clone();
    let daemon = Daemon::start(&cfg, sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();

    // Subscribed on the domain's topic, whatever its type and hash: the key is checked below.
    let client = Client::start(port, "0/imu/data/**", COUNT);
    let hashes = client.wait_for("hashes", Duration::from_secs(30));
    for distro in ["jazzy", "kilted"] {
        assert_eq!(
            hashes[distro]["sensor_msgs/msg/Imu"],
            ros2::TYPE_HASH,
            "{distro}"
        );
        assert_eq!(
            hashes[distro]["std_msgs/msg/String"], STRING_HASH,
            "{distro}"
        );
    }
    let tokens = client.wait_for("tokens", Duration::from_secs(30));
    let zid = sub
        .of(Topic::Status)
        .last()
        .and_then(|m| m.json["zid"].as_str().map(str::to_string))
        .expect("status with the zid");
    let tokens: Vec<&str> = tokens
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert_eq!(
        tokens,
        vec![
            ros2::node_token(&rcfg, &zid).as_str(),
            ros2::publisher_token(&rcfg, &zid).as_str()
        ],
        "node token first (`/0/0/NN/` sorts before `/0/1/MP/`)"
    );
    assert_eq!(
        tokens[0],
        format!("@ros2_lv/0/{zid}/0/0/NN/%/%/attituded"),
        "the design document's form"
    );

    let (chunks, _) = simulate(SimConfig {
        seed: 21,
        duration_s: 120.0,
        ..SimConfig::default()
    });
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        6.0,
    );
    client.wait_for("done", Duration::from_secs(80));
    feeder.join().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    drop(daemon);

    let samples = client.samples();
    assert_eq!(samples.len(), COUNT);
    let json = sub.of(Topic::Attitude);
    let gid = samples[0]["gid"].as_str().unwrap().to_string();
    let want_gid: String = ros2::gid_of(&ros2::publisher_token(&rcfg, &zid))
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(gid, want_gid);
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as f64;
    let mut statuses = std::collections::BTreeMap::<String, usize>::new();
    // (sample index, IMU time) of the samples whose JSON twin arrived.
    let mut matched: Vec<(usize, f64)> = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(s["key"], ros2::key(&rcfg));
        assert_eq!(s["cdr_header"], "00010000", "CDR little-endian");
        assert_eq!(s["attachment_len"], 33);
        assert_eq!(s["gid"], gid.as_str(), "the GID is stable");
        if i > 0 {
            assert_eq!(
                s["seq"].as_i64().unwrap(),
                samples[i - 1]["seq"].as_i64().unwrap() + 1,
                "sequence grows by one"
            );
        }
        let ts = f(&s["source_timestamp_ns"]);
        assert!(
            (ts - now_ns).abs() < 120e9,
            "timestamp {ts} vs now {now_ns}"
        );
        let (sec, ns) = (
            s["stamp"][0].as_i64().unwrap(),
            s["stamp"][1].as_i64().unwrap(),
        );
        assert_eq!(
            sec * 1_000_000_000 + ns,
            s["source_timestamp_ns"].as_i64().unwrap(),
            "the stamp and the source timestamp are the same instant"
        );
        assert_eq!(s["frame_id"], "imu_link");
        let oc = fs(&s["orientation_covariance"]);
        let avc = fs(&s["angular_velocity_covariance"]);
        assert!([1, 2, 3, 5, 6, 7].iter().all(|&k| oc[k] == 0.0), "diagonal");
        assert_eq!(fs(&s["linear_acceleration"]), vec![0.0; 3]);
        assert_eq!(fs(&s["linear_acceleration_covariance"])[0], -1.0);

        // The JSON attitude of the same instant: the frames of one read share the host's time
        // stamp (to a microsecond: serde_json's float parsing is not always correctly rounded,
        // and one unit in the last place is 238 ns here), so of those the one whose attitude
        // the quaternion gives back. The JSON subscriber may have lost it (its publisher drops
        // under congestion at 6× real time): counted below.
        let q = fs(&s["orientation"]);
        let rpy = ros2::rpy_ned_frd_deg([q[0], q[1], q[2], q[3]]);
        let off = |m: &crate::fixture::Msg| {
            let dyaw = (rpy[2] - f(&m.json["yaw_deg"]) + 540.0).rem_euclid(360.0) - 180.0;
            (rpy[0] - f(&m.json["roll_deg"])).abs()
                + (rpy[1] - f(&m.json["pitch_deg"])).abs()
                + dyaw.abs()
        };
        let Some(m) = json
            .iter()
            .filter(|m| (f(&m.json["time_unix_s"]) * 1e9 - ts).abs() < 1e3)
            .filter(|m| off(m) < 3e-6)
            .min_by(|a, b| off(a).total_cmp(&off(b)))
        else {
            continue;
        };
        matched.push((i, f(&m.json["imu_time_s"])));
        // Independently of the library's inverse: where the quaternion points the body's
        // forward axis (x FLU) and how far up its left axis (y FLU), in ENU, from the JSON
        // roll φ, pitch θ and true heading ψ: forward = (sin ψ cos θ, cos ψ cos θ, sin θ),
        // left·up = sin φ cos θ.
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[3], q[0], q[1], q[2],
        ));
        let fwd = r * nalgebra::Vector3::x();
        let left = r * nalgebra::Vector3::y();
        let (sr, _) = f(&m.json["roll_deg"]).to_radians().sin_cos();
        let (sp, cp) = f(&m.json["pitch_deg"]).to_radians().sin_cos();
        let (sy, cy) = f(&m.json["yaw_deg"]).to_radians().sin_cos();
        let want_fwd = nalgebra::Vector3::new(sy * cp, cy * cp, sp);
        assert!(
            (fwd - want_fwd).norm() < 1e-7,
            "forward {fwd:?} vs {want_fwd:?}"
        );
        assert!(
            (left.z - sr * cp).abs() < 1e-7,
            "left·up {} vs {}",
            left.z,
            sr * cp
        );
        let rate: Vec<f64> = fs(&m.json["rate_dps"]);
        let w = fs(&s["angular_velocity"]);
        let want = ros2::rates_flu([rate[0], rate[1], rate[2]]);
        for k in 0..3 {
            assert!(
                (w[k] - want[k]).abs() < 1e-12,
                "rate {k}: {w:?} vs {want:?}"
            );
        }
        let status = m.json["status"].as_str().unwrap().to_string();
        match status.as_str() {
            "converging" | "converged" => {
                let sd = fs(&m.json["std_deg"]);
                for k in 0..3 {
                    let var = sd[k].to_radians().powi(2);
                    assert!(
                        (oc[4 * k] - var).abs() <= 1e-12 * var.max(1e-12),
                        "{oc:?} {sd:?}"
                    );
                }
                assert!(avc.iter().all(|&c| c == 0.0), "rate covariance unknown");
            }
            "degraded" => {
                assert_eq!(oc[0], -1.0);
                assert_eq!(avc[0], -1.0);
            }
            other => panic!("published while {other}"),
        }
        *statuses.entry(status).or_default() += 1;
    }
    // Nearly every sample has its JSON twin, and every one found matches to 1e-6 deg.
    assert!(
        matched.len() * 10 >= COUNT * 9,
        "only {} of {COUNT} samples found in {} JSON attitudes",
        matched.len(),
        json.len()
    );
    // 10 Hz of IMU time: consecutive samples 0.1 s apart (one message of 100 Hz late at most).
    // Where the publishing thread's queue overflowed (a burst on a loaded host; each drop
    // counted in the status), the 10 Hz gate sees only the attitudes that were kept: a sample
    // may then come late, never early, and each late one needs a drop.
    let drops = sub
        .of(Topic::Status)
        .last()
        .map_or(0, |m| m.json["publish"]["drops"].as_u64().unwrap_or(0));
    let mut late = 0u64;
    for w in matched.windows(2) {
        let ((i, t0), (j, t1)) = (w[0], w[1]);
        let per = (t1 - t0) / (j - i) as f64;
        if (per - 0.1).abs() < 0.011 {
            continue;
        }
        late += 1;
        assert!(
            drops > 0 && per > 0.1,
            "samples {i}..{j}: {t0} -> {t1} ({drops} publishing drops)"
        );
    }
    assert!(
        late <= drops,
        "{late} late samples, {drops} publishing drops"
    );
    assert!(
        statuses.get("converged").copied().unwrap_or(0) > 50,
        "{statuses:?}; JSON converged from imu time {:?}",
        json.iter()
            .find(|m| m.json["status"] == "converged")
            .map(|m| f(&m.json["imu_time_s"]))
    );
    // The estimate exists from the end of initialisation on (no attitude is published while
    // initializing): the first ROS 2 message is the first attitude, sequence number 1.
    assert_eq!(samples[0]["seq"], 1);
    let first = json.first().expect("attitude");
    assert!(
        (f(&first.json["time_unix_s"]) * 1e9 - f(&samples[0]["source_timestamp_ns"])).abs() < 1e3,
        "first sample {} vs first attitude {}",
        samples[0],
        first.json
    );
}
