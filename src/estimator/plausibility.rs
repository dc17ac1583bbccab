//! Physical plausibility of each IMU sample, before the filter sees it.
//!
//! A frame with a valid CRC can still carry a number no boat and no unit can produce: a gyro
//! reading beyond the unit's range, an accelerometer beyond its range, or a gyro step between
//! consecutive samples that would need an angular acceleration no hull reaches. Those are
//! faults of the link or the sensor, not motion, and they must not reach the estimate. An
//! implausible axis is treated as invalid (the estimator holds its last value and widens σ).
//!
//! A step is judged against the last accepted sample, allowing `step_floor_dps` (sensor noise
//! and vibration) plus `max_angular_accel_dps2` × the time since. A step that persists for
//! `step_accept_after_s` is taken as real after all (a slam, or a sensor that changed), and
//! reported as such so that the estimator widens σ for what it held back.
//!
//! A rate taken after a hold (by the grown allowance or by persisting) may still be the
//! fault's: a spike longer than the hold is integrated as motion. Until the rate comes back
//! near the one before the hold (`step_floor_dps`), for at most `STEP_DOUBT_MAX_S`, the guard
//! adds up how far the difference has turned the axis: the attitude error the sample's
//! acceptance may have made, which the estimator hands to the attitude σ (`take_doubt`).
//!
//! A GNSS speed over ground is judged the same way: beyond the hull's top speed, or further
//! from the last accepted speed than `gnss_max_accel_mps2` allows in the time since, it is
//! not motion (a spoofer, a receiver's glitch) and no part of the report's motion is used.

use serde::{Deserialize, Serialize};

/// Plausibility limits (defaults: a KVH 1750/1775 class unit on a small boat).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlausibilityConfig {
    /// Gyro input range, deg/s: a larger reading is a fault.
    pub gyro_range_dps: f64,
    /// Accelerometer input range, g.
    pub accel_range_g: f64,
    /// Step allowed between consecutive gyro samples whatever the time between, deg/s
    /// (noise, vibration).
    pub step_floor_dps: f64,
    /// Largest angular acceleration a hull makes, deg/s².
    pub max_angular_accel_dps2: f64,
    /// A step that persists this long is real, s.
    pub step_accept_after_s: f64,
    /// The hull's top speed over ground, m/s: a GNSS speed beyond it is refused.
    pub gnss_max_speed_mps: f64,
    /// Largest change of speed over ground a hull makes, m/s²: a GNSS speed further from the
    /// last accepted one than this allows (plus `SPEED_STEP_FLOOR_MPS` of receiver noise) is
    /// refused.
    pub gnss_max_accel_mps2: f64,
}

impl Default for PlausibilityConfig {
    fn default() -> Self {
        Self {
            gyro_range_dps: 490.0,
            accel_range_g: 10.0,
            step_floor_dps: 5.0,
            max_angular_accel_dps2: 3000.0,
            step_accept_after_s: 0.02,
            gnss_max_speed_mps: 25.0,
            gnss_max_accel_mps2: 3.0,
        }
    }
}

/// What became of one gyro axis sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GyroVerdict {
    Accepted,
    /// Beyond the range: never used.
    OutOfRange,
    /// A step beyond the limit: held back for now.
    Step,
    /// A step that persisted: taken as real.
    StepAccepted,
}

/// Longest a rate taken after a hold stays in doubt, s: what lasts longer is a change of the
/// motion or of the sensor, for the aiding to judge (a spike's fault is shorter).
pub const STEP_DOUBT_MAX_S: f64 = 1.0;

/// A rate in doubt on one axis: the rate before the hold, how long since, and the rotation
/// the difference has made, rad.
#[derive(Clone, Copy, Debug)]
struct Doubt {
    before: f64,
    since_s: f64,
    turned: f64,
}

/// Per-axis memory of the last accepted gyro sample (rad/s, the IMU's own axes).
#[derive(Clone, Debug, Default)]
pub struct GyroGuard {
    last: [Option<f64>; 3],
    held_s: [f64; 3],
    doubt: [Option<Doubt>; 3],
    /// The variance the doubts added since the last `take_doubt`, rad², per axis.
    doubt_var: [f64; 3],
}

impl GyroGuard {
    /// Judges `rate_rps` on `axis`, `dt_s` after the previous sample.
    pub fn check(
        &mut self,
        cfg: &PlausibilityConfig,
        axis: usize,
        rate_rps: f64,
        dt_s: f64,
    ) -> GyroVerdict {
        if !rate_rps.is_finite() || rate_rps.abs() > cfg.gyro_range_dps.to_radians() {
            return GyroVerdict::OutOfRange;
        }
        let Some(last) = self.last[axis] else {
            self.last[axis] = Some(rate_rps);
            return GyroVerdict::Accepted;
        };
        let held = self.held_s[axis] + dt_s;
        let limit = (cfg.step_floor_dps + cfg.max_angular_accel_dps2 * held).to_radians();
        let verdict = if (rate_rps - last).abs() <= limit {
            GyroVerdict::Accepted
        } else if held + 1e-9 >= cfg.step_accept_after_s {
            GyroVerdict::StepAccepted
        } else {
            self.held_s[axis] = held;
            return GyroVerdict::Step;
        };
        if self.held_s[axis] > 0.0 && self.doubt[axis].is_none() {
            self.doubt[axis] = Some(Doubt {
                before: last,
                since_s: 0.0,
                turned: 0.0,
            });
        }
        self.last[axis] = Some(rate_rps);
        self.held_s[axis] = 0.0;
        self.weigh_doubt(cfg, axis, rate_rps, dt_s);
        verdict
    }

