//! The daemon's configuration: TOML at /etc/attituded/attituded.toml. The `Default` impls
//! here are the one source of the built-in defaults, and config/attituded.toml spells out
//! the same values key by key (a test holds the two together): loopback-only zenoh on
//! `DEFAULT_LISTEN`, multicast scouting off, the udev port names.
//!
//! `Config::resolve` is the daemon's path: read the file (or take the defaults), apply the
//! command-line flags, validate once. `Config::parse` deserialises and validates text alone
//! (unknown keys rejected, every key defaulted), for the demo and the tests. Errors name the
//! file, the dotted key and the reason; the binary exits with code 2 on any of them. A file is
//! read through a cap (`MAX_BYTES`), every numeric key has a physical range, and the zenoh
//! endpoints, key prefix and zenoh configuration file are checked with zenoh's own parsers
//! here, so that nothing in the file can fail later when the session is opened.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contract::{Keys, Topic, keys};
use crate::estimator::EstimatorConfig;
use crate::protocol::kvh::ImuFormat;
use crate::validate::abridged;

/// A section's refusal: the dotted key and why (`Config::validate` adds the file's name).
type Refusal = (String, String);

/// Where the service looks for its configuration by default.
pub const DEFAULT_PATH: &str = "/etc/attituded/attituded.toml";

mod filter_thread_section;
mod publish_section;
mod record_section;
mod serial_sections;
mod state_section;
mod zenoh_section;
pub use filter_thread_section::FilterThreadSection;
pub use publish_section::PublishSection;
pub use record_section::{RECORD_MAX_MIB, RecordSection};
use serial_sections::check_ports;
pub use serial_sections::{
    CompassSection, DEFAULT_GPSD, GnssSection, GnssSource, ImuSection, Parity, SerialConfig,
};
pub use state_section::StateSection;
pub use zenoh_section::{
    ATTITUDE_QUEUE_BATCHES, ATTITUDE_QUEUE_KEY, ZenohConfigError, ZenohMode, ZenohSection,
    zenoh_config,
};

/// The zenoh endpoint the daemon listens on by default, and the one `attituded monitor`
/// connects to by default: loopback only, zenoh's usual port.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The most a configuration file may hold, bytes; a larger one (or `/dev/zero`) is refused
/// after reading this much plus one byte.
pub const MAX_BYTES: u64 = 1024 * 1024;

/// The longest vehicle id, characters.
pub const MAX_VEHICLE_LEN: usize = 64;

/// The longest key prefix once the vehicle id is filled in, characters.
pub const MAX_KEY_PREFIX_LEN: usize = keys::MAX_PREFIX_LEN;

/// A `HOST:PORT` address (gpsd's): a host name or IP literal (IPv6 in brackets), a port
/// 1-65535.
fn validate_host_port(addr: &str) -> Result<(), String> {
    let shown = abridged(addr);
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| format!("{shown}: must be HOST:PORT, e.g. {DEFAULT_GPSD}"))?;
    let host = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    let host_ok = host.parse::<std::net::IpAddr>().is_ok()
        || (!host.is_empty()
            && host.len() <= 253
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.'));
    if !host_ok {
        return Err(format!(
            "{shown}: {host:?} is not a host name or IP address"
        ));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(format!("{shown}: port {port:?} must be 1-65535")),
    }
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The reason is in the message and not a `source()` too, so that a printer of the
    /// whole chain (`{:#}`) says it once.
    #[error("config {path}: {reason}")]
    Read {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error("config {path}: larger than the {cap_mib} MiB a configuration may be")]
    TooLarge { path: PathBuf, cap_mib: u64 },
    #[error("config {origin}: key `{key}`: {reason}")]
    Key {
        origin: String,
        key: String,
        reason: String,
    },
    #[error("config {origin}: {reason}")]
    Syntax { origin: String, reason: String },
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Vehicle id, used in the key prefix.
    pub vehicle: String,
    /// Log level filter when RUST_LOG is not set (tracing syntax: "info", "attituded=debug").
    pub log_level: String,
    pub imu: ImuSection,
    pub compass: CompassSection,
    pub gnss: GnssSection,
    pub estimator: EstimatorConfig,
    pub publish: PublishSection,
    pub zenoh: ZenohSection,
    pub filter_thread: FilterThreadSection,
    pub record: RecordSection,
    pub state: StateSection,
    /// The boat's other languages (NMEA 0183, TSS1, Signal K, Keelson, ROS 2): all off.
    pub outputs: crate::outputs::OutputsConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            vehicle: keys::DEFAULT_VEHICLE.into(),
            log_level: "info".into(),
            imu: ImuSection::default(),
            compass: CompassSection::default(),
            gnss: GnssSection::default(),
            estimator: EstimatorConfig::default(),
            publish: PublishSection::default(),
            zenoh: ZenohSection::default(),
            filter_thread: FilterThreadSection::default(),
            record: RecordSection::default(),
            state: StateSection::default(),
            outputs: crate::outputs::OutputsConfig::default(),
        }
    }
}

