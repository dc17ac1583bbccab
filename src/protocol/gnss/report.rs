//! What one GNSS line says, whichever format carried it: the [`GnssReport`], the fix it
//! states, why a line gave none ([`GnssError`]), the reader's counters, and the range checks
//! that every decoder applies to speed, course and HDOP.

use crate::protocol::source::SourceName;

/// The receiver's fix, as NMEA (GGA quality, RMC status) or gpsd (`mode`) states it.
///
/// NMEA does not say 2-D or 3-D as gpsd does; the mapping (docs/wire-formats.md §3.4): a
/// valid RMC or VTG is `Fix2d` (a valid fix is at least two-dimensional; gpsd itself raises
/// its mode to 2-D on a valid RMC); a GGA of quality 1-5 is `Fix3d` when it gives an altitude,
/// else `Fix2d` (gpsd's rule); an invalid line is `None`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FixMode {
    /// No fix: position and velocity are not to be used.
    None,
    /// A two-dimensional fix (or, from RMC and VTG, a valid fix of unstated dimension).
    #[serde(rename = "2d")]
    Fix2d,
    /// A three-dimensional fix.
    #[serde(rename = "3d")]
    Fix3d,
}

impl FixMode {
    /// The word in the status message (`none`, `2d`, `3d`).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Fix2d => "2d",
            Self::Fix3d => "3d",
        }
    }
}

/// Which line a report came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum GnssSentence {
    /// NMEA recommended minimum: status, time and date, position, speed and course.
    Rmc,
    /// NMEA course and speed over ground.
    Vtg,
    /// NMEA fix data: time of day, position, quality, satellites, HDOP, altitude.
    Gga,
    /// NMEA time and date.
    Zda,
    /// gpsd's time-position-velocity report.
    Tpv,
    /// gpsd's sky view (satellites, dilution of precision).
    Sky,
    /// A dual-antenna receiver's true heading on the GNSS stream: HDT, THS or `$PASHR`.
    Heading,
    /// gpsd's attitude report (its `heading`, true).
    Att,
}

/// What one line said. A field the line does not carry, or leaves empty, is `None`.
///
/// `speed_mps` and `track_deg` are `Some` only when the line itself says the fix is valid
/// (RMC status `A` or `D` and an FAA mode, if any, of a real fix; VTG with such an FAA mode;
/// TPV `mode` 2 or 3), and are then finite, speed ≥ 0, track in [0, 360).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssReport {
    pub sentence: GnssSentence,
    /// The fix, where the line states one (RMC status A/V, VTG FAA mode, GGA quality, TPV
    /// mode); `Some(FixMode::None)` when it says there is none.
    pub mode: Option<FixMode>,
    /// UTC of the fix, s since the Unix epoch (RMC date + time, ZDA, TPV `time`), given even
    /// when the line says there is no fix (the receiver's clock may still run). GGA and VTG
    /// carry no date, so none.
    pub time_unix_s: Option<f64>,
    /// Speed over ground, m/s (RMC, VTG, TPV `speed`).
    pub speed_mps: Option<f64>,
    /// Course over ground, true, deg in [0, 360) (RMC, VTG, TPV `track`).
    pub track_deg: Option<f64>,
    /// Vertical speed, m/s, up positive (TPV `climb`).
    pub climb_mps: Option<f64>,
    /// Speed error estimate (95 %), m/s (TPV `eps`).
    pub speed_err_mps: Option<f64>,
    /// Satellites used in the fix (GGA, SKY `uSat` or the count of `used` satellites).
    pub satellites_used: Option<u32>,
    /// Horizontal dilution of precision (GGA, SKY `hdop`).
    pub hdop: Option<f64>,
    /// Latitude and longitude of a valid fix, deg, N and E positive (RMC, GGA, TPV
    /// `lat`/`lon`): where the World Magnetic Model's declination is taken.
    pub lat_lon_deg: Option<[f64; 2]>,
    /// The magnetic variation the receiver states, deg, E positive (RMC, TPV `magvar`).
    pub variation_deg: Option<f64>,
    /// True heading, deg in [0, 360): a dual-antenna receiver's HDT, THS or `$PASHR` on the
    /// GNSS stream, or gpsd's ATT `heading`; `None` when the line says it is not valid.
    pub heading_deg: Option<f64>,
    /// The receiver it came from, for one receiver per port: an NMEA sentence's talker
    /// (`GN`), or the end of gpsd's `device` (`ttyUSB0`; `gpsd` without one).
    pub source: SourceName,
}