    /// Adds an accepted rate's difference from the rate before the hold to the axis's doubt,
    /// or ends the doubt (the rate is back, or it has lasted `STEP_DOUBT_MAX_S`).
    fn weigh_doubt(&mut self, cfg: &PlausibilityConfig, axis: usize, rate_rps: f64, dt_s: f64) {
        let Some(d) = self.doubt[axis].as_mut() else {
            return;
        };
        let off = rate_rps - d.before;
        if off.abs() <= cfg.step_floor_dps.to_radians() || d.since_s >= STEP_DOUBT_MAX_S {
            self.doubt[axis] = None;
            return;
        }
        let turned = d.turned + off.abs() * dt_s;
        self.doubt_var[axis] += turned * turned - d.turned * d.turned;
        d.turned = turned;
        d.since_s += dt_s;
    }

    /// The attitude variance the rates in doubt added since the last call, rad², about each
    /// IMU axis: together, the square of the rotation a fault taken as motion may have made.
    pub fn take_doubt(&mut self) -> [f64; 3] {
        std::mem::take(&mut self.doubt_var)
    }

    /// The rotation the rates now in doubt have made so far, rad, about each IMU axis (0 where
    /// none is in doubt).
    pub fn turned(&self) -> [f64; 3] {
        self.doubt.map(|d| d.map_or(0.0, |d| d.turned))
    }

    /// Forgets the history (after an outage the next sample starts afresh).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

/// A speed change allowed between two reports whatever the time between, m/s: a receiver's
/// speed noise (a few cm/s to a few dm/s) and the waves' orbital motion in it.
pub const SPEED_STEP_FLOOR_MPS: f64 = 0.5;
/// The acceleration allowance grows with the time since the last accepted speed for at most
/// this long, s: a stream of refused speeds does not become believable by lasting.
pub const SPEED_ALLOWANCE_MAX_S: f64 = 2.0;
/// Without an accepted speed for this long (an outage, a lost fix, a receiver that insists),
/// the next speed within the hull's top speed starts afresh, s.
pub const SPEED_RESTART_AFTER_S: f64 = 30.0;

/// Memory of the last accepted GNSS speed over ground.
#[derive(Clone, Copy, Debug, Default)]
pub struct SpeedGuard {
    /// The last accepted speed, m/s, and its IMU time, s.
    last: Option<(f64, f64)>,
}

impl SpeedGuard {
    /// Whether `speed_mps`, reported at IMU time `t_s`, is a speed this hull can have.
    pub fn check(&mut self, cfg: &PlausibilityConfig, speed_mps: f64, t_s: f64) -> bool {
        if !(speed_mps.is_finite() && speed_mps >= 0.0 && speed_mps <= cfg.gnss_max_speed_mps) {
            return false;
        }
        let plausible = match self.last {
            Some((v0, t0)) if t_s - t0 < SPEED_RESTART_AFTER_S => {
                let span = (t_s - t0).clamp(0.0, SPEED_ALLOWANCE_MAX_S);
                (speed_mps - v0).abs() <= SPEED_STEP_FLOOR_MPS + cfg.gnss_max_accel_mps2 * span
            }
            _ => true,
        };
        if plausible {
            self.last = Some((speed_mps, t_s));
        }
        plausible
    }

