//! GNSS aiding of the accelerometer observation (docs/model.md §6.3): the receiver's speed
//! over ground replaces the configured constant in the turn term, and its rate of change is
//! the boat's along-track (surge) acceleration, both subtracted from the specific force
//! before the filter takes it as gravity.
//!
//! A report is used only when its receiver says the fix is valid (the reader gives a speed
//! only then). When reports stop, or the fix is lost, the GNSS speed is held for
//! [`FRESH_S`] and then faded over [`FADE_S`] into the fallback (the configured speed, or
//! none), so the filter's observation does not step; the status says `gnss` while any GNSS
//! share is in use. Pure: times are the estimator's IMU time.

use nalgebra::Vector3;

use super::compensation::LowPass;
use super::plausibility::{PlausibilityConfig, SpeedGuard};
use crate::filter::model::Trig;
use crate::protocol::gnss::{FixMode, GnssReport};

/// A GNSS speed is used as is for this long after the report that gave it, s (a 1 Hz
/// receiver that misses one epoch is still fresh).
pub const FRESH_S: f64 = 2.0;
/// Then faded linearly into the fallback over this long, s.
pub const FADE_S: f64 = 5.0;
/// Two speeds further apart than this give no surge acceleration (a gap in the reports), s.
pub const SURGE_MAX_DT_S: f64 = 1.5;
/// Time constant of the surge acceleration's low-pass, s: a 0.05 m/s σ speed at 5 Hz
/// differenced is ≈ 0.35 m/s² of noise, this brings it to ≈ 0.03 m/s² (0.2° of tilt if it were
/// all taken as gravity, and it is not: the filter averages it further).
pub const SURGE_TAU_S: f64 = 1.0;
/// Largest surge acceleration believed, m/s² (a planing boat's hard acceleration is ≈ 3).
pub const SURGE_MAX_MPS2: f64 = 5.0;

/// What the turn term's speed comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Aiding {
    /// The GNSS receiver's speed over ground (fresh, or fading into the fallback).
    Gnss,
    /// The configured constant speed (`estimator.speed_mps`).
    Configured,
    /// Neither: the turn's centripetal acceleration is not removed.
    #[default]
    None,
}

impl Aiding {
    /// The word in the status message.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Gnss => "gnss",
            Self::Configured => "configured",
            Self::None => "none",
        }
    }
}

/// The horizontal motion known this frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Horizontal {
    /// Speed for the turn term, m/s (None: no turn term).
    pub speed_mps: Option<f64>,
    /// Along-track acceleration, m/s² (0 without GNSS).
    pub surge_mps2: f64,
    pub aiding: Aiding,
}

/// Counters of the GNSS reports the estimator was given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct AidingStats {
    /// Reports with a valid speed, used.
    pub gnss_speeds: u64,
    /// Reports saying there is no fix.
    pub gnss_no_fix: u64,
    /// Times the aiding went from GNSS to the fallback (an outage, a lost fix).
    pub gnss_lapses: u64,
    /// Reports whose speed no hull can have (beyond `plausibility.gnss_max_speed_mps`, or a
    /// jump beyond `gnss_max_accel_mps2`): their speed, course and climb not used.
    pub gnss_speeds_refused: u64,
}

/// The aiding as the status message shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssView {
    pub stats: AidingStats,
    /// The fix the receiver last stated (None before any report stated one).
    pub fix: Option<FixMode>,
    /// The latest valid speed over ground, m/s, and its course over ground, deg.
    pub speed_mps: Option<f64>,
    pub track_deg: Option<f64>,
    /// The receiver's satellites used, HDOP, vertical speed and speed error (m/s), as last
    /// stated.
    pub satellites: Option<u32>,
    pub hdop: Option<f64>,
    pub climb_mps: Option<f64>,
    pub speed_err_mps: Option<f64>,
}

/// The GNSS aiding state.
#[derive(Clone, Debug, Default)]
pub struct GnssAiding {
    /// The latest valid speed and its IMU time.
    latest: Option<(f64, f64)>,
    /// Course over ground of the latest valid report, deg, when it gave one.
    track_deg: Option<f64>,
    surge: LowPass,
    fix: Option<FixMode>,
    /// The receiver's quality as last stated: satellites used, HDOP, vertical speed (m/s) and
    /// speed error (gpsd's `eps`, 95 %, m/s). The speed error is shown, not used to reject a
    /// speed: gpsd derives it from assumed range errors and stated 100 m/s for fixes whose
    /// speed was good to centimetres a second (gpsd 3.22, from a simulated log).
    satellites: Option<u32>,
    hdop: Option<f64>,
    climb_mps: Option<f64>,
    speed_err_mps: Option<f64>,
    /// Whether the last frame used GNSS (for counting lapses).
    was_gnss: bool,
    guard: SpeedGuard,
    stats: AidingStats,
}