impl GnssReport {
    /// A report of `sentence` with nothing in it.
    pub(super) fn empty(sentence: GnssSentence) -> Self {
        Self {
            sentence,
            mode: None,
            time_unix_s: None,
            speed_mps: None,
            track_deg: None,
            climb_mps: None,
            speed_err_mps: None,
            satellites_used: None,
            hdop: None,
            lat_lon_deg: None,
            variation_deg: None,
            heading_deg: None,
            source: SourceName::new(""),
        }
    }
}

/// Why a line did not yield a report. Owns its evidence; never borrows the line.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum GnssError {
    /// The checksum after `*` does not match the XOR of the sentence.
    #[error("bad checksum: calculated {calculated:02X}, found {found:02X}")]
    Checksum {
        /// XOR of the bytes between `$` and `*`.
        calculated: u8,
        /// The two hex digits after `*`.
        found: u8,
    },
    /// A line that is neither a well-formed sentence nor gpsd JSON.
    #[error("malformed line: {reason}")]
    Malformed {
        /// What was wrong.
        reason: String,
    },
    /// A line longer than `limit`, discarded: [`LINE_MAX_LEN`](super::LINE_MAX_LEN) for any line, or
    /// [`SENTENCE_MAX_LEN`](super::SENTENCE_MAX_LEN) for an NMEA sentence.
    #[error("line too long: {len} bytes, limit {limit}")]
    TooLong {
        /// Length of the line without CR LF (from its `$`, for a sentence).
        len: usize,
        /// The limit it broke.
        limit: usize,
    },
    /// A well-formed sentence or gpsd report that is not read here (normal traffic: GSV,
    /// GSA, proprietary sentences; gpsd's VERSION, DEVICES, WATCH, ...).
    #[error("{name}: unsupported")]
    Unsupported {
        /// Talker and sentence type (`GPGSV`), the proprietary address (`PUBX`), or the gpsd
        /// class (`VERSION`).
        name: String,
    },
    /// gpsd's `ERROR` report (a refused command, for example); counted with the unsupported
    /// lines, kept apart so that the caller can log gpsd's message.
    #[error("gpsd error: {message}")]
    Gpsd {
        /// gpsd's `message`.
        message: String,
    },
    /// A line of a type read here with a field that is not what that field may hold.
    #[error("{sentence} {field}: {reason}")]
    BadField {
        /// Talker and sentence type (`GPRMC`) or gpsd class (`TPV`).
        sentence: String,
        /// The field, as named in docs/wire-formats.md §3 (`speed`, `track`, `time`, ...).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A line starting with `{` that is not a JSON object with a string `class`.
    #[error("invalid json: {reason}")]
    InvalidJson {
        /// serde_json's message.
        reason: String,
    },
}

impl GnssError {
    /// Whether this is normal traffic (a sentence or gpsd report not read here: GSV, AIS,
    /// gpsd's VERSION greeting), to be counted and not warned of. gpsd's `ERROR` is not: it
    /// says a command was refused.
    pub fn is_normal_traffic(&self) -> bool {
        matches!(self, Self::Unsupported { .. })
    }
}

pub(super) fn malformed(reason: impl Into<String>) -> GnssError {
    GnssError::Malformed {
        reason: reason.into(),
    }
}

pub(super) fn bad_field(sentence: &str, field: &str, reason: impl Into<String>) -> GnssError {
    GnssError::BadField {
        sentence: sentence.to_owned(),
        field: field.to_owned(),
        reason: reason.into(),
    }
}

