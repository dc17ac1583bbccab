//! `[outputs.*]`: which of the boat's languages are spoken, where, and how often. Every
//! profile is off until it is given somewhere to go (a sink, or `enabled` for the zenoh
//! ones). Rates are in Hz of IMU time; 0 turns one sentence off. The daemon's configuration
//! embeds this as `[outputs]` and checks the addresses; `validate` here checks the rest.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// `[outputs]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputsConfig {
    pub nmea0183: Nmea0183Config,
    pub tss1: Tss1Config,
    pub signalk: SignalKConfig,
    pub keelson: KeelsonConfig,
    pub ros2: Ros2Config,
}

/// Where one byte-stream profile is written: any of these, or none (off).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sinks {
    /// UDP datagrams to `HOST:PORT` (unicast, or a broadcast address), one frame each.
    pub udp: Option<String>,
    /// A TCP server listening on `HOST:PORT`; every connected client gets every frame.
    pub tcp_listen: Option<String>,
    /// A serial port (or pseudo-terminal) at `baud`, 8N1.
    pub serial: Option<PathBuf>,
    pub baud: u32,
}

impl Sinks {
    pub fn is_empty(&self) -> bool {
        self.udp.is_none() && self.tcp_listen.is_none() && self.serial.is_none()
    }
}

/// The port OpenCPN and Signal K servers expect NMEA 0183 on (UDP and TCP).
pub const NMEA_PORT: u16 = 10110;

/// `[outputs.nmea0183]`: heading, rate of turn, pitch and roll as NMEA 0183 sentences.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Nmea0183Config {
    pub udp: Option<String>,
    pub tcp_listen: Option<String>,
    pub serial: Option<PathBuf>,
    pub baud: u32,
    /// The two-letter talker of the standard sentences ("HE": heading, north-seeking gyro).
    pub talker: String,
    pub hdt_hz: f64,
    pub rot_hz: f64,
    pub xdr_hz: f64,
    pub phtro_hz: f64,
    pub hdg_hz: f64,
}

impl Default for Nmea0183Config {
    fn default() -> Self {
        Self {
            udp: None,
            tcp_listen: None,
            serial: None,
            baud: 38400,
            talker: "HE".into(),
            hdt_hz: 10.0,
            rot_hz: 10.0,
            xdr_hz: 10.0,
            phtro_hz: 0.0,
            hdg_hz: 0.0,
        }
    }
}

/// `[outputs.tss1]`: roll, pitch and heave in the echo sounders' TSS1 format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tss1Config {
    pub udp: Option<String>,
    pub tcp_listen: Option<String>,
    pub serial: Option<PathBuf>,
    pub baud: u32,
    /// At most the attitude rate (`publish.attitude_rate_hz`): one per attitude message.
    pub rate_hz: f64,
}

impl Default for Tss1Config {
    fn default() -> Self {
        Self {
            udp: None,
            tcp_listen: None,
            serial: None,
            baud: 19200,
            rate_hz: 100.0,
        }
    }
}

/// `[outputs.signalk]`: Signal K deltas for a Signal K server's Signal K input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SignalKConfig {
    pub udp: Option<String>,
    pub tcp_listen: Option<String>,
    pub serial: Option<PathBuf>,
    pub baud: u32,
    pub rate_hz: f64,
    /// The `$source` label of every value.
    pub source: String,
}

impl Default for SignalKConfig {
    fn default() -> Self {
        Self {
            udp: None,
            tcp_listen: None,
            serial: None,
            baud: 38400,
            rate_hz: 10.0,
            source: "attituded".into(),
        }
    }
}

/// `[outputs.keelson]`: Keelson's well-known subjects on the same zenoh session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeelsonConfig {
    pub enabled: bool,
    /// The first key segment (`{base_path}/@v0/...`).
    pub base_path: String,
    /// The vehicle's entity id; None: the daemon's `vehicle`.
    pub entity_id: Option<String>,
    pub source_id: String,
    pub rate_hz: f64,
}

impl Default for KeelsonConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            base_path: "rise".into(),
            entity_id: None,
            source_id: "attituded".into(),
            rate_hz: 10.0,
        }
    }
}

/// `[outputs.ros2]`: `sensor_msgs/msg/Imu` as rmw_zenoh carries it, on the same session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Config {
    pub enabled: bool,
    /// ROS_DOMAIN_ID.
    pub domain_id: u32,
    /// The node's namespace ("" or "/boat") and name.
    pub namespace: String,
    pub node: String,
    /// The topic, relative to the namespace.
    pub topic: String,
    pub frame_id: String,
    pub rate_hz: f64,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            enabled: false,
            domain_id: 0,
            namespace: String::new(),
            node: "attituded".into(),
            topic: "imu/data".into(),
            frame_id: "imu_link".into(),
            rate_hz: 100.0,
        }
    }
}

/// `sinks()` of each byte-stream profile's section. The four sink keys are spelled out in
/// each struct because serde's `flatten` does not work with `deny_unknown_fields`.
macro_rules! sinks_of {
    ($($section:ty),*) => {$(
        impl $section {
            /// Where the profile is written.
            pub fn sinks(&self) -> Sinks {
                Sinks {
                    udp: self.udp.clone(),
                    tcp_listen: self.tcp_listen.clone(),
                    serial: self.serial.clone(),
                    baud: self.baud,
                }
            }
        }
    )*};
}

