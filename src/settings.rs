//! What the offline replay needs to know about a capture besides its bytes: the IMU format,
//! the compass corrections and the estimator settings, and the one place a replay pipeline is
//! built from them. They come from a simulated trial (`ReplaySettings::for_simulation`, in
//! the simulator's `tools/sim/replay_settings.rs`, written into the capture as `estimator.toml`), from a daemon's configuration (`Config::replay_settings` in
//! the daemon, written into each recording), or from `replay --config`.

use serde::{Deserialize, Serialize};

use crate::estimator::EstimatorConfig;
use crate::pipeline::Pipeline;
use crate::protocol::compass::CompassCorrection;
use crate::protocol::kvh::ImuFormat;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplaySettings {
    pub imu_format: ImuFormat,
    /// Compass deviation used when a sentence gives none, deg (E positive).
    pub compass_deviation_deg: f64,
    /// Magnetic declination used when a sentence gives no variation, deg (E positive).
    pub compass_declination_deg: f64,
    pub estimator: EstimatorConfig,
}

/// Why settings text cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    #[error("{0}")]
    Toml(String),
    #[error("estimator.{0}")]
    Invalid(#[from] crate::estimator::config::ConfigError),
}

impl ReplaySettings {
    pub fn parse(text: &str) -> Result<Self, SettingsError> {
        let s: Self = toml::from_str(text).map_err(|e| SettingsError::Toml(e.to_string()))?;
        s.estimator.validate()?;
        Ok(s)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    pub fn compass_correction(&self) -> CompassCorrection {
        CompassCorrection {
            deviation_deg: self.compass_deviation_deg,
            declination_deg: self.compass_declination_deg,
        }
    }

    /// The parsers and the estimator these settings describe, for a replay.
    pub fn pipeline(&self) -> Pipeline {
        Pipeline::new(
            self.imu_format,
            self.compass_correction(),
            self.estimator.clone(),
        )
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
        let back = ReplaySettings::parse(&s.to_toml()).unwrap();
        assert_eq!(back, s);
        let err = ReplaySettings::parse("[estimator]\nlatitud_deg = 3\n").unwrap_err();
        assert!(err.to_string().contains("latitud_deg"), "{err}");
        let err = ReplaySettings::parse("[estimator]\nimu_rate_hz = -1\n").unwrap_err();
        assert!(err.to_string().contains("estimator.imu_rate_hz"), "{err}");
    }
}
