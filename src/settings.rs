//! What the offline replay needs to know about a capture besides its bytes: the IMU format,
//! the compass corrections and the estimator settings, and the one place a replay pipeline is
//! built from them. They come from a simulated trial (`ReplaySettings::for_simulation`, in
//! the simulator's `tools/sim/replay_settings.rs`, written into the capture as `estimator.toml`), from a daemon's configuration (`Config::replay_settings` in
//! the daemon, written into each recording), or from `replay --config`.

use serde::{Deserialize, Serialize};

use crate::estimator::{AntennaHeading, EstimatorConfig};
use crate::pipeline::Pipeline;
use crate::protocol::compass::CompassCorrection;
use crate::protocol::kvh::ImuFormat;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplaySettings {
    pub imu_format: ImuFormat,
    /// Compass deviation used when a sentence gives none, deg (E positive).
    pub compass_deviation_deg: f64,
    /// Magnetic declination used when a sentence gives no variation and the GNSS receiver
    /// gives none (stated, or by the World Magnetic Model at its position), deg (E positive).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compass_declination_deg: Option<f64>,
    /// The only heading source used (`compass.source`, a sentence address), or any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compass_source: Option<String>,
    /// Silence of the heading source in use before another takes over, s (`compass.failover_s`).
    pub compass_failover_s: f64,
    /// The only GNSS receiver used (`gnss.receiver`: a talker or gpsd's device), or any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gnss_receiver: Option<String>,
    /// The GNSS stream's true headings are used, with this offset added, deg
    /// (`gnss.heading_offset_deg`); unset: not used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gnss_heading_offset_deg: Option<f64>,
    /// σ of one of those headings, deg (`gnss.heading_std_deg`).
    pub gnss_heading_std_deg: f64,
    /// Their age when their line arrives, s (`gnss.heading_latency_s`).
    pub gnss_heading_latency_s: f64,
    pub estimator: EstimatorConfig,
}

impl Default for ReplaySettings {
    fn default() -> Self {
        Self {
            imu_format: ImuFormat::default(),
            compass_deviation_deg: 0.0,
            compass_declination_deg: None,
            compass_source: None,
            compass_failover_s: crate::pipeline::DEFAULT_FAILOVER_S,
            gnss_receiver: None,
            gnss_heading_offset_deg: None,
            gnss_heading_std_deg: AntennaHeading::default().std_deg,
            gnss_heading_latency_s: AntennaHeading::default().latency_s,
            estimator: EstimatorConfig::default(),
        }
    }
}