    /// Forgets the last speed (a report saying the fix is lost: the next fix starts afresh).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// True when an accelerometer reading (g) is within the unit's range.
pub fn accel_plausible(cfg: &PlausibilityConfig, accel_g: f64) -> bool {
    accel_g.is_finite() && accel_g.abs() <= cfg.accel_range_g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_steps_and_a_persistent_step() {
        let cfg = PlausibilityConfig::default();
        let mut g = GyroGuard::default();
        let dt = 0.001;
        assert_eq!(g.check(&cfg, 0, 0.1, dt), GyroVerdict::Accepted);
        assert_eq!(g.check(&cfg, 0, 1e38, dt), GyroVerdict::OutOfRange);
        assert_eq!(g.check(&cfg, 0, 100.0, dt), GyroVerdict::OutOfRange);
        assert_eq!(g.check(&cfg, 0, f64::NAN, dt), GyroVerdict::OutOfRange);
        // Within the step limit (5 + 3000·0.001 = 8 deg/s) of the last accepted sample.
        assert_eq!(
            g.check(&cfg, 0, 0.1 + 7f64.to_radians(), dt),
            GyroVerdict::Accepted
        );
        // A 200 deg/s jump is held back, then taken as real once it has lasted 20 ms.
        let jump = 200f64.to_radians();
        let mut verdicts = Vec::new();
        for _ in 0..25 {
            verdicts.push(g.check(&cfg, 0, jump, dt));
        }
        let held = verdicts.iter().filter(|v| **v == GyroVerdict::Step).count();
        assert_eq!(held, 19, "{verdicts:?}");
        assert_eq!(verdicts[19], GyroVerdict::StepAccepted);
        assert!(verdicts[20..].iter().all(|v| *v == GyroVerdict::Accepted));
        // Other axes are independent.
        assert_eq!(g.check(&cfg, 2, -0.3, dt), GyroVerdict::Accepted);
    }

    #[test]
    fn a_rate_taken_after_a_hold_is_in_doubt_for_what_it_turned() {
        let cfg = PlausibilityConfig::default();
        let mut g = GyroGuard::default();
        let dt = 0.001;
        let base = 0.05;
        g.check(&cfg, 0, base, dt);
        // A 1 rad/s spike for 100 frames: held until the allowance takes it, then integrated.
        let mut accepted = 0;
        for _ in 0..100 {
            if g.check(&cfg, 0, 1.0, dt) != GyroVerdict::Step {
                accepted += 1;
            }
        }
        let during = g.take_doubt();
        let turned = f64::from(accepted) * dt * (1.0 - base);
        assert!(
            (during[0] - turned * turned).abs() < 1e-12,
            "{during:?} {turned}"
        );
        assert!((g.turned()[0] - turned).abs() < 1e-12, "{:?}", g.turned());
        assert_eq!((during[1], during[2]), (0.0, 0.0));
        // Back to the rate before (after its own hold): the doubt ends, nothing more added.
        for _ in 0..100 {
            g.check(&cfg, 0, base, dt);
        }
        assert_eq!(g.take_doubt(), [0.0; 3]);
        assert_eq!(g.turned(), [0.0; 3]);
        // A rate that stays changed is in doubt for STEP_DOUBT_MAX_S only.
        for _ in 0..3000 {
            g.check(&cfg, 0, 0.5, dt);
        }
        let lasting = g.take_doubt()[0].sqrt();
        let expected = (0.5 - base) * STEP_DOUBT_MAX_S;
        assert!(
            (lasting - expected).abs() < 0.05 * expected,
            "{lasting} {expected}"
        );
        // A fast but possible motion is never held, so never in doubt.
        let mut h = GyroGuard::default();
        for k in 0..5000 {
            let rate = 1.0 * (std::f64::consts::TAU * f64::from(k) * dt).sin();
            h.check(&cfg, 1, rate, dt);
        }
        assert_eq!(h.take_doubt(), [0.0; 3]);
    }

    #[test]
    fn a_fast_but_possible_wave_passes() {
        // 60 deg/s amplitude at a 1 s period: 377 deg/s² at most, well inside the limit.
        let cfg = PlausibilityConfig::default();
        let mut g = GyroGuard::default();
        let w = std::f64::consts::TAU;
        for k in 0..5000 {
            let t = f64::from(k) * 0.001;
            let rate = 60f64.to_radians() * (w * t).sin();
            assert_eq!(g.check(&cfg, 1, rate, 0.001), GyroVerdict::Accepted, "{t}");
        }
    }

    #[test]
    fn gnss_speeds_beyond_the_hull_or_its_acceleration_are_refused() {
        let cfg = PlausibilityConfig::default();
        let mut g = SpeedGuard::default();
        // 500 kn from the first report: never a start.
        assert!(!g.check(&cfg, 257.2, 0.0));
        assert!(!g.check(&cfg, f64::NAN, 0.0));
        assert!(!g.check(&cfg, -0.1, 0.0));
        // A boat at 2 m/s speeding up at 2.5 m/s² (5 Hz): every report taken.
        for k in 0..20 {
            let t = 1.0 + f64::from(k) * 0.2;
            assert!(g.check(&cfg, 2.0 + 2.5 * (t - 1.0), t), "{t}");
        }
        let (v, t) = (2.0 + 2.5 * 3.8, 4.8);
        // A spoofed jump of 13 m/s, held for 20 s: refused all along, however long it lasts.
        for k in 1..=100 {
            let tk = t + f64::from(k) * 0.2;
            assert!(!g.check(&cfg, v + 13.0, tk), "{tk}");
        }
        // The true speed again (changed by 3 m/s meanwhile): taken.
        assert!(g.check(&cfg, v + 3.0, t + 20.2));
        // After 30 s without an accepted speed a new level starts afresh; a lost fix too.
        assert!(g.check(&cfg, 20.0, t + 51.0));
        g.reset();
        assert!(g.check(&cfg, 1.0, t + 51.2));
    }

    #[test]
    fn accel_range() {
        let cfg = PlausibilityConfig::default();
        assert!(accel_plausible(&cfg, -1.0));
        assert!(!accel_plausible(&cfg, 11.0));
        assert!(!accel_plausible(&cfg, f64::INFINITY));
    }
}