impl GnssAiding {
    /// The report as the estimator may use it, at IMU time `t_s`: its speed, course and climb
    /// removed (and counted) when the speed is not one the hull can have (`SpeedGuard`). A
    /// report saying the fix is lost makes the next speed start afresh.
    pub fn screen(&mut self, r: &GnssReport, t_s: f64, cfg: &PlausibilityConfig) -> GnssReport {
        if r.mode == Some(FixMode::None) {
            self.guard.reset();
        }
        match r.speed_mps {
            Some(v) if !self.guard.check(cfg, v, t_s) => {
                self.stats.gnss_speeds_refused += 1;
                GnssReport {
                    speed_mps: None,
                    track_deg: None,
                    climb_mps: None,
                    ..*r
                }
            }
            _ => *r,
        }
    }

    /// One report from the receiver, at IMU time `t_s`.
    pub fn on_report(&mut self, r: &GnssReport, t_s: f64) {
        if let Some(mode) = r.mode {
            self.fix = Some(mode);
        }
        self.satellites = r.satellites_used.or(self.satellites);
        self.hdop = r.hdop.or(self.hdop);
        self.climb_mps = r.climb_mps.or(self.climb_mps);
        self.speed_err_mps = r.speed_err_mps.or(self.speed_err_mps);
        if r.mode == Some(FixMode::None) {
            self.stats.gnss_no_fix += 1;
            return;
        }
        let Some(v) = r.speed_mps.filter(|v| v.is_finite() && *v >= 0.0) else {
            return;
        };
        if let Some((v0, t0)) = self.latest {
            let dt = t_s - t0;
            if dt > 1e-3 && dt <= SURGE_MAX_DT_S {
                let a = ((v - v0) / dt).clamp(-SURGE_MAX_MPS2, SURGE_MAX_MPS2);
                self.surge.update(a, dt, SURGE_TAU_S);
            } else if dt > SURGE_MAX_DT_S {
                // After a gap the old mean says nothing of the boat now.
                self.surge = LowPass::default();
            }
        }
        self.latest = Some((v, t_s));
        self.track_deg = r.track_deg;
        self.stats.gnss_speeds += 1;
    }

    /// The horizontal motion at IMU time `t_s`, with `fallback_mps` (the configured speed)
    /// where GNSS gives none.
    pub fn horizontal(&mut self, t_s: f64, fallback_mps: Option<f64>) -> Horizontal {
        let share = self.latest.map_or(0.0, |(_, t0)| gnss_share(t_s - t0));
        let gnss = share > 0.0;
        if self.was_gnss && !gnss {
            self.stats.gnss_lapses += 1;
        }
        self.was_gnss = gnss;
        let Some((v, _)) = self.latest.filter(|_| gnss) else {
            return Horizontal {
                speed_mps: fallback_mps,
                surge_mps2: 0.0,
                aiding: if fallback_mps.is_some() {
                    Aiding::Configured
                } else {
                    Aiding::None
                },
            };
        };
        let speed = if share >= 1.0 {
            v
        } else {
            share * v + (1.0 - share) * fallback_mps.unwrap_or(0.0)
        };
        Horizontal {
            speed_mps: Some(speed),
            surge_mps2: share * self.surge.value(),
            aiding: Aiding::Gnss,
        }
    }

    /// The fix the receiver last stated.
    pub fn fix(&self) -> Option<FixMode> {
        self.fix
    }

    pub fn stats(&self) -> AidingStats {
        self.stats
    }

    /// What the status message shows of the aiding.
    pub fn view(&self) -> GnssView {
        GnssView {
            stats: self.stats,
            fix: self.fix,
            speed_mps: self.latest.map(|(v, _)| v),
            track_deg: self.latest.and(self.track_deg),
            satellites: self.satellites,
            hdop: self.hdop,
            climb_mps: self.climb_mps,
            speed_err_mps: self.speed_err_mps,
        }
    }
}

/// The GNSS share of the speed `age_s` after its report: 1 while fresh, then down to 0.
fn gnss_share(age_s: f64) -> f64 {
    if age_s <= FRESH_S {
        1.0
    } else {
        (1.0 - (age_s - FRESH_S) / FADE_S).max(0.0)
    }
}