/// Command-line overrides (docs/interface.md §4.1).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    pub imu_port: Option<PathBuf>,
    pub imu_format: Option<ImuFormat>,
    pub imu_rate_hz: Option<f64>,
    pub compass_port: Option<PathBuf>,
    /// `--gnss-port`: source `serial` on this port.
    pub gnss_port: Option<PathBuf>,
    /// `--gpsd HOST:PORT`: source `gpsd` at this address.
    pub gpsd: Option<String>,
    /// `--no-gnss`: source `none`.
    pub no_gnss: bool,
    pub vehicle: Option<String>,
    pub latitude_deg: Option<f64>,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub no_multicast_scouting: bool,
    pub record_dir: Option<PathBuf>,
    pub state_dir: Option<PathBuf>,
    /// `--nmea-udp HOST:PORT`: NMEA 0183 out over UDP to this address.
    pub nmea_udp: Option<String>,
}

/// Where a daemon's configuration comes from.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a> {
    /// This file (`run --config FILE`).
    File(&'a Path),
    /// `DEFAULT_PATH` when it exists, else the built-in defaults.
    Installed,
}

impl Config {
    /// The configuration a daemon runs with: the file's (or the built-in defaults), the
    /// flags on top, validated once. Errors name the file, or "defaults", and "+ flags" when
    /// flags were given.
    pub fn resolve(source: Source<'_>, o: &Overrides) -> Result<Self, ConfigError> {
        let path = match source {
            Source::File(p) => Some(p),
            Source::Installed => Some(Path::new(DEFAULT_PATH)).filter(|p| p.exists()),
        };
        let (mut cfg, mut origin) = match path {
            Some(p) => {
                let origin = p.display().to_string();
                (Self::deserialize(&read_capped(p)?, &origin)?, origin)
            }
            None => (Self::default(), "defaults".to_string()),
        };
        cfg.apply(o);
        if *o != Overrides::default() {
            origin.push_str(" + flags");
        }
        cfg.validate(&origin)?;
        Ok(cfg)
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&read_capped(path)?, &path.display().to_string())
    }

    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg = Self::deserialize(text, origin)?;
        cfg.validate(origin)?;
        Ok(cfg)
    }

    /// What an offline replay takes from a daemon's file: its `[estimator]`, the IMU format
    /// and the compass corrections, each checked as the daemon checks it. The rest of the
    /// file (ports, zenoh, state) is read for its syntax only: it describes the boat's
    /// computer, not the capture.
    pub fn parse_replay_settings(
        text: &str,
        origin: &str,
    ) -> Result<crate::settings::ReplaySettings, ConfigError> {
        let cfg = Self::deserialize(text, origin)?;
        cfg.validate_estimation(origin)?;
        Ok(cfg.replay_settings())
    }

    /// Deserialises TOML text without checking the values.
    fn deserialize(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let de = toml::Deserializer::new(text);
        let cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            let reason = first_line(inner.message());
            if key == "." || key.is_empty() {
                ConfigError::Syntax {
                    origin: origin.to_string(),
                    // The parser's own lines: the place, the line quoted, a caret under the
                    // column, the reason (one line each, as a compiler says it).
                    reason: inner.to_string().trim_end().to_string(),
                }
            } else {
                ConfigError::Key {
                    origin: origin.to_string(),
                    key,
                    reason,
                }
            }
        })?;
        Ok(cfg)
    }

    /// Applies command-line flags to a configuration already checked, and checks the result.
    pub fn with_overrides(mut self, o: &Overrides, origin: &str) -> Result<Self, ConfigError> {
        self.apply(o);
        self.validate(origin)?;
        Ok(self)
    }

    /// Command-line flags on top of the file's values.
    fn apply(&mut self, o: &Overrides) {
        if let Some(p) = &o.imu_port {
            self.imu.port = p.clone();
        }
        if let Some(f) = o.imu_format {
            self.imu.format = f;
        }
        if let Some(r) = o.imu_rate_hz {
            self.estimator.imu_rate_hz = r;
        }
        if let Some(p) = &o.compass_port {
            self.compass.port = p.clone();
        }
        if let Some(p) = &o.gnss_port {
            self.gnss.source = GnssSource::Serial;
            self.gnss.port = p.clone();
        }
        if let Some(a) = &o.gpsd {
            self.gnss.source = GnssSource::Gpsd;
            self.gnss.gpsd = a.clone();
        }
        if o.no_gnss {
            self.gnss.source = GnssSource::None;
        }
        if let Some(v) = &o.vehicle {
            self.vehicle = v.clone();
        }
        if let Some(l) = o.latitude_deg {
            self.estimator.latitude_deg = Some(l);
        }
        if !o.listen.is_empty() {
            self.zenoh.listen = o.listen.clone();
        }
        if !o.connect.is_empty() {
            self.zenoh.connect = o.connect.clone();
        }
        if o.no_multicast_scouting {
            self.zenoh.multicast_scouting = Some(false);
        }
        if let Some(d) = &o.record_dir {
            self.record.dir = Some(d.clone());
        }
        if let Some(d) = &o.state_dir {
            self.state.dir = Some(d.clone());
        }
        if let Some(a) = &o.nmea_udp {
            self.outputs.nmea0183.udp = Some(a.clone());
        }
    }

    /// What the offline replay needs to compute exactly what this daemon computes.
    pub fn replay_settings(&self) -> crate::settings::ReplaySettings {
        crate::settings::ReplaySettings {
            imu_format: self.imu.format,
            compass_deviation_deg: self.compass.deviation_deg,
            compass_declination_deg: self.compass.declination_deg,
            compass_source: self.compass.source.clone(),
            compass_failover_s: self.compass.failover_s,
            gnss_receiver: self.gnss.receiver.clone(),
            gnss_heading_offset_deg: self.gnss.heading_offset_deg,
            gnss_heading_std_deg: self.gnss.heading_std_deg,
            gnss_heading_latency_s: self.gnss.heading_latency_s,
            estimator: self.estimator.clone(),
        }
    }

    /// The key prefix with the vehicle id filled in.
    pub fn key_prefix(&self) -> String {
        keys::prefix(&self.publish.key_prefix, &self.vehicle)
    }

    /// The serial line settings of stream `port`: its section's.
    pub fn serial(&self, port: crate::stream::Port) -> SerialConfig {
        use crate::stream::Port;
        match port {
            Port::Imu => self.imu.serial(),
            Port::Compass => self.compass.serial(),
            Port::Gnss => self.gnss.serial(),
        }
    }

    /// The keys the estimate depends on (what a replay takes): the compass corrections and
    /// `[estimator]`.
    fn validate_estimation(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| ConfigError::Key {
            origin: origin.to_string(),
            key: key.to_string(),
            reason,
        };
        for (k, v) in [
            ("compass.deviation_deg", Some(self.compass.deviation_deg)),
            ("compass.declination_deg", self.compass.declination_deg),
            ("gnss.heading_offset_deg", self.gnss.heading_offset_deg),
        ] {
            let Some(v) = v else { continue };
            if !(v.is_finite() && v.abs() <= 180.0) {
                return Err(bad(k, format!("{v}: must be in [-180, 180]")));
            }
        }
        if let Some(a) = &self.compass.source {
            crate::settings::check_source_address(a).map_err(|r| bad("compass.source", r))?;
        }
        self.replay_settings()
            .antenna_heading()
            .check()
            .map_err(|(field, reason)| bad(&format!("gnss.heading_{field}"), reason))?;
        crate::settings::check_failover_s(self.compass.failover_s)
            .map_err(|r| bad("compass.failover_s", r))?;
        if let Some(r) = &self.gnss.receiver {
            crate::settings::check_receiver_name(r).map_err(|r| bad("gnss.receiver", r))?;
        }
        self.estimator.validate().map_err(|e| {
            bad(
                &format!("estimator.{}", e.key),
                format!("{}: {}", e.value, e.rule),
            )
        })
    }

    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| ConfigError::Key {
            origin: origin.to_string(),
            key: key.to_string(),
            reason,
        };
        let n = self.vehicle.chars().count();
        if !(1..=MAX_VEHICLE_LEN).contains(&n) {
            return Err(bad(
                "vehicle",
                format!(
                    "{} ({n} characters): must be 1-{MAX_VEHICLE_LEN} characters",
                    abridged(&self.vehicle)
                ),
            ));
        }
        if !self
            .vehicle
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                "vehicle",
                format!("{:?}: use letters, digits, '_' or '-'", self.vehicle),
            ));
        }
        validate_key_prefix(&self.key_prefix())
            .map_err(|reason| bad("publish.key_prefix", reason))?;
        if self.log_level.len() > 1024 {
            return Err(bad(
                "log_level",
                format!("{}: at most 1024 characters", abridged(&self.log_level)),
            ));
        }
        if tracing_subscriber::EnvFilter::try_new(&self.log_level).is_err() {
            return Err(bad(
                "log_level",
                format!("{:?} is not a tracing filter", self.log_level),
            ));
        }
        check_ports(&self.imu, &self.compass, &self.gnss).map_err(|(k, r)| bad(&k, r))?;
        let frame_bits = self.imu.format.frame_len() as f64 * 10.0;
        if self.estimator.imu_rate_hz * frame_bits > self.imu.baud as f64 {
            return Err(bad(
                "imu.baud",
                format!(
                    "{} baud cannot carry {} Hz of {}-byte frames (needs {})",
                    self.imu.baud,
                    self.estimator.imu_rate_hz,
                    self.imu.format.frame_len(),
                    (self.estimator.imu_rate_hz * frame_bits).ceil()
                ),
            ));
        }
        self.validate_estimation(origin)?;
        self.publish.check().map_err(|(k, r)| bad(&k, r))?;
        self.validate_outputs(origin)?;
        self.zenoh.check().map_err(|(k, r)| bad(&k, r))?;
        self.record.check().map_err(|(k, r)| bad(&k, r))?;
        self.state.check().map_err(|(k, r)| bad(&k, r))?;
        self.filter_thread.check().map_err(|(k, r)| bad(&k, r))?;
        Ok(())
    }
}

