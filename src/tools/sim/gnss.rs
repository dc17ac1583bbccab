//! The simulated GNSS receiver: at each epoch, what a receiver on the boat would send (RMC,
//! VTG and GGA in one burst, as receivers do), with speed noise, its latency, a stretch
//! without a fix and outages (`Faults::gnss_no_fix`, `Faults::gnss_outage`). Pure: the
//! scenario asks for an epoch's bytes and schedules them.

use super::rng::Rng;
use crate::protocol::gnss;

/// UTC of the trial's time zero: 2026-06-01T00:00:00Z, s since the Unix epoch.
pub const TRIAL_START_UNIX_S: f64 = 1_780_272_000.0;
/// Where the trial starts when the trial has no latitude: off the source report's test site.
pub const START_LAT_LON_DEG: [f64; 2] = [34.7, 137.7];
/// Metres per degree of latitude (a sphere of the mean Earth radius is close enough here).
const M_PER_DEG: f64 = 111_195.0;
/// Satellites and HDOP the receiver reports with a fix.
const SATELLITES: u32 = 12;
const HDOP: f64 = 0.9;
/// Antenna height above sea level, m.
const ALTITUDE_M: f64 = 2.0;
/// The talker: a multi-constellation receiver.
const TALKER: &str = "GN";

/// The receiver's state between epochs: where the boat is.
#[derive(Clone, Debug)]
pub struct Receiver {
    lat_lon_deg: [f64; 2],
    last_t_s: f64,
    speed_noise_mps: f64,
    /// The magnetic variation its RMC states (the trial's), deg.
    variation_deg: f64,
}

/// The true horizontal motion at an epoch.
#[derive(Clone, Copy, Debug)]
pub struct Track {
    pub t_s: f64,
    pub speed_mps: f64,
    pub course_rad: f64,
}

impl Receiver {
    /// A receiver at `latitude_deg` (or off the report's site) whose RMC states
    /// `variation_deg`, as a receiver states its own model's.
    pub fn new(latitude_deg: Option<f64>, speed_noise_mps: f64, variation_deg: f64) -> Self {
        let lat = latitude_deg.unwrap_or(START_LAT_LON_DEG[0]);
        Self {
            lat_lon_deg: [lat, START_LAT_LON_DEG[1]],
            last_t_s: 0.0,
            speed_noise_mps,
            variation_deg,
        }
    }

    /// Moves the boat to `now` (at its speed and course there: the epochs are short) and
    /// returns the sentences of the epoch, or those of an epoch without a fix when `fix` is
    /// false.
    pub fn epoch(&mut self, now: Track, fix: bool, rng: &mut Rng) -> Vec<u8> {
        let dt = (now.t_s - self.last_t_s).max(0.0);
        self.last_t_s = now.t_s;
        let (s, c) = now.course_rad.sin_cos();
        let d = now.speed_mps * dt;
        self.lat_lon_deg[0] += d * c / M_PER_DEG;
        self.lat_lon_deg[1] += d * s / (M_PER_DEG * self.lat_lon_deg[0].to_radians().cos());
        let utc = TRIAL_START_UNIX_S + now.t_s;
        // Velocity noise on each horizontal axis, so speed and track carry it as a receiver's
        // do (track noise grows as the boat slows).
        let vn = now.speed_mps * c + rng.normal() * self.speed_noise_mps;
        let ve = now.speed_mps * s + rng.normal() * self.speed_noise_mps;
        let speed = vn.hypot(ve);
        let track = ve.atan2(vn).to_degrees().rem_euclid(360.0);
        // Two decimals must not read 360.00.
        let track = if track >= 359.995 { 0.0 } else { track };
        let pos = self.lat_lon_deg;
        let variation = Some(self.variation_deg);
        let mut out = gnss::encode_rmc_stating(TALKER, utc, pos, speed, track, fix, variation);
        out.push_str(&gnss::encode_vtg(TALKER, speed, track, fix));
        out.push_str(&gnss::encode_gga(
            TALKER,
            utc,
            pos,
            u8::from(fix),
            if fix { SATELLITES } else { 0 },
            if fix { HDOP } else { 99.9 },
            ALTITUDE_M,
        ));
        out.into_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::gnss::{FixMode, GnssReader};

    #[test]
    fn an_epoch_reads_back_as_the_true_speed_and_course() {
        let mut r = Receiver::new(Some(34.7), 0.0, -7.3);
        let mut rng = Rng::new(1);
        let bytes = r.epoch(
            Track {
                t_s: 1.0,
                speed_mps: 2.0,
                course_rad: 30f64.to_radians(),
            },
            true,
            &mut rng,
        );
        let mut reader = GnssReader::new();
        let mut reports = Vec::new();
        reader.push(&bytes, |r| reports.push(r.unwrap()));
        assert_eq!(reports.len(), 3);
        for rep in &reports[..2] {
            assert!((rep.speed_mps.unwrap() - 2.0).abs() < 1e-3, "{rep:?}");
            assert!((rep.track_deg.unwrap() - 30.0).abs() < 0.01, "{rep:?}");
        }
        assert_eq!(reports[0].time_unix_s, Some(TRIAL_START_UNIX_S + 1.0));
        assert_eq!(reports[0].variation_deg, Some(-7.3));
        let no_fix = r.epoch(
            Track {
                t_s: 1.2,
                speed_mps: 2.0,
                course_rad: 0.0,
            },
            false,
            &mut rng,
        );
        reports.clear();
        reader.push(&no_fix, |r| reports.push(r.unwrap()));
        assert!(reports.iter().all(|r| r.speed_mps.is_none()));
        assert!(reports.iter().any(|r| r.mode == Some(FixMode::None)));
    }
}