sinks_of!(Nmea0183Config, Tss1Config, SignalKConfig);

/// A value `validate` refuses: the dotted key under `outputs` and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Invalid {
    pub key: String,
    pub reason: String,
}

fn bad(key: &str, reason: String) -> Invalid {
    Invalid {
        key: format!("outputs.{key}"),
        reason,
    }
}

/// A rate in [0, 1000] Hz (0: off).
fn rate(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && (0.0..=1000.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(key, format!("{v}: must be in [0, 1000] Hz (0: off)")))
    }
}

/// A baud rate a serial port can be set to.
fn baud(key: &str, v: u32) -> Result<(), Invalid> {
    if (300..=4_000_000).contains(&v) {
        Ok(())
    } else {
        Err(bad(key, format!("{v}: must be in [300, 4000000]")))
    }
}

/// A name that goes into a key or a label: 1-64 characters, letters, digits, `_`, `-`, `.`.
fn name(key: &str, v: &str) -> Result<(), Invalid> {
    let ok = (1..=64).contains(&v.chars().count())
        && v.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("{v:?}: must be 1-64 letters, digits, '_', '-' or '.'"),
        ))
    }
}

impl OutputsConfig {
    /// Everything but the addresses (the daemon checks those).
    pub fn validate(&self) -> Result<(), Invalid> {
        let n = &self.nmea0183;
        let talker_ok = n.talker.len() == 2 && n.talker.chars().all(|c| c.is_ascii_uppercase());
        if !talker_ok {
            return Err(bad(
                "nmea0183.talker",
                format!(
                    "{:?}: must be two capital letters (\"HE\", \"GP\")",
                    n.talker
                ),
            ));
        }
        for (k, v) in [
            ("nmea0183.hdt_hz", n.hdt_hz),
            ("nmea0183.rot_hz", n.rot_hz),
            ("nmea0183.xdr_hz", n.xdr_hz),
            ("nmea0183.phtro_hz", n.phtro_hz),
            ("nmea0183.hdg_hz", n.hdg_hz),
            ("tss1.rate_hz", self.tss1.rate_hz),
            ("signalk.rate_hz", self.signalk.rate_hz),
            ("keelson.rate_hz", self.keelson.rate_hz),
            ("ros2.rate_hz", self.ros2.rate_hz),
        ] {
            rate(k, v)?;
        }
        baud("nmea0183.baud", n.baud)?;
        baud("tss1.baud", self.tss1.baud)?;
        baud("signalk.baud", self.signalk.baud)?;
        let s = &self.signalk.source;
        if s.is_empty() || s.len() > 64 || s.chars().any(|c| c.is_control()) {
            return Err(bad(
                "signalk.source",
                format!("{s:?}: must be 1-64 printable characters"),
            ));
        }
        let k = &self.keelson;
        name("keelson.base_path", &k.base_path)?;
        if let Some(e) = &k.entity_id {
            name("keelson.entity_id", e)?;
        }
        name("keelson.source_id", &k.source_id)?;
        let r = &self.ros2;
        if r.domain_id > 232 {
            return Err(bad(
                "ros2.domain_id",
                format!("{}: must be 0-232 (ROS_DOMAIN_ID)", r.domain_id),
            ));
        }
        name("ros2.node", &r.node)?;
        name("ros2.frame_id", &r.frame_id)?;
        for (key, v) in [("ros2.namespace", &r.namespace), ("ros2.topic", &r.topic)] {
            let ok = v.len() <= 128
                && v.split('/')
                    .filter(|p| !p.is_empty())
                    .all(|p| name(key, p).is_ok() && !p.starts_with(|c: char| c.is_ascii_digit()))
                && !v.contains("//")
                && (key != "ros2.topic" || !v.trim_matches('/').is_empty());
            if !ok {
                return Err(bad(
                    key,
                    format!("{v:?}: must be ROS names separated by '/' (\"imu/data\")"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_profile_is_off() {
        let c = OutputsConfig::default();
        assert_eq!(c.validate(), Ok(()));
        assert!(c.nmea0183.sinks().is_empty());
        assert!(c.tss1.sinks().is_empty());
        assert!(c.signalk.sinks().is_empty());
        assert!(!c.keelson.enabled);
        assert!(!c.ros2.enabled);
    }

    #[test]
    fn bad_values_name_their_key() {
        type Case = (fn(&mut OutputsConfig), &'static str);
        let cases: [Case; 7] = [
            (
                |c| c.nmea0183.talker = "he".into(),
                "outputs.nmea0183.talker",
            ),
            (|c| c.nmea0183.rot_hz = -1.0, "outputs.nmea0183.rot_hz"),
            (|c| c.tss1.rate_hz = f64::NAN, "outputs.tss1.rate_hz"),
            (|c| c.signalk.baud = 0, "outputs.signalk.baud"),
            (
                |c| c.keelson.entity_id = Some("a/b".into()),
                "outputs.keelson.entity_id",
            ),
            (|c| c.ros2.domain_id = 300, "outputs.ros2.domain_id"),
            (|c| c.ros2.topic = "imu//data".into(), "outputs.ros2.topic"),
        ];
        for (set, key) in cases {
            let mut c = OutputsConfig::default();
            set(&mut c);
            assert_eq!(c.validate().map_err(|e| e.key), Err(key.to_string()));
        }
    }
}