/// A file's text, read through the `MAX_BYTES` cap.
fn read_capped(path: &Path) -> Result<String, ConfigError> {
    let read_err = |reason| ConfigError::Read {
        path: path.to_path_buf(),
        reason,
    };
    use crate::daemon::plumbing::files::CappedReadError;
    let bytes =
        crate::daemon::plumbing::files::read_capped(path, MAX_BYTES).map_err(|e| match e {
            CappedReadError::TooLarge { .. } => ConfigError::TooLarge {
                path: path.to_path_buf(),
                cap_mib: MAX_BYTES / (1024 * 1024),
            },
            CappedReadError::Io(e) => read_err(e),
        })?;
    String::from_utf8(bytes)
        .map_err(|e| read_err(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

/// A key prefix is a plain zenoh key expression: no empty chunk, no wildcard, no DSL
/// character, and canonical for zenoh's own parser (the publishers' keys are the prefix and
/// one more chunk).
fn validate_key_prefix(prefix: &str) -> Result<(), String> {
    keys::check_prefix(prefix).map_err(|e| e.to_string())?;
    let attitude = Keys::new(prefix).topic(Topic::Attitude);
    for key in [prefix.to_string(), attitude] {
        if let Err(e) = zenoh::key_expr::KeyExpr::try_from(key) {
            return Err(format!(
                "{} is not a zenoh key expression: {e}",
                abridged(prefix)
            ));
        }
    }
    Ok(())
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or(s).trim().to_string()
}

impl Config {
    /// `[outputs]`: the profiles' own checks, then every sink's address.
    fn validate_outputs(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: String, reason: String| ConfigError::Key {
            origin: origin.to_string(),
            key,
            reason,
        };
        let o = &self.outputs;
        o.validate().map_err(|e| bad(e.key, e.reason))?;
        for (name, sinks) in [
            ("nmea0183", o.nmea0183.sinks()),
            ("tss1", o.tss1.sinks()),
            ("signalk", o.signalk.sinks()),
        ] {
            for (field, addr) in [("udp", &sinks.udp), ("tcp_listen", &sinks.tcp_listen)] {
                if let Some(a) = addr {
                    validate_host_port(a).map_err(|r| bad(format!("outputs.{name}.{field}"), r))?;
                }
            }
            if sinks
                .serial
                .as_ref()
                .is_some_and(|p| p.as_os_str().is_empty())
            {
                return Err(bad(
                    format!("outputs.{name}.serial"),
                    "must not be empty".into(),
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
    fn empty_file_is_all_defaults() {
        let c = Config::parse("", "t").unwrap();
        assert_eq!(c, Config::default());
        assert_eq!(c.key_prefix(), "umv/umv1/nav");
    }

    /// Every leaf of a TOML table by dotted key.
    fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => leaves(&key, inner, out),
                _ => out.push((key, v.clone())),
            }
        }
    }

    fn leaves_of(t: &toml::Table) -> Vec<(String, toml::Value)> {
        let mut out = Vec::new();
        leaves("", t, &mut out);
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// The shipped file documents the built-in defaults: the same keys, the same values (a
    /// key whose default is "unset" is only a comment there), so the two cannot drift apart.
    #[test]
    fn the_shipped_deviation_seed_example_parses_as_a_seed() {
        let text = include_str!("../../../config/attituded.toml");
        let line = text
            .lines()
            .find(|l| l.starts_with("# deviation_seed = "))
            .unwrap();
        let uncommented = text.replace(line, &line[2..]);
        let cfg = Config::parse(&uncommented, "example").unwrap();
        let seed = cfg.estimator.deviation_seed.unwrap();
        assert_eq!((seed.b_deg, seed.c_deg, seed.lag_s), (0.5, -0.3, 0.1));
        assert_eq!(seed.a_deg, None);
    }

    #[test]
    fn shipped_file_says_the_built_in_defaults_key_by_key() {
        let text = include_str!("../../../config/attituded.toml");
        let file: toml::Table = text.parse().unwrap();
        let defaults = toml::Table::try_from(Config::default()).unwrap();
        let (file, defaults) = (leaves_of(&file), leaves_of(&defaults));
        let keys = |l: &[(String, toml::Value)]| l.iter().map(|(k, _)| k.clone()).collect();
        let (fk, dk): (Vec<String>, Vec<String>) = (keys(&file), keys(&defaults));
        assert_eq!(fk, dk, "keys in config/attituded.toml vs the defaults");
        for ((key, f), (_, d)) in file.iter().zip(&defaults) {
            // 1 and 1.0 are the same number in the file.
            let same = match (f, d) {
                (toml::Value::Integer(i), toml::Value::Float(x))
                | (toml::Value::Float(x), toml::Value::Integer(i)) => *i as f64 == *x,
                _ => f == d,
            };
            assert!(same, "`{key}`: the file says {f}, the default is {d}");
        }
        assert_eq!(
            Config::parse(text, "config/attituded.toml").unwrap(),
            Config::default()
        );
    }

    #[test]
    fn resolve_reads_the_file_applies_the_flags_and_says_a_missing_file_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.toml");
        std::fs::write(&path, "vehicle = \"boat\"\n").unwrap();
        let o = Overrides {
            imu_port: Some("/dev/pts/9".into()),
            ..Overrides::default()
        };
        let c = Config::resolve(Source::File(&path), &o).unwrap();
        assert_eq!(c.key_prefix(), "umv/boat/nav");
        assert_eq!(c.imu.port, PathBuf::from("/dev/pts/9"));
        let bad = Overrides {
            latitude_deg: Some(91.0),
            ..Overrides::default()
        };
        let err = Config::resolve(Source::File(&path), &bad).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains(" + flags: key `estimator.latitude_deg`"),
            "{msg}"
        );
        let missing = dir.path().join("none.toml");
        let err = Config::resolve(Source::File(&missing), &Overrides::default()).unwrap_err();
        let chain = format!("{:#}", anyhow::Error::from(err));
        assert_eq!(chain.matches("os error 2").count(), 1, "{chain}");
        assert!(chain.contains("none.toml"), "{chain}");
    }

    /// Every `[estimator]` key of a daemon's file reaches the replay, gravity included.
    #[test]
    fn every_estimator_key_of_a_daemon_file_reaches_the_replay() {
        // Every leaf moved off its default (enums to their other value).
        let mut est = toml::Table::try_from(EstimatorConfig::default()).unwrap();
        fn nudge(t: &mut toml::Table) {
            for (_, v) in t.iter_mut() {
                match v {
                    toml::Value::Table(inner) => nudge(inner),
                    toml::Value::Float(x) => *x = *x * 1.001 + 0.001,
                    toml::Value::Array(a) => a
                        .iter_mut()
                        .for_each(|x| *x = toml::Value::Float(x.as_float().unwrap() + 0.1)),
                    toml::Value::String(s) => {
                        *s = match s.as_str() {
                            "rate" => "delta_angle",
                            "rad" => "deg",
                            "wave_model" => "complementary",
                            "report" => "ins",
                            "ins" => "report",
                            other => panic!("no other value known for {other:?}"),
                        }
                        .into()
                    }
                    toml::Value::Boolean(b) => *b = !*b,
                    other => panic!("a new kind of key: {other:?}"),
                }
            }
        }
        nudge(&mut est);
        // An empty list has no leaf to nudge: the heave's output points get one.
        if let Some(toml::Value::Table(h)) = est.get_mut("heave") {
            let point = toml::Value::Array(vec![1.0.into(), 0.5.into(), 2.0.into()]);
            h.insert("points_m".into(), toml::Value::Array(vec![point]));
        }
        est.insert("latitude_deg".into(), 12.5.into());
        est.insert("speed_mps".into(), 2.5.into());
        let mut file = toml::Table::new();
        file.insert("vehicle".into(), "boat".into());
        file.insert("estimator".into(), est.clone().into());
        let mut compass = toml::Table::new();
        compass.insert("deviation_deg".into(), 1.5.into());
        compass.insert("declination_deg".into(), (-2.5).into());
        file.insert("compass".into(), compass.into());
        let mut imu = toml::Table::new();
        imu.insert("format".into(), "c".into());
        file.insert("imu".into(), imu.into());
        let text = toml::to_string(&file).unwrap();
        let s = Config::parse_replay_settings(&text, "boat.toml").unwrap();
        let want: EstimatorConfig = est.clone().try_into().unwrap();
        assert_eq!(s.estimator, want);
        let defaults = leaves_of(&toml::Table::try_from(EstimatorConfig::default()).unwrap());
        let got = leaves_of(&toml::Table::try_from(s.estimator.clone()).unwrap());
        for (key, d) in &defaults {
            let g = got.iter().find(|(k, _)| k == key).map(|(_, v)| v);
            assert!(g.is_some_and(|g| g != d), "`estimator.{key}` did not reach");
        }
        assert!(got.iter().any(|(k, _)| k == "gravity_mps2"));
        assert_eq!(s.estimator.gravity_mps2, 9.80665 * 1.001 + 0.001);
        assert_eq!(s.imu_format, ImuFormat::C);
        assert_eq!(s.compass_deviation_deg, 1.5);
        assert_eq!(s.compass_declination_deg, Some(-2.5));
        // The daemon's own check, on the keys the replay takes.
        let err = Config::parse_replay_settings("[estimator]\ngravity_mps2 = 1.0", "b.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("`estimator.gravity_mps2`"), "{err}");
        // The boat's computer (ports, zenoh) is not the replay's to check.
        let s = Config::parse_replay_settings(
            "[zenoh]\nconfig_file = \"/nonexistent/zenoh.json5\"",
            "b.toml",
        )
        .unwrap();
        assert_eq!(s.estimator, EstimatorConfig::default());
    }

    #[test]
    fn bad_files_name_key_and_reason() {
        let table = [
            ("vehicle = 3", "vehicle", "invalid type"),
            ("[imu]\nbaud = 12", "imu.baud", "12 is not a serial speed"),
            ("[imu]\nbuad = 9600", "imu.buad", "unknown field `buad`"),
            ("[imu]\nformat = \"b\"", "imu.format", "unknown variant `b`"),
            ("[imu]\nbaud = 115200", "imu.baud", "cannot carry 1000 Hz"),
            (
                "[compass]\nparity = \"mark\"",
                "compass.parity",
                "unknown variant",
            ),
            (
                "[estimator]\nlatitude_deg = 91.0",
                "estimator.latitude_deg",
                "must be in [-90, 90]",
            ),
            (
                "[estimator.noise]\ngyro_arw_deg_rt_h = -1.0",
                "estimator.noise.gyro_arw_deg_rt_h",
                "finite and > 0",
            ),
            (
                "[publish]\nattitude_rate_hz = 0",
                "publish.attitude_rate_hz",
                "must be in [0.01, 10000]",
            ),
            (
                "[publish]\nkey_prefix = \"umv/*/nav\"",
                "publish.key_prefix",
                "not a plain zenoh key",
            ),
            (
                "[zenoh]\nlisten = [\"127.0.0.1:7447\"]",
                "zenoh.listen",
                "not a zenoh endpoint",
            ),
            (
                "[zenoh]\nmode = \"server\"",
                "zenoh.mode",
                "unknown variant",
            ),
            (
                "[filter_thread]\nrealtime_priority = 120",
                "filter_thread.realtime_priority",
                "1-99",
            ),
            ("bogus = true", "bogus", "unknown field"),
            (
                "[state]\ndirectory = \"/x\"",
                "state.directory",
                "unknown field",
            ),
            (
                "[state]\nmax_age_h = 0",
                "state.max_age_h",
                "must be in (0, 8760]",
            ),
            (
                "[state]\nwrite_interval_s = 0.5",
                "state.write_interval_s",
                "must be in [1, 3600]",
            ),
            (
                "[state]\nturn_on_repeatability_dps = -1",
                "state.turn_on_repeatability_dps",
                "[0, 10]",
            ),
            (
                "[estimator]\nimu_rate_hz = 1e-300",
                "estimator.imu_rate_hz",
                "[1, 10000] Hz",
            ),
            (
                "[imu]\nreopen_interval_s = 1e-9",
                "imu.reopen_interval_s",
                "[0.1, 3600] s",
            ),
            (
                "[compass]\nsilence_timeout_s = 1e-9",
                "compass.silence_timeout_s",
                "[0.05, 3600] s",
            ),
            (
                "[compass]\nsource = \"$HEHDT\"",
                "compass.source",
                "2-8 letters",
            ),
            (
                "[compass]\nfailover_s = -1",
                "compass.failover_s",
                "(0, 600] s",
            ),
            (
                "[gnss]\nreceiver = \"/dev/ttyUSB0\"",
                "gnss.receiver",
                "1-8 letters",
            ),
            (
                "[zenoh]\nlisten = [\"tcp/0.0.0.0:99999\"]",
                "zenoh.listen",
                "port 99999",
            ),
            (
                "[zenoh]\nconnect = [\"tcp/10.0.0.1\"]",
                "zenoh.connect",
                "host:port",
            ),
            (
                "[zenoh]\nlisten = [\"udp/0.0.0.0:7447\"]",
                "zenoh.listen",
                "protocol",
            ),
            (
                "[publish]\nkey_prefix = \"umv//{vehicle}/nav\"",
                "publish.key_prefix",
                "empty chunk",
            ),
            (
                "[zenoh]\nconfig_file = \"/nonexistent/zenoh.json5\"",
                "zenoh.config_file",
                "/nonexistent/zenoh.json5",
            ),
            (
                "[publish]\nstatus_rate_hz = 1e-300",
                "publish.status_rate_hz",
                "[0.01, 10000] Hz",
            ),
            (
                "[record]\nsegment_mib = 100000000000",
                "record.segment_mib",
                "1-1048576",
            ),
            (
                "[filter_thread]\ncpu = 100000",
                "filter_thread.cpu",
                "0-1023",
            ),
            (
                "[estimator]\nlever_arm_m = [1e9, 0, 0]",
                "estimator.lever_arm_m",
                "[-50, 50] m",
            ),
            (
                "[estimator]\ngravity_mps2 = 1e-9",
                "estimator.gravity_mps2",
                "[9.7, 9.9]",
            ),
            (
                "[estimator.noise]\ncompass_noise_std_deg = 1e9",
                "estimator.noise.compass_noise_std_deg",
                "(0, 180]",
            ),
            (
                "log_level = \"info\"\n[state]\ndir = \"\"",
                "state.dir",
                "empty",
            ),
            (
                "[gnss]\nheading_std_deg = 0.0",
                "gnss.heading_std_deg",
                "(0, 180]",
            ),
            (
                "[gnss]\nheading_latency_s = 5.0",
                "gnss.heading_latency_s",
                "[0, 2]",
            ),
        ];
        let long_vehicle = format!("vehicle = \"{}\"", "v".repeat(100_000));
        let err = Config::parse(&long_vehicle, "test.toml").unwrap_err();
        assert!(err.to_string().contains("`vehicle`"), "{err}");
        assert!(err.to_string().contains("1-64 characters"), "{err}");
        assert!(
            err.to_string().len() < 300,
            "the error quotes 100 000 characters"
        );
        for (text, key, reason) in table {
            let err = Config::parse(text, "test.toml").unwrap_err();
            let msg = err.to_string();
            assert!(msg.starts_with("config test.toml: "), "{text:?}: {msg}");
            assert!(
                msg.contains(&format!("`{key}`")) || matches!(err, ConfigError::Syntax { .. }),
                "{text:?}: {msg}"
            );
            assert!(msg.contains(reason), "{text:?}: {msg}");
        }
    }

    /// Values no installation can have, which the file used to take and the filter then
    /// trusted (a 400° constant deviation gave yaw 40° off while `converged`).
    #[test]
    fn absurd_seeds_and_unbounded_limits_are_refused_by_key() {
        let std = "std = { b_deg = 0.5, c_deg = 0.5, lag_s = 0.05 }";
        let seed = |fields: &str| format!("[estimator]\ndeviation_seed = {{ {fields} }}");
        let table = [
            (
                seed(&format!("b_deg = nan, c_deg = 0, lag_s = 0.1, {std}")),
                "estimator.deviation_seed.b_deg",
                "[-20, 20] deg",
            ),
            (
                seed(
                    "b_deg = 0, c_deg = 0, lag_s = 0.1, std = { b_deg = inf, c_deg = 0.5, lag_s = 0.05 }",
                ),
                "estimator.deviation_seed.std.b_deg",
                "(0, 20] deg",
            ),
            (
                seed(
                    "b_deg = 0, c_deg = 0, lag_s = 0.1, std = { b_deg = 0.5, c_deg = 0, lag_s = 0.05 }",
                ),
                "estimator.deviation_seed.std.c_deg",
                "(0, 20] deg",
            ),
            (
                seed(
                    "b_deg = 0, c_deg = 0, lag_s = 0.1, std = { b_deg = 0.5, c_deg = 0.5, lag_s = 0 }",
                ),
                "estimator.deviation_seed.std.lag_s",
                "(0, 1] s",
            ),
            (
                seed(&format!("b_deg = 0, c_deg = 0, lag_s = -1, {std}")),
                "estimator.deviation_seed.lag_s",
                "[0, 1] s",
            ),
            (
                seed(&format!("b_deg = 0, c_deg = 0, lag_s = 1e6, {std}")),
                "estimator.deviation_seed.lag_s",
                "[0, 1] s",
            ),
            (
                seed(
                    "a_deg = 400, b_deg = 0, c_deg = 0, lag_s = 0.1, std = { a_deg = 1, b_deg = 0.5, c_deg = 0.5, lag_s = 0.05 }",
                ),
                "estimator.deviation_seed.a_deg",
                "[-20, 20] deg",
            ),
            (
                seed(&format!(
                    "a_deg = 2, b_deg = 0, c_deg = 0, lag_s = 0.1, {std}"
                )),
                "estimator.deviation_seed.std.a_deg",
                "given with a_deg",
            ),
            (
                seed(
                    "b_deg = 0, c_deg = 0, lag_s = 0.1, std = { a_deg = 1, b_deg = 0.5, c_deg = 0.5, lag_s = 0.05 }",
                ),
                "estimator.deviation_seed.std.a_deg",
                "given with a_deg",
            ),
            (
                seed(&format!(
                    "b_deg = 0, c_deg = 0, lag_s = 0.1, d_deg = 3, {std}"
                )),
                "estimator.deviation_seed.d_deg",
                "unknown field `d_deg`",
            ),
            (
                "[estimator.plausibility]\ngyro_range_dps = 1e300".to_string(),
                "estimator.plausibility.gyro_range_dps",
                "(0, 10000] deg/s",
            ),
            (
                "[estimator.plausibility]\naccel_range_g = 1e300".to_string(),
                "estimator.plausibility.accel_range_g",
                "(0, 100] g",
            ),
            (
                "[estimator.plausibility]\nstep_floor_dps = 1e300".to_string(),
                "estimator.plausibility.step_floor_dps",
                "(0, 1000] deg/s",
            ),
            (
                "[estimator.plausibility]\nmax_angular_accel_dps2 = 1e300".to_string(),
                "estimator.plausibility.max_angular_accel_dps2",
                "(0, 1e6] deg/s²",
            ),
            (
                "[estimator.plausibility]\nstep_accept_after_s = 1e300".to_string(),
                "estimator.plausibility.step_accept_after_s",
                "(0, 10] s",
            ),
            (
                "[estimator.plausibility]\ngnss_max_speed_mps = 1e300".to_string(),
                "estimator.plausibility.gnss_max_speed_mps",
                "(0, 100] m/s",
            ),
            (
                "[estimator.plausibility]\ngnss_max_accel_mps2 = 0".to_string(),
                "estimator.plausibility.gnss_max_accel_mps2",
                "finite and > 0",
            ),
            (
                "[gnss]\nsource = \"gpsd\"\nbaud = 0".to_string(),
                "gnss.baud",
                "not a serial speed",
            ),
        ];
        for (text, key, reason) in &table {
            let err = Config::parse(text, "test.toml").unwrap_err();
            let msg = err.to_string();
            assert!(msg.contains(&format!("`{key}`")), "{text:?}: {msg}");
            assert!(msg.contains(reason), "{text:?}: {msg}");
        }
        // The bounds themselves are taken.
        let fine = seed(
            "a_deg = -20, b_deg = 20, c_deg = 0, lag_s = 1, std = { a_deg = 20, b_deg = 20, c_deg = 0.01, lag_s = 1 }",
        );
        Config::parse(&fine, "test.toml").unwrap();
    }

    #[test]
    fn state_dir_is_the_configured_one_else_systemds() {
        use std::ffi::OsStr;
        let mut s = StateSection::default();
        assert_eq!(s.resolve_dir(None), None);
        assert_eq!(
            s.resolve_dir(Some(OsStr::new("/var/lib/attituded"))),
            Some(PathBuf::from("/var/lib/attituded"))
        );
        assert_eq!(
            s.resolve_dir(Some(OsStr::new("/var/lib/a:/var/lib/b"))),
            Some(PathBuf::from("/var/lib/a"))
        );
        assert_eq!(s.resolve_dir(Some(OsStr::new(""))), None);
        s.dir = Some("/srv/state".into());
        assert_eq!(
            s.resolve_dir(Some(OsStr::new("/var/lib/attituded"))),
            Some(PathBuf::from("/srv/state"))
        );
    }

    #[test]
    fn an_endless_file_is_refused_at_the_cap() {
        let err = Config::load(Path::new("/dev/zero")).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, ConfigError::TooLarge { .. }), "{msg}");
        assert!(msg.contains("/dev/zero") && msg.contains("1 MiB"), "{msg}");
        // The zenoh file named by the configuration goes through the same cap.
        let err = Config::parse("[zenoh]\nconfig_file = \"/dev/zero\"", "t.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("`zenoh.config_file`"), "{msg}");
        assert!(msg.contains("/dev/zero: larger than 1 MiB"), "{msg}");
    }

    #[test]
    fn output_formats_are_known_named_once_and_not_empty() {
        let c = Config::parse("[publish]\nformats = [\"json\"]", "x.toml").unwrap();
        assert_eq!(c.publish.formats, ["json"]);
        for (text, says) in [
            (
                "formats = [\"nmea0183\"]",
                "`nmea0183`: no such output format (known: json)",
            ),
            ("formats = []", "empty: at least one output format"),
            ("formats = [\"json\", \"json\"]", "`json` is listed twice"),
        ] {
            let err = Config::parse(&format!("[publish]\n{text}"), "x.toml")
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("config x.toml: key `publish.formats`: ") && err.contains(says),
                "{text}: {err}"
            );
        }
    }

    #[test]
    fn syntax_error_is_reported() {
        let err = Config::parse("[imu\nbaud = 1", "x.toml").unwrap_err();
        assert!(matches!(err, ConfigError::Syntax { .. }), "{err}");
        assert!(err.to_string().starts_with("config x.toml: "));
    }

    /// The parser's diagnostic keeps its lines: the line quoted with a caret under the column
    /// (it was flattened onto one line, the caret under nothing).
    #[test]
    fn a_syntax_error_quotes_the_line_with_a_caret_under_the_column() {
        let err = Config::parse("[imu]\nport = \"/dev/x\nbaud = 5\n", "x.toml").unwrap_err();
        let text = err.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines[0].starts_with("config x.toml: TOML parse error at line 2, column 15"),
            "{text}"
        );
        let quoted = lines
            .iter()
            .position(|l| l.starts_with("2 | port = \"/dev/x"))
            .unwrap();
        let caret = lines[quoted + 1];
        assert_eq!(caret.find('^'), Some("2 | ".len() + 14), "{text}");
        assert!(text.contains("invalid basic string"), "{text}");
    }

    #[test]
    fn flags_override_the_file() {
        let c = Config::parse(
            "vehicle = \"boat\"\n[zenoh]\nlisten = [\"tcp/0.0.0.0:7447\"]",
            "t",
        )
        .unwrap();
        let o = Overrides {
            imu_port: Some("/dev/pts/9".into()),
            vehicle: Some("umv7".into()),
            latitude_deg: Some(35.0),
            listen: vec!["tcp/127.0.0.1:7999".into()],
            no_multicast_scouting: true,
            ..Overrides::default()
        };
        let c = c.with_overrides(&o, "t").unwrap();
        assert_eq!(c.imu.port, PathBuf::from("/dev/pts/9"));
        assert_eq!(c.key_prefix(), "umv/umv7/nav");
        assert_eq!(c.estimator.latitude_deg, Some(35.0));
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:7999".to_string()]);
        assert_eq!(c.zenoh.multicast_scouting, Some(false));
        assert_eq!(c.state.dir, None);
        let c = c
            .with_overrides(
                &Overrides {
                    state_dir: Some("/tmp/st".into()),
                    ..Overrides::default()
                },
                "t",
            )
            .unwrap();
        assert_eq!(c.state.dir, Some(PathBuf::from("/tmp/st")));
        let bad = Overrides {
            latitude_deg: Some(f64::NAN),
            ..Overrides::default()
        };
        assert!(Config::default().with_overrides(&bad, "flags").is_err());
    }

    #[test]
    fn a_gyro_bias_rate_below_1_hz_is_refused_in_words_of_its_own() {
        let err = Config::parse("[publish]\ngyro_bias_rate_hz = 0.5", "t")
            .unwrap_err()
            .to_string();
        assert!(err.contains("publish.gyro_bias_rate_hz"), "{err}");
        assert!(err.contains("0.5: must be at least 1 Hz"), "{err}");
        assert!(err.contains("docs/interface.md"), "{err}");
    }

    #[test]
    fn record_sizes_are_range_checked_and_never_wrap() {
        // 2^44 MiB times 2^20 is 2^64: the byte count used to wrap to 0.
        let huge = "[record]\nsegment_mib = 17592186044416\nmax_mib = 17592186044416";
        let err = Config::parse(huge, "t").unwrap_err().to_string();
        assert!(err.contains("record.segment_mib"), "{err}");
        assert!(err.contains("1-1048576"), "{err}");
        let err = Config::parse("[record]\nsegment_mib = 64\nmax_mib = 2000000", "t")
            .unwrap_err()
            .to_string();
        assert!(err.contains("record.max_mib"), "{err}");
        let err = Config::parse("[record]\nsegment_mib = 0", "t")
            .unwrap_err()
            .to_string();
        assert!(err.contains("record.segment_mib"), "{err}");
        let err = Config::parse("[record]\nsegment_mib = 64\nmax_mib = 32", "t")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("record.max_mib") && err.contains(">= segment_mib"),
            "{err}"
        );
        let c = Config::parse("[record]\nsegment_mib = 1048576\nmax_mib = 1048576", "t").unwrap();
        assert_eq!(c.record.segment_bytes(), 1 << 40);
        assert_eq!(c.record.max_bytes(), 1 << 40);
        // Even unchecked values never wrap.
        let r = RecordSection {
            segment_mib: u64::MAX,
            max_mib: u64::MAX,
            dir: None,
            mcap: true,
        };
        assert_eq!(r.segment_bytes(), u64::MAX);
    }
}
