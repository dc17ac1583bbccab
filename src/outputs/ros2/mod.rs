//! ROS 2 `sensor_msgs/msg/Imu` as rmw_zenoh (ROS 2's zenoh middleware) carries it: the key,
//! the CDR payload (`cdr.rs`), the attachment and the node's and publisher's liveliness tokens,
//! so that a ROS 2 node on rmw_zenoh on the same zenoh network takes our attitude as it takes
//! any other publisher's, and `ros2 node list` / `ros2 topic list` show it. Pure: the zenoh
//! session id comes in through [`Encoder::tokens`], the time from the message.
//!
//! Facts relied on, from rmw_zenoh's design document (`ros2/rmw_zenoh/docs/design.md`,
//! rolling, 2025) and its sources (`rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`,
//! `attachment_helpers.cpp`, `rmw_publisher_data.cpp`, `qos.cpp`):
//!
//! - "The format of key expressions for topics and services is:
//!   `<domain_id>/<fully_qualified_name>/<type_name>/<type_hash>`", with the example
//!   `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18`;
//!   the source strips the leading (and a trailing) slash of the fully qualified name.
//! - "The format of a liveliness token for a node is:
//!   `@ros2_lv/<domain_id>/<session_id>/<node_id>/<node_id>/<entity_kind>/<mangled_enclave>/<mangled_namespace>/<node_name>`";
//!   for a publisher: "`@ros2_lv/<domain_id>/<session_id>/<node_id>/<entity_id>/<entity_kind>/<mangled_enclave>/<mangled_namespace>/<node_name>/<mangled_qualified_name>/<type_name>/<type_hash>/<qos>`",
//!   where "A mangled name is the name with each `/` characters replaced by `%`", the enclave
//!   and namespace are "just `%` if not set", `NN` is a node and `MP` a message publisher.
//!   Example: `@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df66…1a18/::,7:,:,:,,`.
//! - The QoS part (`qos_to_keyexpr`) is `reliability:durability:history,depth:deadline_s,
//!   deadline_ns:lifespan_s,lifespan_ns:liveliness,lease_s,lease_ns`, each left empty when it
//!   equals rmw_zenoh's default (RELIABLE, VOLATILE, KEEP_LAST, depth 42, infinite durations,
//!   AUTOMATIC). Ours is RELIABLE, VOLATILE, KEEP_LAST depth 10 (`rclcpp::QoS(10)`):
//!   `::,10:,:,:,,`, the design document's `listener` example.
//! - The attachment: "8 bytes for the sequence number (int64_t), encoded as a little-endian;
//!   8 bytes for the timestamp (number of ns since UNIX EPOCH as int64_t), encoded as a
//!   little-endian; 1 byte for the length of the publisher GID (currently always 16); 16 bytes
//!   for the publisher GID". The source writes it with zenoh's serializer (int64, int64, then
//!   the 16-byte array as a sequence: its length as a LEB128 varint, 0x10, then the bytes);
//!   the publisher's sequence number starts at 1 and grows by one per message.
//! - The type hash is the RIHS01 hash of REP-2011, and the type name the DDS one
//!   (`sensor_msgs::msg::dds_::Imu_`). sensor_msgs/msg/Imu's hash,
//!   `RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b`, is the
//!   `sensor_msgs__msg__Imu__EXPECTED_HASH` rosidl generates into every package that uses
//!   the message; the integration test has rosbags compute it from its Jazzy and Kilted type
//!   descriptions, with std_msgs/msg/String's beside it to match the design document's
//!   example, and compares.
//!
//! Where we differ: rmw_zenoh's GID is the XXH3-128 hash of the publisher's token; ours is
//! the FNV-1a-128 hash of the same token (no XXH3 here). It is 16 bytes, the same for the
//! life of the session; a subscriber only passes it on (`message_info.publisher_gid`), it
//! is not compared with the graph's.
//!
//! Frames (REP-103, REP-145): the orientation is the body in FLU (x forward, y left, z up)
//! relative to ENU (x east, y north, z up), in `frame_id` as configured. From our body FRD
//! relative to NED (roll φ, pitch θ, yaw ψ true, ZYX): R_enu_flu = T·R_ned_frd·B with
//! T = [[0,1,0],[1,0,0],[0,0,-1]] (NED→ENU) and B = diag(1,-1,-1) (FLU→FRD), which is
//! R_enu_flu = Rz(π/2 − ψ)·Ry(−θ)·Rx(φ): roll unchanged, pitch negated, yaw 90° − ψ
//! counter-clockwise from east. Body rates (p, q, r) FRD become (p, −q, −r) FLU, in rad/s.
//!
//! Covariances (rad², row-major, in the output frame): orientation diag(σφ², σθ², σψ²) from
//! `std_deg` (a sign change leaves a variance alone); angular velocity all zero ("a covariance
//! matrix of all zeros will be interpreted as 'covariance unknown'", Imu.msg: the attitude
//! message carries no rate σ); linear acceleration is not in our messages: zero vector,
//! covariance[0] = −1 ("If you have no estimate for one of the data elements ... please set
//! element 0 of the associated covariance matrix to -1", Imu.msg).
//!
//! Trust, per status: `initializing` (and a status word this build does not know): nothing
//! is published, there is no estimate yet; `converging`, `converged`: published, with the
//! filter's σ; `degraded`: published with orientation_covariance[0] = −1 and
//! angular_velocity_covariance[0] = −1 (the rest zero): a reader disregards both, as the
//! message's comment asks, while the values stay for a person to look at.

