//! The sea-trial generator: a time-ordered stream of the byte chunks the serial ports would
//! carry (each stamped with its arrival time) and the truth rows, built from the motion and
//! sensor models. Pure: no files, no clocks; `crate::stream::capture` writes it out and the
//! demo paces it into pseudo-terminals.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::bias::BiasDrift;
use super::config::{CompassSentence, SimConfig};
use super::gnss::{Receiver, Track};
use super::motion::{Motion, Spectrum, SurveyTrack};
use super::rng::Rng;
use super::sensors::{self, CompassErrors, ImuErrors};
use crate::protocol::{compass, kvh};
use crate::stream::{Chunk, Port, SimEvent, TruthRow};

/// The generator. Iterate it for events in time order.
pub struct Simulator {
    cfg: SimConfig,
    motion: Motion,
    imu_errors: ImuErrors,
    compass_errors: CompassErrors,
    bias_drift: BiasDrift,
    lever_arm: Vector3<f64>,
    rng: Rng,
    fault_rng: Rng,
    imu_k: u64,
    imu_frames: u64,
    compass_k: u64,
    compass_frames: u64,
    gnss: Receiver,
    /// The GNSS receiver's noise (its own stream: the others are as without a receiver).
    gnss_rng: Rng,
    gnss_k: u64,
    gnss_frames: u64,
    truth_k: u64,
    truth_rows: u64,
    next_garbage_s: f64,
    tx_s: f64,
    pending: Option<SimEvent>,
    /// The reads a stalled reader makes (`Faults::host_stall`).
    stall: Option<super::stall::StallStage>,
}

/// Offset of compass sampling instants from the IMU's, so the two are not phase-locked.
const COMPASS_PHASE_S: f64 = 0.0123;
/// Offset of GNSS epochs from whole seconds of IMU time.
const GNSS_PHASE_S: f64 = 0.0371;
/// Seed offset of the GNSS receiver's noise stream.
const GNSS_STREAM: u64 = 0x6E55_6E55_6E55_6E55;
/// Seed offset of the bias-instability stream (its own, so the main stream is unchanged).
const BIAS_STREAM: u64 = 0xB1A5_D21F_7B1A_5D21;
/// Faults start after this time (see `Faults`).
const FAULT_FREE_S: f64 = 1.0;

