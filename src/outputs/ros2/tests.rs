//! Unit tests of the ROS 2 profile: key and tokens against rmw_zenoh's documented examples,
//! the attachment's bytes, the frame conversion on known attitudes and against the matrix
//! form, covariances and the behaviour per filter status.

use super::*;
use crate::contract::messages::AttitudeMsg;

fn cfg() -> Ros2Config {
    Ros2Config {
        enabled: true,
        ..Ros2Config::default()
    }
}

fn att(roll: f64, pitch: f64, yaw: f64, status: FilterState) -> AttitudeMsg {
    AttitudeMsg {
        imu_time_s: 10.0,
        time_unix_s: 1_765_000_000.25,
        roll_deg: roll,
        pitch_deg: pitch,
        yaw_deg: yaw,
        rate_dps: [1.0, 2.0, 3.0],
        std_deg: [0.1, 0.2, 1.0],
        status,
        zid: None,
    }
}

const ZID: &str = "8b20917502ee955ac4476e0266340d5c";

#[test]
fn key_is_domain_topic_type_and_hash() {
    assert_eq!(
        key(&cfg()),
        "0/imu/data/sensor_msgs::msg::dds_::Imu_/RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b"
    );
    let mut c = cfg();
    c.domain_id = 2;
    c.namespace = "/boat".into();
    assert!(key(&c).starts_with("2/boat/imu/data/sensor_msgs::msg::dds_::Imu_/RIHS01_"));
    c.namespace = "boat/".into();
    assert!(key(&c).starts_with("2/boat/imu/data/"));
    c.topic = "/absolute/imu".into();
    assert!(key(&c).starts_with("2/absolute/imu/sensor_msgs"));
}

#[test]
fn tokens_have_rmw_zenohs_form() {
    // The design document's talker publisher, with our node, topic and type in its place:
    // @ros2_lv/2/<zid>/0/10/MP/%/%/talker/%chatter/<type>/<hash>/::,7:,:,:,,
    let mut c = cfg();
    c.domain_id = 2;
    assert_eq!(
        node_token(&c, ZID),
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%/attituded"
    );
    assert_eq!(
        publisher_token(&c, ZID),
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/1/MP/%/%/attituded/%imu%data/\
         sensor_msgs::msg::dds_::Imu_/RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b/::,10:,:,:,,"
    );
    c.namespace = "/boat/port".into();
    assert_eq!(
        node_token(&c, ZID),
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%boat%port/attituded"
    );
    assert!(publisher_token(&c, ZID).contains("/MP/%/%boat%port/attituded/%boat%port%imu%data/"));
    // 13 chunks for a publisher, 9 for a node, none empty (rmw_zenoh refuses empty parts).
    let p = publisher_token(&c, ZID);
    assert_eq!(p.split('/').count(), 13);
    assert!(p.split('/').all(|s| !s.is_empty()));
    assert_eq!(node_token(&c, ZID).split('/').count(), 9);
}

#[test]
fn the_encoder_declares_its_key_and_tokens_and_takes_the_gid_from_the_token() {
    let mut e = Ros2Imu::new(&cfg());
    let keys = e.keys(&Keys::new("umv/umv1/nav"));
    assert_eq!(keys.len(), 1);
    assert_eq!(keys[0].key, key(&cfg()));
    assert_eq!(keys[0].topic, Topic::Attitude);
    let t = e.tokens(ZID);
    assert_eq!(
        t,
        vec![node_token(&cfg(), ZID), publisher_token(&cfg(), ZID)]
    );
    assert_eq!(e.gid(), gid_of(&t[1]));
    assert_ne!(
        gid_of(&t[1]),
        gid_of(&publisher_token(&cfg(), "1")),
        "differs per session"
    );
}

#[test]
fn fnv1a_128_matches_its_published_vectors() {
    // FNV-1a 128-bit test vectors (the FNV reference: "" and "a").
    assert_eq!(
        u128::from_le_bytes(gid_of("")),
        0x6c62272e07bb014262b821756295c58d
    );
    assert_eq!(
        u128::from_le_bytes(gid_of("a")),
        0xd228cb696f1a8caf78912b704e4a8964
    );
}