/// Specific force of an along-track acceleration `a` (level, along the heading) in body axes,
/// m/s²: the first column of the body-from-heading-frame rotation, times `a`.
#[inline]
pub fn surge_accel(a: f64, trig: &Trig) -> Vector3<f64> {
    Vector3::new(
        a * trig.cos_pitch,
        a * trig.sin_roll * trig.sin_pitch,
        a * trig.cos_roll * trig.sin_pitch,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::gnss::GnssSentence;

    fn report(mode: FixMode, speed: Option<f64>) -> GnssReport {
        GnssReport {
            sentence: GnssSentence::Rmc,
            mode: Some(mode),
            time_unix_s: None,
            speed_mps: speed,
            track_deg: speed.map(|_| 90.0),
            climb_mps: None,
            speed_err_mps: None,
            satellites_used: None,
            hdop: None,
            lat_lon_deg: None,
            variation_deg: None,
            heading_deg: None,
            source: crate::protocol::source::SourceName::new("GP"),
        }
    }

    #[test]
    fn without_reports_the_configured_speed_or_none() {
        let mut a = GnssAiding::default();
        let h = a.horizontal(10.0, Some(1.5));
        assert_eq!(
            (h.speed_mps, h.surge_mps2, h.aiding),
            (Some(1.5), 0.0, Aiding::Configured)
        );
        let h = a.horizontal(10.0, None);
        assert_eq!((h.speed_mps, h.aiding), (None, Aiding::None));
    }

    #[test]
    fn a_steady_acceleration_is_learnt_and_an_outage_fades_without_a_step() {
        let mut a = GnssAiding::default();
        // 5 Hz, speeding up at 0.2 m/s² from 1 m/s.
        let mut t = 0.0;
        while t < 20.0 {
            a.on_report(&report(FixMode::Fix3d, Some(1.0 + 0.2 * t)), t);
            t += 0.2;
        }
        let last = t - 0.2;
        let h = a.horizontal(last, Some(1.5));
        assert_eq!(h.aiding, Aiding::Gnss);
        assert!((h.speed_mps.unwrap() - (1.0 + 0.2 * last)).abs() < 1e-9);
        assert!((h.surge_mps2 - 0.2).abs() < 1e-3, "{}", h.surge_mps2);
        // Reports stop: held, then faded into the fallback in steps no larger than the fade
        // rate allows at 1 kHz.
        let mut prev = h.speed_mps.unwrap();
        let mut k = 0;
        loop {
            let now = last + f64::from(k) * 1e-3;
            let h = a.horizontal(now, Some(1.5));
            let v = h.speed_mps.unwrap();
            assert!((v - prev).abs() < 1e-2, "step {prev} → {v} at {now}");
            prev = v;
            if h.aiding != Aiding::Gnss {
                assert!(now - last >= FRESH_S + FADE_S - 2e-3);
                assert_eq!(v, 1.5);
                break;
            }
            k += 1;
        }
        assert_eq!(a.stats().gnss_lapses, 1);
    }

    #[test]
    fn a_report_without_a_fix_is_counted_and_not_used() {
        let mut a = GnssAiding::default();
        a.on_report(&report(FixMode::None, None), 0.0);
        // A reader never gives a speed with no fix; if one came, it is still not used.
        a.on_report(&report(FixMode::None, Some(3.0)), 0.2);
        assert_eq!(a.stats().gnss_no_fix, 2);
        assert_eq!(a.stats().gnss_speeds, 0);
        assert_eq!(a.horizontal(0.3, None).aiding, Aiding::None);
        assert_eq!(a.fix(), Some(FixMode::None));
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            a.on_report(&report(FixMode::Fix3d, Some(bad)), 0.4);
        }
        assert_eq!(a.stats().gnss_speeds, 0);
        // The receiver's quality is kept until a report states it again; a stated speed error
        // does not stop the speed being used.
        let vague = GnssReport {
            speed_err_mps: Some(5.0),
            satellites_used: Some(4),
            hdop: Some(9.9),
            climb_mps: Some(0.2),
            ..report(FixMode::Fix3d, Some(3.0))
        };
        a.on_report(&vague, 0.6);
        assert_eq!(a.stats().gnss_speeds, 1);
        let v = a.view();
        assert_eq!(
            (v.satellites, v.hdop, v.climb_mps, v.speed_err_mps),
            (Some(4), Some(9.9), Some(0.2), Some(5.0))
        );
        a.on_report(&report(FixMode::Fix3d, Some(3.0)), 0.8);
        assert_eq!(a.stats().gnss_speeds, 2);
        assert_eq!(
            a.view().satellites,
            Some(4),
            "kept until a report states it"
        );
    }

    #[test]
    fn surge_of_a_level_boat_is_along_body_x_and_tilts_with_pitch() {
        let level = Trig::new(0.0, 0.0);
        assert!((surge_accel(0.5, &level) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        let nose_up = Trig::new(0.0, 0.1);
        let f = surge_accel(1.0, &nose_up);
        // Horizontal forward, seen from a nose-up body, points below its x axis (z down).
        assert!((f.norm() - 1.0).abs() < 1e-12 && f.z > 0.0);
    }
}