impl Simulator {
    pub fn new(cfg: SimConfig) -> Self {
        let mut rng = Rng::new(cfg.seed);
        let mut roll = Spectrum::random(
            &mut rng,
            6,
            cfg.roll_period_s,
            cfg.roll_rate_rms_dps.to_radians(),
        );
        let mut pitch = Spectrum::random(
            &mut rng,
            6,
            cfg.pitch_period_s,
            cfg.pitch_rate_rms_dps.to_radians(),
        );
        let mut yaw = Spectrum::random(
            &mut rng,
            4,
            cfg.yaw_period_s,
            cfg.yaw_rate_rms_dps.to_radians(),
        );
        let mut heave =
            Spectrum::random_value(&mut rng, 5, cfg.heave_period_s, cfg.heave_accel_rms_mps2);
        if cfg.wave_rms_over_trial {
            let d = cfg.duration_s;
            roll.normalise_over(d, cfg.roll_rate_rms_dps.to_radians(), true);
            pitch.normalise_over(d, cfg.pitch_rate_rms_dps.to_radians(), true);
            yaw.normalise_over(d, cfg.yaw_rate_rms_dps.to_radians(), true);
            heave.normalise_over(d, cfg.heave_accel_rms_mps2, false);
        }
        let motion = Motion {
            track: SurveyTrack {
                initial_course_rad: cfg.initial_course_deg.to_radians(),
                leg_s: cfg.leg_s,
                turn_s: cfg.turn_duration_s(),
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
            uncompensated_deg: cfg.compass_uncompensated_deg,
            noise_std_deg: cfg.compass_noise_deg,
        };
        let bias_drift = BiasDrift::new(
            &mut Rng::new(cfg.seed ^ BIAS_STREAM),
            cfg.duration_s + 1.0,
            cfg.gyro_bias_rw_dps_rt_s,
            cfg.gyro_bias_gm_dps,
            cfg.gyro_bias_gm_tau_s,
        );
        // Both ends are included: a 300 s trial has frames at 0 and at 300 s.
        let imu_frames = (cfg.duration_s * cfg.imu_rate_hz + 1e-9).floor() as u64 + 1;
        let compass_frames = (cfg.duration_s * cfg.compass_rate_hz).floor() as u64;
        let gnss_frames = (cfg.duration_s * cfg.gnss_rate_hz).floor() as u64;
        let gnss = Receiver::new(
            cfg.latitude_deg,
            cfg.gnss_speed_noise_mps,
            cfg.compass_variation_deg,
        );
        let gnss_rng = Rng::new(cfg.seed ^ GNSS_STREAM);
        let truth_rows = (cfg.duration_s * cfg.truth_rate_hz + 1e-9).floor() as u64 + 1;
        let tx_s = cfg.imu_format.frame_len() as f64 * 10.0 / cfg.imu_baud as f64;
        let fault_rng = Rng::new(cfg.seed ^ 0xFA17_FA17_FA17_FA17);
        let next_garbage_s = cfg
            .faults
            .garbage_every_s
            .map_or(f64::INFINITY, |p| FAULT_FREE_S + p);
        let stall = cfg.faults.host_stall.map(super::stall::StallStage::new);
        Self {
            lever_arm: cfg.lever_arm(),
            cfg,
            motion,
            imu_errors,
            compass_errors,
            bias_drift,
            rng,
            fault_rng,
            imu_k: 0,
            imu_frames,
            compass_k: 0,
            compass_frames,
            gnss,
            gnss_rng,
            gnss_k: 0,
            gnss_frames,
            truth_k: 0,
            truth_rows,
            next_garbage_s,
            tx_s,
            pending: None,
            stall,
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

    fn gnss_sample_time(&self) -> f64 {
        self.gnss_k as f64 / self.cfg.gnss_rate_hz + GNSS_PHASE_S
    }

    fn truth_time(&self) -> f64 {
        self.truth_k as f64 / self.cfg.truth_rate_hz
    }

    /// The true gyro bias at `t_s` (IMU axes), deg/s: the configured constant plus the
    /// instability's wander.
    pub fn bias_at(&self, t_s: f64) -> [f64; 3] {
        if self.bias_drift.is_zero() {
            return self.cfg.gyro_bias_dps;
        }
        let d = self.bias_drift.at(t_s);
        std::array::from_fn(|i| self.cfg.gyro_bias_dps[i] + d[i])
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
            bias_dps: self.bias_at(t_s),
            heave_m: s.heave_m,
            heave_velocity_mps: s.heave_velocity_mps,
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
        let (speed, surge) = self.cfg.speed_at(t);
        let mut f =
            sensors::specific_force(&now, &alpha, &self.lever_arm, speed, self.cfg.gravity_mps2);
        if surge != 0.0 {
            f += sensors::surge_force(&now, surge);
        }
        let f =
            f + sensors::wave_following_force(&now, self.cfg.wave_following, self.cfg.gravity_mps2);
        let drift = Vector3::from(self.bias_drift.at(t)).map(f64::to_radians);
        let (gyro, _) = sensors::imu_sample(&mid, &f, &self.imu_errors, &drift, &mut self.rng);
        let (_, accel_g) = sensors::imu_sample(&now, &f, &self.imu_errors, &drift, &mut self.rng);
        let mut frame = kvh::ImuFrame {
            gyro,
            accel_g,
            status: kvh::STATUS_ALL_VALID,
            seq: (k % 128) as u8,
            temperature_c: 30.0,
        };
        let faults = &self.cfg.faults;
        if let Some(s) = faults.gyro_spike {
            let first = (s.start_s * self.cfg.imu_rate_hz).round() as u64;
            if t >= FAULT_FREE_S && k >= first && k < first + u64::from(s.frames) && s.axis < 3 {
                frame.gyro[s.axis] = s.rate_rps;
            }
        }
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
        let (mut magnetic, deviation) =
            sensors::compass_reading(truth, &self.compass_errors, &mut self.rng);
        if let Some((start, len, off)) = self.cfg.faults.compass_disturbance {
            if t >= start && t < start + len {
                magnetic = (magnetic + off).rem_euclid(360.0);
            }
        }
        let variation = self.cfg.compass_variation_deg;
        let line = match self.cfg.compass_sentence {
            CompassSentence::Hdg => {
                compass::encode_hdg("HC", magnetic, Some(deviation), Some(variation))
            }
            // The compass applies the deviation it knows; the receiver adds the variation.
            CompassSentence::Hdm => compass::encode_hdm("HC", tenth_wrap(magnetic + deviation)),
            CompassSentence::Hdt => {
                compass::encode_hdt("HC", tenth_wrap(magnetic + deviation + variation))
            }
        };
        Some(Chunk {
            t_s: t + self.cfg.compass_lag_s,
            port: Port::Compass,
            bytes: line.into_bytes(),
        })
    }

    /// The GNSS receiver's sentences of epoch `gnss_k`, or None in an outage.
    fn gnss_chunk(&mut self) -> Option<Chunk> {
        let t = self.gnss_sample_time();
        let within = |w: Option<(f64, f64)>| w.is_some_and(|(a, len)| t >= a && t < a + len);
        if within(self.cfg.faults.gnss_outage) {
            return None;
        }
        let fix = !within(self.cfg.faults.gnss_no_fix);
        let m = self.motion.state(t);
        // Over the ground the antenna moves along the track and with the waves' orbital
        // motion (zero where the hull does not follow the slope).
        let orbital = sensors::orbital_velocity(&m, self.cfg.wave_following, self.cfg.gravity_mps2);
        let speed = self.cfg.speed_at(t).0;
        let (s, c) = m.course_rad.sin_cos();
        // An antenna off the roll centre (a mast) also moves with the rotation.
        let arm = Rotation3::from_euler_angles(m.att.x, m.att.y, m.att.z)
            * m.omega.cross(&Vector3::from(self.cfg.gnss_antenna_m));
        let (vn, ve) = (
            speed * c + orbital[0] + arm.x,
            speed * s + orbital[1] + arm.y,
        );
        let false_speed = self
            .cfg
            .faults
            .gnss_false_speed
            .filter(|&(a, len, _)| t >= a && t < a + len);
        let track = Track {
            t_s: t,
            speed_mps: false_speed.map_or(vn.hypot(ve), |(_, _, v)| v),
            course_rad: ve.atan2(vn),
        };
        let bytes = self.gnss.epoch(track, fix, &mut self.gnss_rng);
        Some(Chunk {
            t_s: t + self.cfg.gnss_latency_s,
            port: Port::Gnss,
            bytes,
        })
    }

    fn garbage_chunk(&mut self, port: Port, t_s: f64) -> Chunk {
        let n = 1 + (self.fault_rng.next_u64() % 64) as usize;
        let bytes = (0..n).map(|_| self.fault_rng.next_u64() as u8).collect();
        Chunk { t_s, port, bytes }
    }
}

/// Wraps into [0, 360) so that the one-decimal field never reads 360.0.
fn tenth_wrap(deg: f64) -> f64 {
    let d = deg.rem_euclid(360.0);
    if d >= 359.95 { 0.0 } else { d }
}

impl Iterator for Simulator {
    type Item = SimEvent;

    fn next(&mut self) -> Option<SimEvent> {
        if self.stall.is_none() {
            return self.next_event();
        }
        loop {
            if let Some(e) = self.stall.as_mut().and_then(|s| s.pop()) {
                return Some(e);
            }
            let ev = self.next_event();
            let end = ev.is_none();
            let stage = self.stall.as_mut()?;
            stage.push(ev);
            if end {
                return stage.pop();
            }
        }
    }
}

impl Simulator {
    /// Bytes lost to full port buffers in a host stall, by `Port::index`.
    pub fn stall_lost_bytes(&self) -> [u64; Port::COUNT] {
        self.stall
            .as_ref()
            .map_or([0; Port::COUNT], |s| s.lost_bytes)
    }

    /// The next event as the ports carry it (before any host stall).
    fn next_event(&mut self) -> Option<SimEvent> {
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
            let gnss_t = if self.gnss_k < self.gnss_frames {
                self.gnss_sample_time() + self.cfg.gnss_latency_s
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
            let first = imu_t.min(compass_t).min(gnss_t).min(truth_t).min(garbage_t);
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
            if gnss_t == first && compass_t != first {
                let chunk = self.gnss_chunk();
                self.gnss_k += 1;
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
    use crate::filter::model::rotation_body_from_level;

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

    /// With the hull following the waves, the GNSS velocity is the integral of the
    /// horizontal acceleration the IMU measures (turns included) plus, for an antenna off the
    /// roll centre, the rotation's ω × r: an inertial navigator aided by it sees one motion.
    #[test]
    fn the_gnss_velocity_is_the_integral_of_what_the_imu_measures() {
        assert!(gnss_velocity_mismatch([0.0; 3], true) < 0.02);
        // A 2.5 m mast: without its ω × r the GNSS velocity would be off by decimetres.
        let mast = [0.5, 0.0, -2.5];
        let with = gnss_velocity_mismatch(mast, true);
        let without = gnss_velocity_mismatch(mast, false);
        assert!(
            with < 0.02,
            "GNSS velocity off the IMU's integral by {with:.3} m/s"
        );
        assert!(
            without > 0.1,
            "the mast moved the antenna by only {without:.3} m/s"
        );
    }

    /// The largest difference, m/s, between the GNSS velocity's change since an early fix
    /// and the IMU's integrated acceleration's (plus the antenna's ω × r, if `arm_term`).
    fn gnss_velocity_mismatch(antenna_m: [f64; 3], arm_term: bool) -> f64 {
        let cfg = SimConfig {
            duration_s: 90.0,
            wave_following: 0.7,
            gnss_rate_hz: 5.0,
            gnss_latency_s: 0.0,
            gnss_speed_noise_mps: 0.0,
            accel_noise_mg: 0.0,
            accel_bias_mg: [0.0; 3],
            lever_arm_m: [0.0; 3],
            gnss_antenna_m: antenna_m,
            ..SimConfig::default()
        };
        let rate = cfg.imu_rate_hz;
        let sim = Simulator::new(cfg.clone());
        let motion = sim.motion().clone();
        let arm = |t: f64| {
            let m = motion.state(t);
            let v = Rotation3::from_euler_angles(m.att.x, m.att.y, m.att.z)
                * m.omega.cross(&Vector3::from(antenna_m));
            if arm_term { [v.x, v.y] } else { [0.0; 2] }
        };
        let mut framer = kvh::KvhFramer::new(cfg.imu_format);
        let mut gnss = crate::protocol::gnss::GnssReader::new();
        // Integrated horizontal acceleration (N, E) at each IMU sample, then the GNSS
        // velocities with their epochs.
        let (mut k, mut v, mut prev) = (0u64, [0.0f64; 2], None::<[f64; 2]>);
        let mut integral = Vec::new();
        let mut fixes = Vec::new();
        for ev in sim {
            let SimEvent::Chunk(c) = ev else { continue };
            match c.port {
                Port::Imu => framer.push(&c.bytes, |r| {
                    let f = r.expect("a valid frame").sample().accel_g;
                    let t = k as f64 / rate;
                    let m = motion.state(t);
                    let r_nb = rotation_body_from_level(m.att.x, m.att.y, m.att.z).transpose();
                    let f = Vector3::new(f64::from(f[0]), f64::from(f[1]), f64::from(f[2]));
                    let a = r_nb * f * sensors::STANDARD_GRAVITY;
                    let a = [a.x, a.y];
                    if let Some(p) = prev {
                        for i in 0..2 {
                            v[i] += 0.5 * (a[i] + p[i]) / rate;
                        }
                    }
                    prev = Some(a);
                    integral.push((t, v));
                    k += 1;
                }),
                Port::Gnss => gnss.push(&c.bytes, |r| {
                    if let Ok(r) = r {
                        if let (Some(s), Some(tr)) = (r.speed_mps, r.track_deg) {
                            let (sn, cs) = tr.to_radians().sin_cos();
                            fixes.push((c.t_s, [s * cs, s * sn]));
                        }
                    }
                }),
                _ => {}
            }
        }
        let at = |t: f64| {
            let i = integral[((t * rate).round() as usize).min(integral.len() - 1)].1;
            let r = arm(t);
            [i[0] + r[0], i[1] + r[1]]
        };
        let (t0, v0) = fixes[10];
        let i0 = at(t0);
        fixes[10..]
            .iter()
            .step_by(5)
            .map(|(t, vg)| {
                let i = at(*t);
                (0..2)
                    .map(|j| ((vg[j] - v0[j]) - (i[j] - i0[j])).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }

    /// A hull on a long swell moves in an orbit about its mean track, as linear waves do: its
    /// orbital velocity has no mean and its displacement stays within a few metres, through
    /// the turns. (The orbit once started from rest and drifted up to 140 m away.)
    #[test]
    fn the_orbit_stays_about_its_mean_track() {
        for seed in 1..=3 {
            let mut cfg = SimConfig {
                seed,
                duration_s: 300.0,
                ..SimConfig::default()
            };
            crate::tools::sim::Sea::new((5.0, 8.0), (3.0, 7.0), (0.5, 8.0), (0.5, 8.0))
                .following(0.7)
                .apply(&mut cfg);
            let sim = Simulator::new(cfg.clone());
            let (g, f) = (cfg.gravity_mps2, cfg.wave_following);
            let (dt, mut d, mut sum, mut peak_v) = (0.01, [0.0f64; 2], [0.0f64; 2], 0.0f64);
            let mut far = 0.0f64;
            let n = (cfg.duration_s / dt) as usize;
            for k in 0..n {
                let v = sensors::orbital_velocity(&sim.motion().state(k as f64 * dt), f, g);
                for i in 0..2 {
                    d[i] += v[i] * dt;
                    sum[i] += v[i];
                }
                peak_v = peak_v.max(v[0].hypot(v[1]));
                far = far.max(d[0].hypot(d[1]));
            }
            let mean = (sum[0].hypot(sum[1])) / n as f64;
            assert!(peak_v > 0.5, "seed {seed}: no orbit ({peak_v:.2} m/s)");
            assert!(
                mean < 0.05,
                "seed {seed}: mean orbital velocity {mean:.3} m/s"
            );
            assert!(far < 8.0, "seed {seed}: {far:.1} m from the mean track");
        }
    }

    #[test]
    fn default_trial_is_the_stream_it_always_was() {
        // Computed on the simulator before sea-state options existed: the default trial
        // (and so the accuracy table of docs/accuracy.md §1) must not move.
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

    /// Headings decoded from a trial's compass stream with the matching corrections, beside
    /// the true heading at each sentence's sampling instant.
    fn decoded_headings(cfg: &SimConfig) -> Vec<(f64, f64)> {
        let settings = crate::settings::ReplaySettings::for_simulation(cfg);
        let mut reader = compass::CompassReader::new(settings.compass_correction());
        let sim = Simulator::new(cfg.clone());
        let motion = sim.motion().clone();
        let lag = cfg.compass_lag_s;
        let mut out = Vec::new();
        for ev in sim {
            if let SimEvent::Chunk(c) = ev {
                if c.port == Port::Compass {
                    let truth = motion.state(c.t_s - lag).att.z.to_degrees();
                    reader.push(&c.bytes, |r| {
                        let h = r.expect("a valid sentence");
                        out.push((h.true_deg, truth.rem_euclid(360.0)));
                    });
                }
            }
        }
        assert_eq!(reader.stats().checksum_errors, 0);
        out
    }

    fn wrapped_diff(a: f64, b: f64) -> f64 {
        (a - b + 540.0).rem_euclid(360.0) - 180.0
    }

    #[test]
    fn hdt_and_hdm_round_trip_through_the_reader() {
        for sentence in [
            CompassSentence::Hdg,
            CompassSentence::Hdt,
            CompassSentence::Hdm,
        ] {
            let cfg = SimConfig {
                duration_s: 60.0,
                imu_rate_hz: 100.0,
                compass_sentence: sentence,
                compass_noise_deg: 0.0,
                compass_residual_deg: 0.0,
                ..SimConfig::default()
            };
            let got = decoded_headings(&cfg);
            assert_eq!(got.len(), 600, "{sentence:?}");
            // One decimal per field: HDG rounds three fields, HDT/HDM one.
            let tol = if sentence == CompassSentence::Hdg {
                0.16
            } else {
                0.06
            };
            for (decoded, truth) in got {
                let d = wrapped_diff(decoded, truth);
                assert!(d.abs() <= tol, "{sentence:?}: {decoded} vs {truth}");
            }
        }
    }

    #[test]
    fn unreported_deviation_curve_offsets_the_decoded_heading() {
        let base = SimConfig {
            duration_s: 30.0,
            imu_rate_hz: 100.0,
            compass_sentence: CompassSentence::Hdm,
            compass_noise_deg: 0.0,
            compass_residual_deg: 0.0,
            compass_uncompensated_deg: [1.0, 2.0, -1.5],
            ..SimConfig::default()
        };
        for (decoded, truth) in decoded_headings(&base) {
            let want = super::sensors::deviation_curve_deg(&base.compass_uncompensated_deg, truth);
            assert!((wrapped_diff(decoded, truth) - want).abs() < 0.1);
        }
    }

    #[test]
    fn truth_carries_the_moving_bias_the_gyro_sees() {
        let mut cfg = SimConfig {
            duration_s: 200.0,
            imu_rate_hz: 50.0,
            ..SimConfig::default()
        };
        crate::tools::sim::GyroClass::Mems.apply(&mut cfg);
        let sim = Simulator::new(cfg.clone());
        let first = sim.truth_at(0.0).bias_dps;
        assert_eq!(first, cfg.gyro_bias_dps);
        let last = sim.truth_at(200.0).bias_dps;
        assert!(
            (0..3).any(|i| (last[i] - first[i]).abs() > 1e-4),
            "{first:?} -> {last:?}"
        );
        // The drift has its own random stream: the compass bytes (drawn from the main stream
        // after the IMU's noise) are the same with and without it.
        let compass = |c: SimConfig| -> Vec<Vec<u8>> {
            Simulator::new(c)
                .filter_map(|e| match e {
                    SimEvent::Chunk(c) if c.port == Port::Compass => Some(c.bytes),
                    _ => None,
                })
                .collect()
        };
        let plain = SimConfig {
            gyro_bias_rw_dps_rt_s: 0.0,
            gyro_bias_gm_dps: 0.0,
            ..cfg.clone()
        };
        let (a, b) = (compass(plain), compass(cfg));
        assert_eq!(a.len(), 2000);
        assert_eq!(a, b);
    }

    /// A magnetic disturbance moves the compass's reading by its offset inside its window,
    /// and only there: the sentences stay valid, and every other byte is the same.
    #[test]
    fn a_magnetic_disturbance_offsets_the_compass_in_its_window_only() {
        let headings = |c: SimConfig| -> Vec<(f64, f64)> {
            Simulator::new(c)
                .filter_map(|e| match e {
                    SimEvent::Chunk(c) if c.port == Port::Compass => {
                        let line = String::from_utf8(c.bytes).ok()?;
                        let h = line.split(',').nth(1)?.parse::<f64>().ok()?;
                        Some((c.t_s, h))
                    }
                    _ => None,
                })
                .collect()
        };
        let plain = SimConfig {
            duration_s: 40.0,
            ..SimConfig::default()
        };
        let disturbed = SimConfig {
            faults: crate::tools::sim::Faults {
                compass_disturbance: Some((10.0, 20.0, -8.0)),
                ..Default::default()
            },
            ..plain.clone()
        };
        let (a, b) = (headings(plain), headings(disturbed));
        assert_eq!(a.len(), b.len());
        assert!(a.len() > 300);
        for ((t, h0), (_, h1)) in a.iter().zip(&b) {
            let d = (h1 - h0 + 540.0).rem_euclid(360.0) - 180.0;
            let want = if (10.0..30.0).contains(t) { -8.0 } else { 0.0 };
            // The compass's reading time is a little before its arrival; HDG has 0.1°.
            if (t - 10.0).abs() > 0.5 && (t - 30.0).abs() > 0.5 {
                assert!((d - want).abs() < 0.11, "t {t}: {h0} -> {h1}");
            }
        }
    }

    #[test]
    fn turn_radius_sets_the_turn_rate() {
        let cfg = SimConfig {
            speed_mps: 2.0,
            turn_radius_m: Some(20.0),
            ..SimConfig::default()
        };
        // 2 m/s on a 20 m radius is 0.1 rad/s: a 180° turn in 10π s.
        assert!((cfg.turn_duration_s() - 10.0 * std::f64::consts::PI).abs() < 1e-12);
        let track = Simulator::new(cfg).motion().track;
        let mid_turn = track.leg_s + 0.5 * track.turn_s;
        // The raised-cosine rate peaks at twice the mean, mid-turn.
        assert!((track.eval(mid_turn).1 - 0.2).abs() < 1e-9);
        let by_rate = SimConfig {
            turn_rate_dps: Some(6.0),
            ..SimConfig::default()
        };
        assert!((by_rate.turn_duration_s() - 30.0).abs() < 1e-12);
        let both = SimConfig {
            turn_rate_dps: Some(6.0),
            turn_radius_m: Some(5.0),
            ..SimConfig::default()
        };
        assert!(both.validate().unwrap_err().contains("turn_rate_dps"));
    }
}
