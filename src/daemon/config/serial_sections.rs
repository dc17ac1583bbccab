//! `[imu]`, `[compass]` and `[gnss]`: the serial ports (their line settings and timeouts)
//! and the GNSS source, with the checks they get.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{Refusal, validate_host_port};
use crate::estimator::AntennaHeading;
use crate::protocol::compass::CompassCorrection;
use crate::protocol::kvh::ImuFormat;

/// Serial line parity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parity {
    #[default]
    None,
    Odd,
    Even,
}

/// Serial line settings of one port, as the serial task uses them.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialConfig {
    /// Device path (a udev symlink such as /dev/umv-imu, or a pseudo-terminal).
    pub port: PathBuf,
    pub baud: u32,
    pub parity: Parity,
    pub data_bits: u8,
    pub stop_bits: u8,
    /// No bytes for this long marks the port lost and reopens it, s.
    pub silence_timeout_s: f64,
    /// Wait between reopen attempts, s (gpsd reopens every 2 s).
    pub reopen_interval_s: f64,
}

/// `[imu]`: the gyro/accelerometer unit's port and frame format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSection {
    pub port: PathBuf,
    pub baud: u32,
    pub parity: Parity,
    pub data_bits: u8,
    pub stop_bits: u8,
    pub silence_timeout_s: f64,
    pub reopen_interval_s: f64,
    pub format: ImuFormat,
}

impl Default for ImuSection {
    fn default() -> Self {
        Self {
            port: PathBuf::from("/dev/umv-imu"),
            baud: 921_600,
            parity: Parity::None,
            data_bits: 8,
            stop_bits: 1,
            silence_timeout_s: 1.0,
            reopen_interval_s: 2.0,
            format: ImuFormat::A,
        }
    }
}

/// `[compass]`: the NMEA compass's port and the corrections for empty sentence fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompassSection {
    pub port: PathBuf,
    pub baud: u32,
    pub parity: Parity,
    pub data_bits: u8,
    pub stop_bits: u8,
    pub silence_timeout_s: f64,
    pub reopen_interval_s: f64,
    /// Deviation used when a sentence gives none, deg (E positive).
    pub deviation_deg: f64,
    /// Declination used when a sentence gives no variation and the GNSS receiver none (stated
    /// or by the World Magnetic Model), deg (E positive); unset: none.
    pub declination_deg: Option<f64>,
    /// The only heading source used, by its sentence address (`HEHDT`, `GPTHS`, `PASHR`);
    /// unset: the first valid one (docs/wire-formats.md §2.7).
    pub source: Option<String>,
    /// Silence of the heading source in use before another takes over, s.
    pub failover_s: f64,
}

impl Default for CompassSection {
    fn default() -> Self {
        Self {
            port: PathBuf::from("/dev/umv-compass"),
            baud: 4800,
            parity: Parity::None,
            data_bits: 8,
            stop_bits: 1,
            silence_timeout_s: 5.0,
            reopen_interval_s: 2.0,
            deviation_deg: 0.0,
            declination_deg: None,
            source: None,
            failover_s: crate::pipeline::DEFAULT_FAILOVER_S,
        }
    }
}

/// Where the GNSS receiver's reports come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GnssSource {
    /// gpsd's JSON reports over TCP (`gnss.gpsd`): what a Linux boat already runs.
    #[default]
    Gpsd,
    /// NMEA 0183 sentences on a serial port (`gnss.port`).
    Serial,
    /// No GNSS: the filter runs unaided (the configured speed, if any).
    None,
}

impl GnssSource {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Gpsd => "gpsd",
            Self::Serial => "serial",
            Self::None => "none",
        }
    }
}

/// gpsd's usual address: the local daemon, its registered port.
pub const DEFAULT_GPSD: &str = "127.0.0.1:2947";

/// `[gnss]`: the GNSS receiver, read through gpsd (the default) or on its own serial port.
/// Optional: the daemon is ready without it, and the filter is aided while it reports a fix.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GnssSection {
    pub source: GnssSource,
    /// gpsd's address, `HOST:PORT` (source `gpsd`).
    pub gpsd: String,
    /// The receiver's serial port and line settings (source `serial`).
    pub port: PathBuf,
    pub baud: u32,
    pub parity: Parity,
    pub data_bits: u8,
    pub stop_bits: u8,
    /// No bytes for this long marks the source lost and reconnects it, s (gpsd sends a TPV
    /// every epoch, 1-10 Hz).
    pub silence_timeout_s: f64,
    pub reopen_interval_s: f64,
    /// The only receiver used where the stream carries several: a talker (`GN`) or the end
    /// of gpsd's device name (`ttyUSB0`); unset: the first with a valid fix
    /// (docs/wire-formats.md §3.7).
    pub receiver: Option<String>,
    /// A dual-antenna receiver's true headings on this stream (HDT, THS, `$PASHR`; gpsd's
    /// ATT) are heading sources, with this added (the antenna baseline's angle from the bow,
    /// deg, clockwise); unset: counted, not used.
    pub heading_offset_deg: Option<f64>,
    /// σ of one of those headings, deg (about 0.5 at a 1 m baseline, less on longer ones:
    /// the receiver's data sheet).
    pub heading_std_deg: f64,
    /// Their age when their line arrives, s (the receiver's computation and output).
    pub heading_latency_s: f64,
}

