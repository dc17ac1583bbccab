//! `[publish]`: the key prefix, the rates and the output formats, with their checks.

use serde::{Deserialize, Serialize};

use super::Refusal;
use crate::contract::keys;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PublishSection {
    /// Key prefix; `{vehicle}` is replaced by the vehicle id (docs/interface.md §1.1).
    pub key_prefix: String,
    /// Attitude samples per second of IMU time (at most one per IMU frame).
    pub attitude_rate_hz: f64,
    pub gyro_bias_rate_hz: f64,
    pub status_rate_hz: f64,
    pub telemetry_rate_hz: f64,
    /// Output formats, each on its own keys (`crate::contract::formats::FORMATS` has the
    /// names); at least one, each once.
    pub formats: Vec<String>,
}

impl Default for PublishSection {
    fn default() -> Self {
        Self {
            key_prefix: keys::DEFAULT_PREFIX.into(),
            attitude_rate_hz: 100.0,
            gyro_bias_rate_hz: 1.0,
            status_rate_hz: 1.0,
            telemetry_rate_hz: 1.0,
            formats: vec![crate::contract::json::NAME.to_string()],
        }
    }
}

impl PublishSection {
    /// Rates in [0.01, 10000] Hz (the biases at least 1 Hz) and known formats, each once.
    pub(super) fn check(&self) -> Result<(), Refusal> {
        let bad = |key: &str, reason: String| (key.to_string(), reason);
        let p = self;
        for (k, v) in [
            ("publish.attitude_rate_hz", p.attitude_rate_hz),
            ("publish.gyro_bias_rate_hz", p.gyro_bias_rate_hz),
            ("publish.status_rate_hz", p.status_rate_hz),
            ("publish.telemetry_rate_hz", p.telemetry_rate_hz),
        ] {
            if !(v.is_finite() && (0.01..=10_000.0).contains(&v)) {
                return Err(bad(k, format!("{v}: must be in [0.01, 10000] Hz")));
            }
        }
        if p.gyro_bias_rate_hz < 1.0 {
            return Err(bad(
                "publish.gyro_bias_rate_hz",
                format!(
                    "{}: must be at least 1 Hz (docs/interface.md §1.2)",
                    p.gyro_bias_rate_hz
                ),
            ));
        }
        validate_formats(&p.formats).map_err(|reason| bad("publish.formats", reason))?;
        Ok(())
    }
}

/// `publish.formats`: at least one, each a format this build has, none twice.
pub(super) fn validate_formats(formats: &[String]) -> Result<(), String> {
    use crate::contract::formats::{FORMATS, by_name};
    if formats.is_empty() {
        return Err(format!(
            "empty: at least one output format (known: {})",
            FORMATS.join(", ")
        ));
    }
    for (i, f) in formats.iter().enumerate() {
        if by_name(f).is_none() {
            return Err(format!(
                "`{f}`: no such output format (known: {})",
                FORMATS.join(", ")
            ));
        }
        if formats[..i].contains(f) {
            return Err(format!("`{f}` is listed twice"));
        }
    }
    Ok(())
}