pub mod cdr;

use self::cdr::ImuMsg;
use super::config::Ros2Config;
use super::rate::Every;
use crate::contract::encode::{Delivery, EncodeError, Encoder, Message, OutKey, Put};
use crate::contract::messages::{AttitudeMsg, FilterState};
use crate::contract::{Keys, Topic};

/// The format's name.
pub const NAME: &str = "ros2";
/// rmw_zenoh puts with zenoh's default encoding.
pub const MEDIA_TYPE: &str = "zenoh/bytes";
/// The DDS name of `sensor_msgs/msg/Imu`.
pub const TYPE_NAME: &str = "sensor_msgs::msg::dds_::Imu_";
/// REP-2011's hash of `sensor_msgs/msg/Imu` (see the module doc).
pub const TYPE_HASH: &str =
    "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b";
/// The hermetic prefix of rmw_zenoh's liveliness tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// RELIABLE, VOLATILE, KEEP_LAST 10 in rmw_zenoh's compact form.
pub const QOS: &str = "::,10:,:,:,,";
/// The node's id in our context (the first entity), and the publisher's.
pub const NODE_ID: u32 = 0;
pub const PUBLISHER_ID: u32 = 1;

/// `name` with every `/` replaced by `%`, as rmw_zenoh mangles names in its tokens.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The node's namespace as ROS writes it: "/" when empty, one leading slash, none trailing.
pub fn namespace(cfg: &Ros2Config) -> String {
    let ns = cfg.namespace.trim_matches('/');
    format!("/{ns}")
}

/// The topic's fully qualified name: `topic` under the namespace, or as it is when it starts
/// with `/` (an absolute ROS name).
pub fn fully_qualified_topic(cfg: &Ros2Config) -> String {
    let topic = cfg.topic.trim_end_matches('/');
    if topic.starts_with('/') {
        return topic.to_string();
    }
    let ns = namespace(cfg);
    if ns == "/" {
        format!("/{topic}")
    } else {
        format!("{ns}/{topic}")
    }
}

/// The data key: `<domain_id>/<fully qualified name without its leading slash>/<type>/<hash>`.
pub fn key(cfg: &Ros2Config) -> String {
    let fqn = fully_qualified_topic(cfg);
    format!(
        "{}/{}/{TYPE_NAME}/{TYPE_HASH}",
        cfg.domain_id,
        fqn.trim_start_matches('/')
    )
}