/// Counters kept by [`GnssReader`]; every non-blank line lands in exactly one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GnssStats {
    /// Lines decoded into a report.
    pub reports: u64,
    /// Sentences with a wrong checksum.
    pub checksum_errors: u64,
    /// Lines of a type read here with a bad field ([`GnssError::BadField`]).
    pub bad_fields: u64,
    /// Well-formed lines not read here: other sentences, other gpsd classes, gpsd's `ERROR`.
    /// Normal traffic, not an error.
    pub other: u64,
    /// Lines that are not a sentence nor JSON, too long, or not UTF-8.
    pub malformed: u64,
    /// Sentences longer than NMEA's 82 characters that were read (counted also above).
    pub long_sentences: u64,
}

impl GnssStats {
    /// Every non-blank line seen: the sum of the counters.
    pub fn lines(&self) -> u64 {
        self.reports + self.checksum_errors + self.bad_fields + self.other + self.malformed
    }

    /// Counts one result in its counter.
    pub(super) fn count(&mut self, result: &Result<GnssReport, GnssError>) {
        let counter = match result {
            Ok(_) => &mut self.reports,
            Err(GnssError::Checksum { .. }) => &mut self.checksum_errors,
            Err(GnssError::BadField { .. }) => &mut self.bad_fields,
            Err(GnssError::Unsupported { .. } | GnssError::Gpsd { .. }) => &mut self.other,
            Err(
                GnssError::Malformed { .. }
                | GnssError::TooLong { .. }
                | GnssError::InvalidJson { .. },
            ) => &mut self.malformed,
        };
        *counter += 1;
    }
}

/// A speed over ground in m/s: finite and not negative.
pub(super) fn checked_speed(sentence: &str, speed_mps: f64) -> Result<f64, GnssError> {
    if speed_mps.is_finite() && speed_mps >= 0.0 {
        Ok(speed_mps + 0.0)
    } else {
        Err(bad_field(
            sentence,
            "speed",
            format!("{speed_mps} m/s is not a finite speed >= 0"),
        ))
    }
}

/// A course in degrees: finite, in [0, 360]; 360 becomes 0 (and -0 becomes 0).
pub(super) fn checked_track(sentence: &str, track_deg: f64) -> Result<f64, GnssError> {
    if track_deg.is_finite() && (0.0..=360.0).contains(&track_deg) {
        Ok(if track_deg == 360.0 {
            0.0
        } else {
            track_deg + 0.0
        })
    } else {
        Err(bad_field(
            sentence,
            "track",
            format!("{track_deg} deg is not in [0, 360]"),
        ))
    }
}

/// A horizontal dilution of precision: finite, not negative.
pub(super) fn checked_hdop(sentence: &str, hdop: f64) -> Result<f64, GnssError> {
    if hdop.is_finite() && hdop >= 0.0 {
        Ok(hdop)
    } else {
        Err(bad_field(
            sentence,
            "hdop",
            format!("{hdop} is not a finite number >= 0"),
        ))
    }
}

/// A fix's position: latitude in [-90, 90], longitude in [-180, 180], deg.
pub(super) fn checked_position(sentence: &str, lat: f64, lon: f64) -> Result<[f64; 2], GnssError> {
    if !(lat.is_finite() && lat.abs() <= 90.0) {
        return Err(bad_field(
            sentence,
            "latitude",
            format!("{lat} is not in [-90, 90]"),
        ));
    }
    if !(lon.is_finite() && lon.abs() <= 180.0) {
        return Err(bad_field(
            sentence,
            "longitude",
            format!("{lon} is not in [-180, 180]"),
        ));
    }
    Ok([lat, lon])
}

/// A stated magnetic variation, deg (E positive): in [-180, 180].
pub(super) fn checked_variation(sentence: &str, field: &str, deg: f64) -> Result<f64, GnssError> {
    if deg.is_finite() && deg.abs() <= 180.0 {
        Ok(deg)
    } else {
        Err(bad_field(
            sentence,
            field,
            format!("{deg} is not in [-180, 180]"),
        ))
    }
}
