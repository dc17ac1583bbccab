//! What a simulated trial tells its replay: the settings a correctly configured boat with the
//! simulated installation would have (`ReplaySettings::for_simulation`), which `simulate`
//! writes into the capture as `estimator.toml`. Here, with the simulator, so that the replay
//! (`crate::settings`) reads captures without knowing it.

use super::{CompassSentence, SimConfig};
use crate::settings::ReplaySettings;

impl ReplaySettings {
    /// What a correctly configured boat with the simulated installation would say: IMU
    /// format and rate, latitude, lever arm, mounting, speed, gravity, compass latency;
    /// the variation when the compass sends HDM (it is in the sentence for HDG, applied by
    /// the compass for HDT); and, for a gyro noisier than the source report's FOG (docs/source-report.md), its angle random
    /// walk and bias instability (as the equivalent bias random walk). The unreported
    /// deviation curve is what the boat does not know, so it is not here.
    pub fn for_simulation(cfg: &SimConfig) -> Self {
        let mut s = Self {
            imu_format: cfg.imu_format,
            ..Self::default()
        };
        if cfg.compass_sentence == CompassSentence::Hdm {
            s.compass_declination_deg = Some(cfg.compass_variation_deg);
        }
        let e = &mut s.estimator;
        e.imu_rate_hz = cfg.imu_rate_hz;
        e.latitude_deg = cfg.latitude_deg;
        e.lever_arm_m = cfg.lever_arm_m;
        // The simulated antenna moves with the roll centre (the track and the waves' orbit)
        // and the rotation about it.
        e.gnss_antenna_m = Some(cfg.gnss_antenna_m);
        e.mount_rpy_deg = cfg.mount_rpy_deg;
        e.speed_mps = Some(cfg.speed_mps);
        e.gravity_mps2 = cfg.gravity_mps2;
        e.compass_latency_s = cfg.compass_lag_s;
        let n = &mut e.noise;
        n.gyro_arw_deg_rt_h = n.gyro_arw_deg_rt_h.max(cfg.gyro_arw_deg_rt_h);
        // A Gauss-Markov wander of σ and τ has the short-term growth of a random walk of
        // density σ √(2/τ).
        let gm_rw = if cfg.gyro_bias_gm_dps > 0.0 {
            cfg.gyro_bias_gm_dps * (2.0 / cfg.gyro_bias_gm_tau_s).sqrt()
        } else {
            0.0
        };
        let rw = cfg.gyro_bias_rw_dps_rt_s.hypot(gm_rw);
        n.gyro_bias_rw_dps_rt_s = n.gyro_bias_rw_dps_rt_s.max(rw);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::compass::CompassCorrection;
    use crate::protocol::kvh::ImuFormat;

    #[test]
    fn simulation_settings_carry_what_the_boat_would_know() {
        let sim = SimConfig::default();
        let s = ReplaySettings::for_simulation(&sim);
        // The default trial (HDG, FOG) changes nothing but the installation.
        assert_eq!(s.compass_correction(), CompassCorrection::default());
        assert_eq!(
            s.estimator.noise,
            crate::filter::params::NoiseParams::default()
        );
        assert_eq!(s.estimator.speed_mps, Some(sim.speed_mps));
        let mut hdm = SimConfig {
            compass_sentence: CompassSentence::Hdm,
            ..SimConfig::default()
        };
        crate::tools::sim::GyroClass::Mems.apply(&mut hdm);
        let s = ReplaySettings::for_simulation(&hdm);
        assert_eq!(s.compass_declination_deg, Some(hdm.compass_variation_deg));
        assert_eq!(s.estimator.noise.gyro_arw_deg_rt_h, hdm.gyro_arw_deg_rt_h);
        assert!(s.estimator.noise.gyro_bias_rw_dps_rt_s > hdm.gyro_bias_rw_dps_rt_s);
        let back = ReplaySettings::parse(&s.to_toml()).unwrap();
        assert_eq!(back, s);
    }

    /// The trial's gravity (and every installation figure) reaches the replay's estimator,
    /// through the capture's estimator.toml too.
    #[test]
    fn simulation_settings_carry_gravity_through_the_capture_file() {
        let sim = SimConfig {
            gravity_mps2: 9.7803,
            latitude_deg: Some(-12.0),
            lever_arm_m: [1.0, -0.5, 0.25],
            mount_rpy_deg: [1.0, 2.0, 3.0],
            speed_mps: 3.25,
            compass_lag_s: 0.125,
            imu_rate_hz: 500.0,
            imu_format: ImuFormat::C,
            ..SimConfig::default()
        };
        let s = ReplaySettings::parse(&ReplaySettings::for_simulation(&sim).to_toml()).unwrap();
        let e = &s.estimator;
        assert_eq!(e.gravity_mps2, 9.7803);
        assert_eq!(e.latitude_deg, Some(-12.0));
        assert_eq!(e.lever_arm_m, [1.0, -0.5, 0.25]);
        assert_eq!(e.mount_rpy_deg, [1.0, 2.0, 3.0]);
        assert_eq!(e.speed_mps, Some(3.25));
        assert_eq!(e.compass_latency_s, 0.125);
        assert_eq!(e.imu_rate_hz, 500.0);
        assert_eq!(s.imu_format, ImuFormat::C);
    }
}
