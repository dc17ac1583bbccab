//! The output seam: the daemon's outputs as one typed `Message`, and `Encoder`, one output
//! format, which turns a message into the payload of a key. The filter thread builds the
//! messages; the publishing thread encodes them with every configured format and puts the
//! payloads. JSON (`json.rs`) is the native format; a new one (NMEA 0183, Signal K, a protobuf
//! schema) is a file implementing `Encoder` and an arm in `formats::by_name`.

use super::keys::{Keys, Topic};
use super::messages::{AttitudeMsg, GyroBiasMsg, MotionMsg, StatusMsg, TelemetryMsg};

/// One output of the daemon: the estimate at one IMU frame, or the status.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Attitude(AttitudeMsg),
    GyroBias(GyroBiasMsg),
    /// Boxed: a status is ten times the size of the others, which wait in the same queue.
    Status(Box<StatusMsg>),
    Telemetry(TelemetryMsg),
    /// Heave and the sea's periods (only with heave on), just before the attitude of its frame.
    /// Boxed, as a status is: twice the size of an attitude.
    Motion(Box<MotionMsg>),
}

impl Message {
    /// The key the message belongs to.
    pub fn topic(&self) -> Topic {
        match self {
            Self::Attitude(_) => Topic::Attitude,
            Self::GyroBias(_) => Topic::GyroBias,
            Self::Status(_) => Topic::Status,
            Self::Telemetry(_) => Topic::Telemetry,
            Self::Motion(_) => Topic::Motion,
        }
    }

    /// The publishing session's id the message names (None: none).
    pub fn zid(&self) -> Option<&str> {
        match self {
            Self::Attitude(m) => m.zid.as_deref(),
            Self::GyroBias(m) => m.zid.as_deref(),
            Self::Status(m) => m.zid.as_deref(),
            Self::Telemetry(m) => m.zid.as_deref(),
            Self::Motion(m) => m.zid.as_deref(),
        }
    }

    /// Names the publishing session (the publishing thread does, just before encoding).
    pub fn set_zid(&mut self, zid: Option<String>) {
        match self {
            Self::Attitude(m) => m.zid = zid,
            Self::GyroBias(m) => m.zid = zid,
            Self::Status(m) => m.zid = zid,
            Self::Telemetry(m) => m.zid = zid,
            Self::Motion(m) => m.zid = zid,
        }
    }

    /// The daemon's UNIX time stamp, s.
    pub fn time_unix_s(&self) -> f64 {
        match self {
            Self::Attitude(m) => m.time_unix_s,
            Self::GyroBias(m) => m.time_unix_s,
            Self::Status(m) => m.time_unix_s,
            Self::Telemetry(m) => m.utc,
            Self::Motion(m) => m.time_unix_s,
        }
    }
}

/// A message a format could not encode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{format}: encoding {topic}: {reason}")]
pub struct EncodeError {
    pub format: &'static str,
    pub topic: &'static str,
    pub reason: String,
}

/// A key a format puts on, declared once when the session opens.
#[derive(Clone, Debug, PartialEq)]
pub struct OutKey {
    pub key: String,
    /// The media type of its payloads ("application/json").
    pub media_type: &'static str,
    /// The topic whose messages it carries.
    pub topic: Topic,
    /// How its payloads go out: this decides the key's priority and batching.
    pub delivery: Delivery,
}

/// How a key's payloads go out on zenoh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// The daemon's own keys: the topic's priority, and the attitude express (sent at once,
    /// never held back for batching), for the autopilot.
    Topic,
    /// Another stack's keys (Keelson, ROS 2): zenoh's default priority (data), batched under
    /// back-pressure, as that stack's own publishers put. A burst of them (Keelson's eleven
    /// subjects a tick) then shares a batch instead of taking one each from a queue of two,
    /// and none of it waits in the attitude's queue.
    Bulk,
}

/// One payload a format asks to be put.
#[derive(Clone, Debug, PartialEq)]
pub struct Put {
    /// Which of the format's keys ([`Encoder::keys`]), by index.
    pub slot: usize,
    pub payload: Vec<u8>,
    /// zenoh's attachment (ROS 2 puts its sequence number, time stamp and GID there).
    pub attachment: Option<Vec<u8>>,
}

/// One output format on zenoh.
pub trait Encoder: Send {
    /// The format's name, as configured ("json").
    fn name(&self) -> &'static str;
    /// The keys this format puts on, asked once, before the session opens.
    fn keys(&self, keys: &Keys) -> Vec<OutKey>;
    /// The liveliness tokens this format declares beside the daemon's own, once the session
    /// is open and its zenoh id `zid` known (ROS 2 announces its node and publisher so).
    fn tokens(&mut self, _zid: &str) -> Vec<String> {
        Vec::new()
    }
    /// Appends to `out` the payloads of `msg` (none when this format carries nothing for
    /// it, or not at this time: a format may put at its own rate).
    fn encode(&mut self, msg: &Message, out: &mut Vec<Put>) -> Result<(), EncodeError>;
}
