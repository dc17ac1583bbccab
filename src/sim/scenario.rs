//! The sea-trial generator: a time-ordered stream of the byte chunks the two serial ports
//! would carry (each stamped with its arrival time) and the truth rows, built from the
//! motion and sensor models. Pure: no files, no clocks; `crate::capture` writes it out and the
//! demo paces it into pseudo-terminals.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;

use super::config::SimConfig;
use super::motion::{Motion, Spectrum, SurveyTrack};
use super::rng::Rng;
use super::sensors::{self, CompassErrors, ImuErrors};
use crate::protocol::{compass, kvh};

/// Which serial port a chunk arrives on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Port {
    Imu,
    Compass,
}

impl Port {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Imu => "imu",
            Self::Compass => "compass",
        }
    }
}

/// Bytes as they arrive on one port at `t_s` (seconds since the first IMU frame was sampled).
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    pub t_s: f64,
    pub port: Port,
    pub bytes: Vec<u8>,
}

/// The true state at `t_s` (IMU time), in the units of the published contract.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub t_s: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// True heading, [0, 360).
    pub yaw_deg: f64,
    pub rate_dps: [f64; 3],
    pub bias_dps: [f64; 3],
}

/// What the simulator yields.
#[derive(Clone, Debug, PartialEq)]
pub enum SimEvent {
    Chunk(Chunk),
    Truth(TruthRow),
}

/// The generator. Iterate it for events in time order.
pub struct Simulator {
    cfg: SimConfig,
    motion: Motion,
    imu_errors: ImuErrors,
    compass_errors: CompassErrors,
    lever_arm: Vector3<f64>,
    rng: Rng,
    fault_rng: Rng,
    imu_k: u64,
    imu_frames: u64,
    compass_k: u64,
    compass_frames: u64,
    truth_k: u64,
    truth_rows: u64,
    next_garbage_s: f64,
    tx_s: f64,
    pending: Option<SimEvent>,
}

/// Offset of compass sampling instants from the IMU's, so the two are not phase-locked.
const COMPASS_PHASE_S: f64 = 0.0123;
/// Faults start after this time (see `Faults`).
const FAULT_FREE_S: f64 = 1.0;