/// Why settings text cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    #[error("{0}")]
    Toml(String),
    #[error("estimator.{0}")]
    Invalid(#[from] crate::estimator::config::ConfigError),
    #[error("{key}: {reason}")]
    Key { key: &'static str, reason: String },
}

/// Checks a heading source's address (`compass.source`): 2-8 ASCII letters and digits, as a
/// sentence address is (`HEHDT`, `GPTHS`, `PASHR`).
pub fn check_source_address(address: &str) -> Result<(), String> {
    if (2..=8).contains(&address.len()) && address.bytes().all(|b| b.is_ascii_alphanumeric()) {
        Ok(())
    } else {
        Err(format!(
            "{address:?}: must be a sentence address of 2-8 letters and digits, as sent after \
             `$` (e.g. \"HEHDT\", \"GPTHS\", \"PASHR\")"
        ))
    }
}

/// Checks a GNSS receiver's name (`gnss.receiver`): 1-8 ASCII letters, digits, `_`, `-` or
/// `.`, as a talker (`GN`) or the end of a device's name (`ttyUSB0`) is.
pub fn check_receiver_name(name: &str) -> Result<(), String> {
    let ok = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.');
    if (1..=8).contains(&name.len()) && name.bytes().all(ok) {
        Ok(())
    } else {
        Err(format!(
            "{name:?}: must be a talker (\"GN\") or the end of gpsd's device name \
             (\"ttyUSB0\"): 1-8 letters, digits, '_', '-' or '.'"
        ))
    }
}

/// Checks the failover time (`compass.failover_s`): finite, in (0, 600] s.
pub fn check_failover_s(failover_s: f64) -> Result<(), String> {
    if failover_s.is_finite() && failover_s > 0.0 && failover_s <= 600.0 {
        Ok(())
    } else {
        Err(format!("{failover_s}: must be in (0, 600] s"))
    }
}

impl ReplaySettings {
    pub fn parse(text: &str) -> Result<Self, SettingsError> {
        let s: Self = toml::from_str(text).map_err(|e| SettingsError::Toml(e.to_string()))?;
        s.estimator.validate()?;
        if let Some(a) = &s.compass_source {
            check_source_address(a).map_err(|reason| SettingsError::Key {
                key: "compass_source",
                reason,
            })?;
        }
        if let Some(r) = &s.gnss_receiver {
            check_receiver_name(r).map_err(|reason| SettingsError::Key {
                key: "gnss_receiver",
                reason,
            })?;
        }
        if let Some(o) = s
            .gnss_heading_offset_deg
            .filter(|o| !(o.is_finite() && o.abs() <= 180.0))
        {
            return Err(SettingsError::Key {
                key: "gnss_heading_offset_deg",
                reason: format!("{o}: must be in [-180, 180]"),
            });
        }
        s.antenna_heading()
            .check()
            .map_err(|(field, reason)| SettingsError::Key {
                key: match field {
                    "std_deg" => "gnss_heading_std_deg",
                    _ => "gnss_heading_latency_s",
                },
                reason,
            })?;
        check_failover_s(s.compass_failover_s).map_err(|reason| SettingsError::Key {
            key: "compass_failover_s",
            reason,
        })?;
        Ok(s)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// The σ and latency of the GNSS stream's headings.
    pub fn antenna_heading(&self) -> AntennaHeading {
        AntennaHeading {
            std_deg: self.gnss_heading_std_deg,
            latency_s: self.gnss_heading_latency_s,
        }
    }

    pub fn compass_correction(&self) -> CompassCorrection {
        CompassCorrection {
            deviation_deg: self.compass_deviation_deg,
            declination_deg: self.compass_declination_deg,
        }
    }

    /// The parsers and the estimator these settings describe, for a replay.
    pub fn pipeline(&self) -> Pipeline {
        let mut p = Pipeline::new(
            self.imu_format,
            self.compass_correction(),
            self.estimator.clone(),
        );
        p.select_heading_source(self.compass_source.as_deref(), self.compass_failover_s);
        p.select_gnss_receiver(self.gnss_receiver.as_deref());
        p.use_gnss_headings(self.gnss_heading_offset_deg, self.antenna_heading());
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_unknown_key() {
        let mut s = ReplaySettings::default();
        s.estimator.latitude_deg = Some(34.7);
        s.estimator.speed_mps = Some(1.5);
        s.compass_source = Some("HEHDT".into());
        let back = ReplaySettings::parse(&s.to_toml()).unwrap();
        assert_eq!(back, s);
        let err = ReplaySettings::parse("[estimator]\nlatitud_deg = 3\n").unwrap_err();
        assert!(err.to_string().contains("latitud_deg"), "{err}");
        let err = ReplaySettings::parse("compass_source = \"HE HDT\"\n").unwrap_err();
        assert!(
            err.to_string().starts_with("compass_source: \"HE HDT\""),
            "{err}"
        );
        let err = ReplaySettings::parse("compass_failover_s = 0.0\n").unwrap_err();
        assert!(
            err.to_string().starts_with("compass_failover_s: 0"),
            "{err}"
        );
        let err = ReplaySettings::parse("[estimator]\nimu_rate_hz = -1\n").unwrap_err();
        assert!(err.to_string().contains("estimator.imu_rate_hz"), "{err}");
    }
}