impl Default for GnssSection {
    fn default() -> Self {
        Self {
            source: GnssSource::Gpsd,
            gpsd: DEFAULT_GPSD.into(),
            port: PathBuf::from("/dev/umv-gnss"),
            baud: 9600,
            parity: Parity::None,
            data_bits: 8,
            stop_bits: 1,
            silence_timeout_s: 5.0,
            reopen_interval_s: 2.0,
            receiver: None,
            heading_offset_deg: None,
            heading_std_deg: AntennaHeading::default().std_deg,
            heading_latency_s: AntennaHeading::default().latency_s,
        }
    }
}

/// The serial line settings of a section that has the seven serial keys (`[imu]`,
/// `[compass]`: serde cannot flatten a shared struct and still reject unknown keys).
macro_rules! serial_config {
    ($s:expr) => {
        SerialConfig {
            port: $s.port.clone(),
            baud: $s.baud,
            parity: $s.parity,
            data_bits: $s.data_bits,
            stop_bits: $s.stop_bits,
            silence_timeout_s: $s.silence_timeout_s,
            reopen_interval_s: $s.reopen_interval_s,
        }
    };
}

impl GnssSection {
    /// The serial settings (source `serial`; for `gpsd`, the timeouts apply to the socket and
    /// the port is the address, as the status names it).
    pub fn serial(&self) -> SerialConfig {
        let mut s = serial_config!(self);
        match self.source {
            GnssSource::Gpsd => s.port = PathBuf::from(format!("gpsd://{}", self.gpsd)),
            GnssSource::None => s.port = PathBuf::from("none"),
            GnssSource::Serial => {}
        }
        s
    }
}

impl ImuSection {
    pub fn serial(&self) -> SerialConfig {
        serial_config!(self)
    }
}

impl CompassSection {
    pub fn serial(&self) -> SerialConfig {
        serial_config!(self)
    }

    pub fn correction(&self) -> CompassCorrection {
        CompassCorrection {
            deviation_deg: self.deviation_deg,
            declination_deg: self.declination_deg,
        }
    }
}

/// The three ports' keys: a path, a serial speed, 5-8 data bits, 1-2 stop bits, timeouts that
/// span frames; and gpsd's address when it is the source. The GNSS serial keys are checked
/// whatever the source.
pub(super) fn check_ports(
    imu: &ImuSection,
    compass: &CompassSection,
    gnss: &GnssSection,
) -> Result<(), Refusal> {
    let bad = |key: &str, reason: String| (key.to_string(), reason);
    if gnss.source == GnssSource::Gpsd {
        validate_host_port(&gnss.gpsd).map_err(|reason| bad("gnss.gpsd", reason))?;
    }
    // The GNSS serial keys are checked whatever the source: a `baud = 0` beside
    // `source = "gpsd"` is a slip to name, not a setting to ignore in silence.
    for (name, s) in [
        ("imu", imu.serial()),
        ("compass", compass.serial()),
        ("gnss", gnss.serial()),
    ] {
        if s.port.as_os_str().is_empty() {
            return Err(bad(&format!("{name}.port"), "must not be empty".into()));
        }
        if s.port.as_os_str().len() > 4095 {
            return Err(bad(
                &format!("{name}.port"),
                "longer than a path may be (4095 bytes)".into(),
            ));
        }
        if !(50..=4_000_000).contains(&s.baud) {
            return Err(bad(
                &format!("{name}.baud"),
                format!("{} is not a serial speed (50-4000000)", s.baud),
            ));
        }
        if !(5..=8).contains(&s.data_bits) {
            return Err(bad(
                &format!("{name}.data_bits"),
                format!("{}: must be 5-8", s.data_bits),
            ));
        }
        if !(1..=2).contains(&s.stop_bits) {
            return Err(bad(
                &format!("{name}.stop_bits"),
                format!("{}: must be 1 or 2", s.stop_bits),
            ));
        }
        // The silence timeout must span a few frames; a reopen interval under 0.1 s
        // would spin on a missing device.
        for (k, v, lo) in [
            ("silence_timeout_s", s.silence_timeout_s, 0.05),
            ("reopen_interval_s", s.reopen_interval_s, 0.1),
        ] {
            if !(v.is_finite() && (lo..=3600.0).contains(&v)) {
                return Err(bad(
                    &format!("{name}.{k}"),
                    format!("{v}: must be in [{lo}, 3600] s"),
                ));
            }
        }
    }
    Ok(())
}