impl Simulator {
    pub fn new(cfg: SimConfig) -> Self {
        let mut rng = Rng::new(cfg.seed);
        let roll = Spectrum::random(
            &mut rng,
            6,
            cfg.roll_period_s,
            cfg.roll_rate_rms_dps.to_radians(),
        );
        let pitch = Spectrum::random(
            &mut rng,
            6,
            cfg.pitch_period_s,
            cfg.pitch_rate_rms_dps.to_radians(),
        );
        let yaw = Spectrum::random(&mut rng, 4, (2.0, 5.0), cfg.yaw_rate_rms_dps.to_radians());
        let heave = Spectrum::random_value(&mut rng, 5, (1.0, 3.0), cfg.heave_accel_rms_mps2);
        let motion = Motion {
            track: SurveyTrack {
                initial_course_rad: cfg.initial_course_deg.to_radians(),
                leg_s: cfg.leg_s,
                turn_s: cfg.turn_s,
            },
            roll,
            pitch,
            yaw,
            heave,
        };
        let dt = 1.0 / cfg.imu_rate_hz;
        let m = cfg.mount_rpy_deg.map(f64::to_radians);
        let mount: Matrix3<f64> = Rotation3::from_euler_angles(m[0], m[1], m[2]).into_inner();
        let mg = sensors::STANDARD_GRAVITY * 1e-3;
        let imu_errors = ImuErrors {
            gyro_bias_rps: Vector3::from(cfg.gyro_bias_dps).map(f64::to_radians),
            // ARW (deg/√h) → per-sample σ: ARW/60 deg/√s divided by √dt.
            gyro_noise_std_rps: (cfg.gyro_arw_deg_rt_h / 60.0).to_radians() / dt.sqrt(),
            accel_bias_mps2: Vector3::from(cfg.accel_bias_mg) * mg,
            accel_noise_std_mps2: cfg.accel_noise_mg * mg,
            latitude_deg: cfg.latitude_deg,
            mount,
        };
        let compass_errors = CompassErrors {
            variation_deg: cfg.compass_variation_deg,
            deviation_amp_deg: cfg.compass_deviation_deg,
            residual_amp_deg: cfg.compass_residual_deg,
            noise_std_deg: cfg.compass_noise_deg,
        };
        // Both ends are included: a 300 s trial has frames at 0 and at 300 s.
        let imu_frames = (cfg.duration_s * cfg.imu_rate_hz + 1e-9).floor() as u64 + 1;
        let compass_frames = (cfg.duration_s * cfg.compass_rate_hz).floor() as u64;
        let truth_rows = (cfg.duration_s * cfg.truth_rate_hz + 1e-9).floor() as u64 + 1;
        let tx_s = cfg.imu_format.frame_len() as f64 * 10.0 / cfg.imu_baud as f64;
        let fault_rng = Rng::new(cfg.seed ^ 0xFA17_FA17_FA17_FA17);
        let next_garbage_s = cfg
            .faults
            .garbage_every_s
            .map_or(f64::INFINITY, |p| FAULT_FREE_S + p);
        Self {
            lever_arm: cfg.lever_arm(),
            cfg,
            motion,
            imu_errors,
            compass_errors,
            rng,
            fault_rng,
            imu_k: 0,
            imu_frames,
            compass_k: 0,
            compass_frames,
            truth_k: 0,
            truth_rows,
            next_garbage_s,
            tx_s,
            pending: None,
        }
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The true motion model (for statistics and tests).
    pub fn motion(&self) -> &Motion {
        &self.motion
    }

    fn imu_time(&self) -> f64 {
        self.imu_k as f64 / self.cfg.imu_rate_hz
    }

    fn compass_sample_time(&self) -> f64 {
        self.compass_k as f64 / self.cfg.compass_rate_hz + COMPASS_PHASE_S
    }

    fn truth_time(&self) -> f64 {
        self.truth_k as f64 / self.cfg.truth_rate_hz
    }

    /// The truth row at `t_s`.
    pub fn truth_at(&self, t_s: f64) -> TruthRow {
        let s = self.motion.state(t_s);
        TruthRow {
            t_s,
            roll_deg: s.att.x.to_degrees(),
            pitch_deg: s.att.y.to_degrees(),
            yaw_deg: s.att.z.to_degrees().rem_euclid(360.0),
            rate_dps: [
                s.omega.x.to_degrees(),
                s.omega.y.to_degrees(),
                s.omega.z.to_degrees(),
            ],
            bias_dps: self.cfg.gyro_bias_dps,
        }
    }

    /// The IMU frame for sample `k`, or None when a fault drops it.
    fn imu_chunk(&mut self) -> Option<Chunk> {
        let k = self.imu_k;
        let dt = 1.0 / self.cfg.imu_rate_hz;
        let t = k as f64 * dt;
        // The gyro reports the mean rate over the last interval: the midpoint rate, to O(dt²).
        let mid = self.motion.state(t - 0.5 * dt);
        let now = self.motion.state(t);
        let alpha = self.motion.angular_accel(t);
        let f = sensors::specific_force(
            &now,
            &alpha,
            &self.lever_arm,
            self.cfg.speed_mps,
            self.cfg.gravity_mps2,
        );
        let (gyro, _) = sensors::imu_sample(&mid, &f, &self.imu_errors, &mut self.rng);
        let (_, accel_g) = sensors::imu_sample(&now, &f, &self.imu_errors, &mut self.rng);
        let frame = kvh::ImuFrame {
            gyro,
            accel_g,
            status: kvh::STATUS_ALL_VALID,
            seq: (k % 128) as u8,
            temperature_c: 30.0,
        };
        let faults = &self.cfg.faults;
        if t >= FAULT_FREE_S {
            if let Some((start, frames)) = faults.imu_outage {
                let first = (start * self.cfg.imu_rate_hz).round() as u64;
                if k >= first && k < first + frames as u64 {
                    return None;
                }
            }
            if self.fault_rng.chance(faults.lost_frame_prob) {
                return None;
            }
        }
        let mut bytes = Vec::with_capacity(self.cfg.imu_format.frame_len());
        kvh::encode(&frame, self.cfg.imu_format, &mut bytes);
        if t >= FAULT_FREE_S && self.fault_rng.chance(faults.corrupt_prob) {
            let i = (self.fault_rng.next_u64() % bytes.len() as u64) as usize;
            bytes[i] ^= 1 + (self.fault_rng.next_u64() % 255) as u8;
        }
        Some(Chunk {
            t_s: t + self.tx_s,
            port: Port::Imu,
            bytes,
        })
    }

    fn compass_chunk(&mut self) -> Option<Chunk> {
        let t = self.compass_sample_time();
        if let Some((start, len)) = self.cfg.faults.compass_dropout {
            if t >= start && t < start + len {
                return None;
            }
        }
        let truth = self.motion.state(t).att.z.to_degrees().rem_euclid(360.0);
        let (magnetic, deviation) =
            sensors::compass_reading(truth, &self.compass_errors, &mut self.rng);
        let line = compass::encode_hdg(
            "HC",
            magnetic,
            Some(deviation),
            Some(self.cfg.compass_variation_deg),
        );
        Some(Chunk {
            t_s: t + self.cfg.compass_lag_s,
            port: Port::Compass,
            bytes: line.into_bytes(),
        })
    }

    fn garbage_chunk(&mut self, port: Port, t_s: f64) -> Chunk {
        let n = 1 + (self.fault_rng.next_u64() % 64) as usize;
        let bytes = (0..n).map(|_| self.fault_rng.next_u64() as u8).collect();
        Chunk { t_s, port, bytes }
    }
}

impl Iterator for Simulator {
    type Item = SimEvent;