#[test]
fn attachment_bytes() {
    let gid: [u8; 16] = std::array::from_fn(|i| i as u8 + 0xa0);
    let a = attachment(1, 1_765_000_000_250_000_000, &gid);
    assert_eq!(a.len(), 33);
    assert_eq!(&a[..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(&a[8..16], &1_765_000_000_250_000_000i64.to_le_bytes());
    assert_eq!(a[16], 16);
    assert_eq!(&a[17..], &gid);
    assert_eq!(&attachment(258, 0, &gid)[..2], &[2, 1]);
}

/// `v` rotated by the unit quaternion [x, y, z, w].
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[3], q[0], q[1], q[2],
    ));
    let out = r * nalgebra::Vector3::from(v);
    [out.x, out.y, out.z]
}

fn close(a: [f64; 3], b: [f64; 3], what: &str) {
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "{what}: {a:?} vs {b:?}");
}

/// What, roll/pitch/yaw NED/FRD (deg), where FLU x and where FLU y point in ENU.
type Case = (&'static str, [f64; 3], [f64; 3], [f64; 3]);

#[test]
fn known_attitudes_point_the_flu_axes_where_they_should_in_enu() {
    let (s30, c30) = 30f64.to_radians().sin_cos();
    let (s10, c10) = 10f64.to_radians().sin_cos();
    // (roll, pitch, yaw) NED/FRD → where FLU x (forward) and y (left) point in ENU.
    let cases: [Case; 6] = [
        (
            "level, north",
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
        ),
        (
            "level, east",
            [0.0, 0.0, 90.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ),
        (
            "level, south",
            [0.0, 0.0, 180.0],
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
        (
            "level, west",
            [0.0, 0.0, 270.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ),
        // Rolled 30° to starboard, facing north: the port side (left) rises.
        (
            "rolled starboard, north",
            [30.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-c30, 0.0, s30],
        ),
        // Pitched 10° nose up, facing east: the bow rises.
        (
            "nose up, east",
            [0.0, 10.0, 90.0],
            [c10, 0.0, s10],
            [0.0, 1.0, 0.0],
        ),
    ];
    for (what, rpy, fwd, left) in cases {
        let q = quat_enu_flu(rpy[0], rpy[1], rpy[2]);
        close(rotate(q, [1.0, 0.0, 0.0]), fwd, what);
        close(rotate(q, [0.0, 1.0, 0.0]), left, what);
    }
    // Facing east, level, is the identity; facing north, 90° about z.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let q = quat_enu_flu(0.0, 0.0, 90.0);
    assert!((q[3] - 1.0).abs() < 1e-15 && q[..3].iter().all(|c| c.abs() < 1e-15));
    let q = quat_enu_flu(0.0, 0.0, 0.0);
    close([q[0], q[1], q[2]], [0.0, 0.0, h], "north");
    assert!((q[3] - h).abs() < 1e-15);
}

#[test]
fn the_quaternion_is_t_times_r_ned_frd_times_b_and_converts_back() {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    let t = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let b = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
    let mut rng = crate::tools::sim::rng::Rng::new(7);
    for _ in 0..500 {
        let roll = -179.0 + 358.0 * rng.uniform();
        let pitch = -89.0 + 178.0 * rng.uniform();
        let yaw = 360.0 * rng.uniform();
        let r =
            Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
        let m = t * r.matrix() * b;
        let want = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        let q = quat_enu_flu(roll, pitch, yaw);
        let dot = q[0] * want.i + q[1] * want.j + q[2] * want.k + q[3] * want.w;
        assert!(
            (dot.abs() - 1.0).abs() < 1e-12,
            "{roll} {pitch} {yaw}: {q:?} vs {want:?}"
        );
        assert!(q[3] >= 0.0);
        let back = rpy_ned_frd_deg(q);
        let dyaw = (back[2] - yaw + 540.0).rem_euclid(360.0) - 180.0;
        assert!(
            (back[0] - roll).abs() < 1e-9 && (back[1] - pitch).abs() < 1e-9 && dyaw.abs() < 1e-9,
            "{roll} {pitch} {yaw} -> {back:?}"
        );
    }
}

#[test]
fn rates_become_flu_radians() {
    let r = rates_flu([10.0, 20.0, 30.0]);
    close(
        r,
        [10f64.to_radians(), -20f64.to_radians(), -30f64.to_radians()],
        "rates",
    );
}

#[test]
fn stamp_splits_seconds_and_nanoseconds() {
    assert_eq!(stamp(1_765_000_000.25), Some((1_765_000_000, 250_000_000)));
    assert_eq!(stamp(5.999_999_999_9), Some((6, 0)), "rounding carries");
    assert_eq!(stamp(f64::NAN), None);
    assert_eq!(stamp(3.0e9), None, "past int32 seconds");
}

#[test]
fn covariances_per_status() {
    let var = |d: f64| d.to_radians().powi(2);
    for status in [FilterState::Converging, FilterState::Converged] {
        let m = imu_of(&att(1.0, 2.0, 3.0, status), "imu_link").unwrap();
        assert_eq!(
            m.orientation_covariance,
            diag([var(0.1), var(0.2), var(1.0)])
        );
        assert_eq!(m.angular_velocity_covariance, [0.0; 9], "unknown");
        assert_eq!(m.linear_acceleration, [0.0; 3]);
        assert_eq!(m.linear_acceleration_covariance[0], -1.0);
        assert_eq!(m.frame_id, "imu_link");
        assert_eq!((m.stamp_sec, m.stamp_nanosec), (1_765_000_000, 250_000_000));
    }
    let m = imu_of(&att(1.0, 2.0, 3.0, FilterState::Degraded), "imu_link").unwrap();
    assert_eq!(m.orientation_covariance[0], -1.0);
    assert_eq!(m.angular_velocity_covariance[0], -1.0);
    assert_eq!(m.orientation, quat_enu_flu(1.0, 2.0, 3.0), "values kept");
    for status in [FilterState::Initializing, FilterState::Unknown] {
        assert_eq!(imu_of(&att(1.0, 2.0, 3.0, status), "imu_link"), None);
    }
}

#[test]
fn encode_puts_at_the_rate_with_a_sequence_from_one_and_skips_initializing() {
    let mut c = cfg();
    c.rate_hz = 10.0;
    let mut e = Ros2Imu::new(&c);
    e.tokens(ZID);
    let gid = e.gid();
    let mut out = Vec::new();
    // 100 Hz messages for 1 s, the first 0.2 s initializing.
    for i in 0..100 {
        let mut m = att(0.0, 0.0, 0.0, FilterState::Converged);
        m.imu_time_s = i as f64 * 0.01;
        m.time_unix_s = 1_765_000_000.0 + m.imu_time_s;
        if i < 20 {
            m.status = FilterState::Initializing;
        }
        e.encode(&Message::Attitude(m), &mut out).unwrap();
    }
    assert_eq!(out.len(), 8, "10 Hz over the 0.8 s after initializing");
    for (n, p) in out.iter().enumerate() {
        assert_eq!(p.slot, 0);
        let a = p.attachment.as_ref().unwrap();
        assert_eq!(i64::from_le_bytes(a[..8].try_into().unwrap()), n as i64 + 1);
        let ts = i64::from_le_bytes(a[8..16].try_into().unwrap());
        let nominal = 1_765_000_000_200_000_000 + n as i64 * 100_000_000;
        assert!((ts - nominal).abs() < 1_000, "{ts} vs {nominal}");
        // The same instant as the header's stamp, to the nanosecond.
        let sec = i32::from_le_bytes(p.payload[4..8].try_into().unwrap());
        let ns = u32::from_le_bytes(p.payload[8..12].try_into().unwrap());
        assert_eq!(ts, i64::from(sec) * 1_000_000_000 + i64::from(ns));
        assert_eq!(&a[17..], &gid);
        assert_eq!(p.payload.len(), 4 + 24 + 37 * 8);
    }
    // Other topics carry nothing.
    out.clear();
    let bias = crate::contract::messages::GyroBiasMsg {
        imu_time_s: 2.0,
        time_unix_s: 0.0,
        bias_dps: [0.0; 3],
        std_dps: [0.0; 3],
        converged: true,
        zid: None,
    };
    e.encode(&Message::GyroBias(bias), &mut out).unwrap();
    assert!(out.is_empty());
}

#[test]
fn a_time_outside_the_stamp_range_is_an_error_not_a_wrong_stamp() {
    let mut e = Ros2Imu::new(&cfg());
    let mut m = att(0.0, 0.0, 0.0, FilterState::Converged);
    m.time_unix_s = f64::INFINITY;
    let mut out = Vec::new();
    let err = e.encode(&Message::Attitude(m), &mut out).unwrap_err();
    assert_eq!(err.format, "ros2");
    assert!(out.is_empty());
}