/// The node's token on the session `zid`; the enclave is not set (`%`).
pub fn node_token(cfg: &Ros2Config, zid: &str) -> String {
    format!(
        "{ADMIN_SPACE}/{}/{zid}/{NODE_ID}/{NODE_ID}/NN/%/{}/{}",
        cfg.domain_id,
        mangle(&namespace(cfg)),
        mangle(&cfg.node)
    )
}

/// The publisher's token on the session `zid`.
pub fn publisher_token(cfg: &Ros2Config, zid: &str) -> String {
    format!(
        "{ADMIN_SPACE}/{}/{zid}/{NODE_ID}/{PUBLISHER_ID}/MP/%/{}/{}/{}/{TYPE_NAME}/{TYPE_HASH}/{QOS}",
        cfg.domain_id,
        mangle(&namespace(cfg)),
        mangle(&cfg.node),
        mangle(&fully_qualified_topic(cfg)),
    )
}

/// The publisher's 16-byte GID: FNV-1a-128 of its token, little-endian (see the module doc).
pub fn gid_of(token: &str) -> [u8; 16] {
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;
    let h = token
        .bytes()
        .fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME));
    h.to_le_bytes()
}

/// The attachment of one message: sequence number and source time (ns since the UNIX epoch)
/// as int64 little-endian, then the GID as zenoh serializes a 16-byte array (length 16 as a
/// one-byte LEB128, the bytes): 33 bytes.
pub fn attachment(sequence_number: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> Vec<u8> {
    let mut a = Vec::with_capacity(33);
    a.extend_from_slice(&sequence_number.to_le_bytes());
    a.extend_from_slice(&source_timestamp_ns.to_le_bytes());
    a.push(16);
    a.extend_from_slice(gid);
    a
}

/// The body FLU relative to ENU, as a unit quaternion [x, y, z, w] with w ≥ 0, from our
/// roll/pitch/yaw of the body FRD relative to NED (degrees; yaw true, clockwise from north).
pub fn quat_enu_flu(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> [f64; 4] {
    let roll = roll_deg.to_radians();
    let pitch = -pitch_deg.to_radians();
    let yaw = std::f64::consts::FRAC_PI_2 - yaw_deg.to_radians();
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    let q = [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ];
    if q[3] < 0.0 { q.map(|c| -c) } else { q }
}

/// The inverse of [`quat_enu_flu`]: our roll, pitch and yaw (degrees, yaw in [0, 360)) from
/// an ENU/FLU quaternion [x, y, z, w] (normalised here).
pub fn rpy_ned_frd_deg(q: [f64; 4]) -> [f64; 3] {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let [x, y, z, w] = q.map(|c| c / n);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    let yaw_ned = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
    [roll.to_degrees(), -pitch.to_degrees(), yaw_ned]
}

/// Body rates FRD (deg/s) as FLU (rad/s).
pub fn rates_flu(rate_dps: [f64; 3]) -> [f64; 3] {
    [
        rate_dps[0].to_radians(),
        -rate_dps[1].to_radians(),
        -rate_dps[2].to_radians(),
    ]
}

/// A 3×3 row-major matrix with `d` on the diagonal.
fn diag(d: [f64; 3]) -> [f64; 9] {
    let mut m = [0.0; 9];
    m[0] = d[0];
    m[4] = d[1];
    m[8] = d[2];
    m
}

/// "No estimate" (Imu.msg): element 0 is −1.
const NOT_ESTIMATED: [f64; 9] = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// `t` (s since the UNIX epoch) as builtin_interfaces/Time, or None outside its range.
pub fn stamp(t: f64) -> Option<(i32, u32)> {
    if !t.is_finite() {
        return None;
    }
    let mut sec = t.floor();
    let mut ns = ((t - sec) * 1e9).round();
    if ns >= 1e9 {
        sec += 1.0;
        ns -= 1e9;
    }
    if !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&sec) {
        return None;
    }
    Some((sec as i32, ns as u32))
}

/// The Imu message of an attitude message, or None when the status says not to publish
/// (see the module doc) or the time is outside builtin_interfaces/Time's range.
pub fn imu_of(m: &AttitudeMsg, frame_id: &str) -> Option<ImuMsg> {
    let trusted = match m.status {
        FilterState::Converging | FilterState::Converged => true,
        FilterState::Degraded => false,
        FilterState::Initializing | FilterState::Unknown => return None,
    };
    let (stamp_sec, stamp_nanosec) = stamp(m.time_unix_s)?;
    let var = m.std_deg.map(|s| s.to_radians().powi(2));
    let (orientation_covariance, angular_velocity_covariance) = if trusted {
        (diag(var), [0.0; 9])
    } else {
        (NOT_ESTIMATED, NOT_ESTIMATED)
    };
    Some(ImuMsg {
        stamp_sec,
        stamp_nanosec,
        frame_id: frame_id.to_string(),
        orientation: quat_enu_flu(m.roll_deg, m.pitch_deg, m.yaw_deg),
        orientation_covariance,
        angular_velocity: rates_flu(m.rate_dps),
        angular_velocity_covariance,
        linear_acceleration: [0.0; 3],
        linear_acceleration_covariance: NOT_ESTIMATED,
    })
}

/// `sensor_msgs/msg/Imu` on one topic, at `rate_hz` of IMU time.
#[derive(Clone, Debug)]
pub struct Ros2Imu {
    cfg: Ros2Config,
    every: Every,
    /// The next message's sequence number (rmw_zenoh starts at 1).
    next_sequence: i64,
    /// Set by [`Encoder::tokens`], once the session id is known.
    gid: [u8; 16],
}

impl Ros2Imu {
    pub fn new(cfg: &Ros2Config) -> Self {
        Self {
            cfg: cfg.clone(),
            every: Every::new(cfg.rate_hz),
            next_sequence: 1,
            gid: [0; 16],
        }
    }

    /// The GID the attachments carry.
    pub fn gid(&self) -> [u8; 16] {
        self.gid
    }
}

impl Encoder for Ros2Imu {
    fn name(&self) -> &'static str {
        NAME
    }

    /// One key, slot 0, carrying attitude messages.
    fn keys(&self, _keys: &Keys) -> Vec<OutKey> {
        vec![OutKey {
            key: key(&self.cfg),
            media_type: MEDIA_TYPE,
            topic: Topic::Attitude,
            delivery: Delivery::Bulk,
        }]
    }

    /// The node's token and the publisher's; the GID follows from the publisher's.
    fn tokens(&mut self, zid: &str) -> Vec<String> {
        let publisher = publisher_token(&self.cfg, zid);
        self.gid = gid_of(&publisher);
        vec![node_token(&self.cfg, zid), publisher]
    }

    fn encode(&mut self, msg: &Message, out: &mut Vec<Put>) -> Result<(), EncodeError> {
        let Message::Attitude(m) = msg else {
            return Ok(());
        };
        if matches!(m.status, FilterState::Initializing | FilterState::Unknown) {
            return Ok(());
        }
        if !self.every.due(m.imu_time_s) {
            return Ok(());
        }
        let imu = imu_of(m, &self.cfg.frame_id).ok_or_else(|| EncodeError {
            format: NAME,
            topic: Topic::Attitude.name(),
            reason: format!(
                "time_unix_s {} is outside builtin_interfaces/Time",
                m.time_unix_s
            ),
        })?;
        // From the stamp, so that the two agree to the nanosecond (a f64 of ns since 1970 is
        // only good to 256 ns).
        let ts_ns = i64::from(imu.stamp_sec) * 1_000_000_000 + i64::from(imu.stamp_nanosec);
        out.push(Put {
            slot: 0,
            payload: imu.to_cdr(),
            attachment: Some(attachment(self.next_sequence, ts_ns, &self.gid)),
        });
        self.next_sequence += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