    fn next(&mut self) -> Option<SimEvent> {
        if let Some(e) = self.pending.take() {
            return Some(e);
        }
        loop {
            let imu_t = if self.imu_k < self.imu_frames {
                self.imu_time() + self.tx_s
            } else {
                f64::INFINITY
            };
            let compass_t = if self.compass_k < self.compass_frames {
                self.compass_sample_time() + self.cfg.compass_lag_s
            } else {
                f64::INFINITY
            };
            let truth_t = if self.truth_k < self.truth_rows {
                self.truth_time()
            } else {
                f64::INFINITY
            };
            let garbage_t = if self.next_garbage_s < self.cfg.duration_s {
                self.next_garbage_s
            } else {
                f64::INFINITY
            };
            let first = imu_t.min(compass_t).min(truth_t).min(garbage_t);
            if first == f64::INFINITY {
                return None;
            }
            if truth_t == first {
                let row = self.truth_at(truth_t);
                self.truth_k += 1;
                return Some(SimEvent::Truth(row));
            }
            if garbage_t == first {
                let period = self.cfg.faults.garbage_every_s.unwrap_or(f64::INFINITY);
                self.next_garbage_s += period;
                let imu = self.garbage_chunk(Port::Imu, garbage_t);
                self.pending = Some(SimEvent::Chunk(
                    self.garbage_chunk(Port::Compass, garbage_t),
                ));
                return Some(SimEvent::Chunk(imu));
            }
            if imu_t == first {
                let chunk = self.imu_chunk();
                self.imu_k += 1;
                if let Some(c) = chunk {
                    return Some(SimEvent::Chunk(c));
                }
                continue;
            }
            let chunk = self.compass_chunk();
            self.compass_k += 1;
            if let Some(c) = chunk {
                return Some(SimEvent::Chunk(c));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FNV-1a over every event of a trial: chunk times, ports and bytes, and truth rows.
    fn stream_hash(cfg: SimConfig) -> (u64, usize) {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for b in bytes {
                h ^= u64::from(*b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        let mut n = 0;
        for ev in Simulator::new(cfg) {
            n += 1;
            match ev {
                SimEvent::Chunk(c) => {
                    eat(&c.t_s.to_bits().to_le_bytes());
                    eat(&[c.port as u8]);
                    eat(&c.bytes);
                }
                SimEvent::Truth(t) => {
                    let vals = [
                        t.t_s,
                        t.roll_deg,
                        t.pitch_deg,
                        t.yaw_deg,
                        t.rate_dps[0],
                        t.rate_dps[1],
                        t.rate_dps[2],
                        t.bias_dps[0],
                        t.bias_dps[1],
                        t.bias_dps[2],
                    ];
                    for v in vals {
                        eat(&v.to_bits().to_le_bytes());
                    }
                }
            }
        }
        (h, n)
    }

    #[test]
    fn default_trial_is_the_stream_it_always_was() {
        // Computed on the simulator before sea-state options existed: the default trial
        // (and so the README's accuracy table) must not move.
        let (h, n) = stream_hash(SimConfig::default());
        println!("default: {h:#018x} {n}");
        let (h2, n2) = stream_hash(SimConfig {
            seed: 7,
            duration_s: 20.0,
            imu_format: crate::protocol::kvh::ImuFormat::C,
            imu_rate_hz: 200.0,
            ..SimConfig::default()
        });
        println!("seed 7: {h2:#018x} {n2}");
        assert_eq!((h, n), (0xc0a2_7355_c412_9349, 333_002));
        assert_eq!((h2, n2), (0x6491_90f6_229e_6169, 6_202));
    }
}
