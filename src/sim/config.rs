//! Simulator settings: the seed's scenario (SPEC §1, Table 1) by default, and fault options.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::protocol::kvh::ImuFormat;

/// Fault injection. Faults never touch the first second, so the first IMU frame decodes
/// and truth and estimate share time zero.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    /// Compass silent from `.0` s for `.1` s.
    pub compass_dropout: Option<(f64, f64)>,
    /// Probability that an IMU frame has one byte corrupted (fails its CRC).
    pub corrupt_prob: f64,
    /// Probability that an IMU frame is lost.
    pub lost_frame_prob: f64,
    /// IMU silent from `.0` s for `.1` frames (≥ 128 exercises the sequence-counter wrap).
    pub imu_outage: Option<(f64, u32)>,
    /// A burst of 1-64 random bytes on both ports every this many seconds.
    pub garbage_every_s: Option<f64>,
}

/// The sea trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub duration_s: f64,
    pub seed: u64,
    pub imu_rate_hz: f64,
    pub imu_format: ImuFormat,
    pub imu_baud: u32,
    /// Injected constant gyro biases (SPEC §1: +0.5, −0.7, +0.9 deg/s).
    pub gyro_bias_dps: [f64; 3],
    /// Gyro angle random walk, deg/√h.
    pub gyro_arw_deg_rt_h: f64,
    pub accel_bias_mg: [f64; 3],
    /// Accelerometer white noise per sample, mg.
    pub accel_noise_mg: f64,
    /// Latitude for the Earth rate the gyro senses (None: no Earth rate).
    pub latitude_deg: Option<f64>,
    /// IMU position relative to the roll/pitch centre, body axes, m.
    pub lever_arm_m: [f64; 3],
    /// IMU mounting (roll, pitch, yaw) relative to the body, deg.
    pub mount_rpy_deg: [f64; 3],
    pub speed_mps: f64,
    pub initial_course_deg: f64,
    pub leg_s: f64,
    pub turn_s: f64,
    /// RMS wave roll and pitch rates, deg/s (Table 1's mean |rate| 15.0 and 7.1 are ≈ 0.8 RMS).
    pub roll_rate_rms_dps: f64,
    pub pitch_rate_rms_dps: f64,
    pub roll_period_s: (f64, f64),
    pub pitch_period_s: (f64, f64),
    pub yaw_rate_rms_dps: f64,
    pub heave_accel_rms_mps2: f64,
    pub gravity_mps2: f64,
    pub compass_rate_hz: f64,
    pub compass_lag_s: f64,
    pub compass_noise_deg: f64,
    pub compass_variation_deg: f64,
    pub compass_deviation_deg: f64,
    pub compass_residual_deg: f64,
    /// Rate of truth rows, Hz.
    pub truth_rate_hz: f64,
    pub faults: Faults,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            duration_s: 300.0,
            seed: 1,
            imu_rate_hz: 1000.0,
            imu_format: ImuFormat::A,
            imu_baud: 921_600,
            gyro_bias_dps: [0.5, -0.7, 0.9],
            gyro_arw_deg_rt_h: 0.05,
            accel_bias_mg: [0.5, -0.3, 0.4],
            accel_noise_mg: 3.0,
            latitude_deg: Some(34.7),
            lever_arm_m: [0.4, 0.0, -0.3],
            mount_rpy_deg: [0.0, 0.0, 0.0],
            speed_mps: 1.5,
            initial_course_deg: 30.0,
            leg_s: 60.0,
            turn_s: 30.0,
            roll_rate_rms_dps: 18.8,
            pitch_rate_rms_dps: 8.9,
            roll_period_s: (0.8, 1.4),
            pitch_period_s: (1.0, 1.8),
            yaw_rate_rms_dps: 1.5,
            heave_accel_rms_mps2: 0.5,
            gravity_mps2: 9.80665,
            compass_rate_hz: 10.0,
            compass_lag_s: 0.05,
            compass_noise_deg: 0.3,
            compass_variation_deg: -7.1,
            compass_deviation_deg: 2.0,
            compass_residual_deg: 0.2,
            truth_rate_hz: 100.0,
            faults: Faults::default(),
        }
    }
}

impl SimConfig {
    pub fn lever_arm(&self) -> Vector3<f64> {
        Vector3::from(self.lever_arm_m)
    }

    /// Checks the settings that would make the simulation meaningless.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("duration_s", self.duration_s),
            ("imu_rate_hz", self.imu_rate_hz),
            ("compass_rate_hz", self.compass_rate_hz),
            ("truth_rate_hz", self.truth_rate_hz),
            ("gravity_mps2", self.gravity_mps2),
        ];
        if let Some((name, v)) = crate::validate::first_not_positive(&positive) {
            return Err(format!("{name} = {v}: must be finite and > 0"));
        }
        if self.imu_baud == 0 {
            return Err("imu_baud = 0: must be > 0".into());
        }
        let bytes_per_s = self.imu_rate_hz * self.imu_format.frame_len() as f64 * 10.0;
        if bytes_per_s > self.imu_baud as f64 {
            return Err(format!(
                "imu_baud = {}: {} Hz of {}-byte frames needs at least {} baud",
                self.imu_baud,
                self.imu_rate_hz,
                self.imu_format.frame_len(),
                bytes_per_s.ceil()
            ));
        }
        Ok(())
    }
}
