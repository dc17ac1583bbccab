//! The GNSS receiver's stream (docs/wire-formats.md §3): NMEA 0183 RMC, VTG, GGA and ZDA
//! sentences from a receiver on a serial port, or gpsd's JSON reports (TPV, SKY) when the
//! receiver is read through gpsd. Both are lines, and one reader takes either, line by line, so
//! a capture of the stream replays whichever source made it.
//!
//! [`decode_line`] is a pure function of one line; [`GnssReader`] assembles lines from bytes in
//! any chunking, decodes each into a [`GnssReport`] or a [`GnssError`], and counts both. The
//! encoders (`encode_rmc`, `encode_vtg`, `encode_gga`, `encode_zda`) serve the simulator. Pure:
//! no I/O, no clock. Not here: what a report means to the filter (the pipeline's business), and
//! talking to gpsd (the daemon sends the `?WATCH` command and hands the reader what it reads).

use std::fmt::Write as _;

use super::xor_checksum;
use nmea::SentenceType;
use nmea::sentences::rmc::RmcStatusOfFix;
use nmea::sentences::{FaaMode, FixType};
use serde::Deserialize;

/// Longest accepted line, bytes without CR LF (gpsd's TPV and SKY reports are longer than any
/// NMEA sentence; a SKY with 24 satellites is about 2.5 KB). A longer line is dropped, never
/// held whole.
pub const LINE_MAX_LEN: usize = 8192;

/// Longest accepted NMEA sentence, without CR LF: `nmea::SENTENCE_MAX_LEN` (102, gpsd's
/// limit; NMEA 3.01 §5.3 says 82 including `$` and CR LF, but receivers exceed it).
pub const SENTENCE_MAX_LEN: usize = nmea::SENTENCE_MAX_LEN;

/// m/s per knot: a knot is one nautical mile (1852 m, exactly) per hour.
const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;
/// m/s per km/h.
const MPS_PER_KMH: f64 = 1000.0 / 3600.0;
/// Seconds in a UTC day (leap seconds are not counted, as in Unix time).
const DAY_S: i64 = 86_400;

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
}

impl GnssReport {
    /// A report of `sentence` with nothing in it.
    fn empty(sentence: GnssSentence) -> Self {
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
    /// A line longer than `limit`, discarded: [`LINE_MAX_LEN`] for any line, or
    /// [`SENTENCE_MAX_LEN`] for an NMEA sentence.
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

fn malformed(reason: impl Into<String>) -> GnssError {
    GnssError::Malformed {
        reason: reason.into(),
    }
}

fn bad_field(sentence: &str, field: &str, reason: impl Into<String>) -> GnssError {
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
}

impl GnssStats {
    /// Every non-blank line seen: the sum of the counters.
    pub fn lines(&self) -> u64 {
        self.reports + self.checksum_errors + self.bad_fields + self.other + self.malformed
    }

    /// Counts one result in its counter.
    fn count(&mut self, result: &Result<GnssReport, GnssError>) {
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

// ---------------------------------------------------------------------------------------------
// Dates and times

/// Whether `year` is a leap year (proleptic Gregorian).
fn is_leap(year: i64) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Days in `month` (1-12) of `year`.
fn days_in_month(year: i64, month: u32) -> u32 {
    match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap(year) => 29,
        2 => 28,
        _ => 0,
    }
}

/// Days from 1970-01-01 to the civil date `year-month-day` (proleptic Gregorian), or `None`
/// if the date does not exist. Counts in 400-year eras of 146 097 days, years starting in
/// March so that the leap day ends the year.
fn days_from_civil(year: i64, month: u32, day: u32) -> Option<i64> {
    if !(1..=12).contains(&month) || day == 0 || day > days_in_month(year, month) {
        return None;
    }
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let year_of_era = y - era * 400; // [0, 399]
    let month_from_march = i64::from((month + 9) % 12); // March 0, ..., February 11
    let day_of_year = (153 * month_from_march + 2) / 5 + i64::from(day) - 1; // [0, 365]
    let day_of_era = year_of_era * 365 + year_of_era / 4 - year_of_era / 100 + day_of_year;
    // 719 468 days from 0000-03-01 to 1970-01-01.
    Some(era * 146_097 + day_of_era - 719_468)
}

/// The civil date (year, month, day) `days` after 1970-01-01: the inverse of
/// [`days_from_civil`].
pub(crate) fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z - era * 146_097; // [0, 146 096]
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let month_from_march = (5 * day_of_year + 2) / 153; // [0, 11]
    let day = (day_of_year - (153 * month_from_march + 2) / 5 + 1) as u32;
    let month = if month_from_march < 10 {
        month_from_march + 3
    } else {
        month_from_march - 9
    } as u32;
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// `n` ASCII digits as a number, or `None`.
fn digits(s: &str) -> Option<u32> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// Seconds of the UTC day from `hh`, `mm` and `ss[.sss]` (seconds below 60: a leap second is
/// refused, as the `nmea` crate does).
fn seconds_of_day(hh: &str, mm: &str, ss: &str) -> Result<f64, String> {
    let (Some(h), Some(m)) = (digits(hh), digits(mm)) else {
        return Err("hours and minutes are not digits".into());
    };
    let (whole, frac) = ss.split_once('.').unwrap_or((ss, "0"));
    let (Some(s), true) = (
        digits(whole).filter(|_| whole.len() == 2),
        frac.bytes().all(|b| b.is_ascii_digit()),
    ) else {
        return Err(format!("seconds {ss:?} are not ss or ss.s"));
    };
    if h >= 24 || m >= 60 || s >= 60 {
        return Err(format!("{hh}:{mm}:{ss} is not a time of day"));
    }
    let frac_s: f64 = format!("0.{frac}").parse().map_err(|_| "bad fraction")?;
    Ok(f64::from(h * 3600 + m * 60 + s) + frac_s)
}

/// NMEA `hhmmss[.ss]` as seconds of the UTC day; empty is `None`.
fn nmea_time(field: &str) -> Result<Option<f64>, String> {
    if field.is_empty() {
        return Ok(None);
    }
    let (Some(hh), Some(mm), Some(ss)) = (field.get(..2), field.get(2..4), field.get(4..)) else {
        return Err(format!("{field:?} is not hhmmss.ss"));
    };
    seconds_of_day(hh, mm, ss).map(Some)
}

/// RMC `ddmmyy` as days since 1970-01-01; the two-digit year is 2000-2099. Empty is `None`.
fn rmc_date(field: &str) -> Result<Option<i64>, String> {
    if field.is_empty() {
        return Ok(None);
    }
    let date = (|| {
        let part = |range: std::ops::Range<usize>| field.get(range).and_then(digits);
        (field.len() == 6).then_some((part(0..2)?, part(2..4)?, part(4..6)?))
    })();
    let Some((day, month, yy)) = date else {
        return Err(format!("{field:?} is not ddmmyy"));
    };
    days_from_civil(2000 + i64::from(yy), month, day)
        .map(Some)
        .ok_or_else(|| format!("{field:?} is not a date"))
}

/// ISO 8601 UTC as gpsd writes it, `YYYY-MM-DDTHH:MM:SS[.sss]Z`, as Unix seconds.
fn iso8601_unix_s(text: &str) -> Result<f64, String> {
    let bad = || format!("{text:?} is not YYYY-MM-DDTHH:MM:SS.sssZ");
    let b = text.as_bytes();
    if b.len() < 20
        || !text.is_ascii()
        || b[4] != b'-'
        || b[7] != b'-'
        || b[10] != b'T'
        || b[13] != b':'
        || b[16] != b':'
        || b[b.len() - 1] != b'Z'
    {
        return Err(bad());
    }
    let (Some(year), Some(month), Some(day)) = (
        digits(&text[..4]),
        digits(&text[5..7]),
        digits(&text[8..10]),
    ) else {
        return Err(bad());
    };
    let days = days_from_civil(i64::from(year), month, day).ok_or_else(bad)?;
    let tod = seconds_of_day(&text[11..13], &text[14..16], &text[17..b.len() - 1])?;
    Ok((days * DAY_S) as f64 + tod)
}

// ---------------------------------------------------------------------------------------------
// Value checks

/// A speed over ground in m/s: finite and not negative.
fn checked_speed(sentence: &str, speed_mps: f64) -> Result<f64, GnssError> {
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
fn checked_track(sentence: &str, track_deg: f64) -> Result<f64, GnssError> {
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
fn checked_hdop(sentence: &str, hdop: f64) -> Result<f64, GnssError> {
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

/// Whether an FAA mode indicator (NMEA 2.3) is a real fix: autonomous, differential,
/// precise, RTK fixed or float. Not: estimated (dead reckoning), manual, simulator, not
/// valid (`nmea`'s `FixType::is_valid`).
fn faa_valid(mode: FaaMode) -> bool {
    FixType::from(mode).is_valid()
}

/// The FAA mode letter (VTG field 9, which `nmea` 0.6 does not read), as `nmea` reads it in
/// RMC.
fn faa_mode(letter: &str) -> Option<FaaMode> {
    Some(match letter {
        "A" => FaaMode::Autonomous,
        "C" => FaaMode::Caution,
        "D" => FaaMode::Differential,
        "E" => FaaMode::Estimated,
        "F" => FaaMode::FloatRtk,
        "M" => FaaMode::Manual,
        "N" => FaaMode::DataNotValid,
        "P" => FaaMode::Precise,
        "R" => FaaMode::FixedRtk,
        "S" => FaaMode::Simulator,
        "U" => FaaMode::Unsafe,
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------
// NMEA

/// Data field names of the sentences `nmea` decodes, by position (docs/wire-formats.md §3.3).
const RMC_FIELDS: &[&str] = &[
    "time",
    "status",
    "latitude",
    "latitude N/S",
    "longitude",
    "longitude E/W",
    "speed",
    "track",
    "date",
    "variation",
    "variation E/W",
    "mode",
    "navigation status",
];
const GGA_FIELDS: &[&str] = &[
    "time",
    "latitude",
    "latitude N/S",
    "longitude",
    "longitude E/W",
    "quality",
    "satellites",
    "hdop",
    "altitude",
    "altitude unit",
    "geoid separation",
    "geoid separation unit",
    "differential age",
    "differential station",
];
const ZDA_FIELDS: &[&str] = &["time", "day", "month", "year", "zone hours", "zone minutes"];

/// The error for a sentence `nmea` would not decode, naming the field it stopped at: the
/// parser's error holds the rest of the input from there, a slice of `data`.
fn nmea_field_error(name: &str, fields: &[&str], data: &str, err: nmea::Error<'_>) -> GnssError {
    let message = err.to_string();
    let mut at = None;
    if let nmea::Error::ParsingError(e) = err {
        let _ = e.map(|inner| {
            at = (inner.input.as_ptr() as usize)
                .checked_sub(data.as_ptr() as usize)
                .filter(|&offset| offset <= data.len());
            inner
        });
    }
    let field = match at {
        Some(offset) => {
            let index = data[..offset].matches(',').count();
            fields.get(index).copied().unwrap_or("fields")
        }
        None => "fields",
    };
    let reason = match at {
        Some(offset) => {
            let value = data[offset..].split(',').next().unwrap_or_default();
            format!("{value:?} not read (nmea: {message})")
        }
        None => format!("not read (nmea: {message})"),
    };
    bad_field(name, field, reason)
}

/// Parses a numeric field; empty is `None`. `nan`, `inf` are not numbers here.
fn number(sentence: &str, field: &str, text: &str) -> Result<Option<f64>, GnssError> {
    if text.is_empty() {
        return Ok(None);
    }
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .map(Some)
        .ok_or_else(|| bad_field(sentence, field, format!("{text:?} is not a number")))
}

/// Checks the envelope `$<address>,<data>*hh`: at most [`SENTENCE_MAX_LEN`], ASCII, one `*`
/// followed by exactly two hex digits and nothing else, the checksum right. Returns the body
/// between `$` and `*`.
fn envelope(line: &str) -> Result<&str, GnssError> {
    if line.len() > SENTENCE_MAX_LEN {
        return Err(GnssError::TooLong {
            len: line.len(),
            limit: SENTENCE_MAX_LEN,
        });
    }
    if !line.is_ascii() {
        return Err(malformed("non-ascii bytes in a sentence"));
    }
    let Some(rest) = line.strip_prefix('$') else {
        return Err(malformed("no '$' at start"));
    };
    let Some((body, hex)) = rest.split_once('*') else {
        return Err(malformed("no '*' checksum"));
    };
    if hex.len() != 2 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(malformed(format!("checksum {hex:?} is not two hex digits")));
    }
    let found = u8::from_str_radix(hex, 16).map_err(|e| malformed(e.to_string()))?;
    let calculated = xor_checksum(body.as_bytes());
    if calculated != found {
        return Err(GnssError::Checksum { calculated, found });
    }
    Ok(body)
}

/// Decodes one NMEA sentence (from its `$`, without CR LF), any talker.
///
/// RMC, GGA and ZDA go through the `nmea` crate's decoders; their time and date fields are
/// read here too, because the crate gives them as `chrono` values (this crate does not
/// depend on chrono) and reads RMC's two-digit years 83-99 as 1983-1999. VTG is decoded here:
/// `nmea` 0.6 never reads its km/h field when the knots unit letter is there, nor its FAA mode.
pub fn decode_sentence(line: &str) -> Result<GnssReport, GnssError> {
    let body = envelope(line)?;
    let (address, data) = match body.split_once(',') {
        Some((address, data)) => (address, Some(data)),
        None => (body, None),
    };
    let well_formed = (2..=10).contains(&address.len())
        && address
            .bytes()
            .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit());
    if !well_formed {
        return Err(malformed(format!(
            "address {address:?} is not a sentence name"
        )));
    }
    // A talker (two characters, not `P`, which starts a proprietary address) and a type.
    let kind = match (address.len(), address.as_bytes()[0]) {
        (5, b) if b != b'P' => &address[2..],
        _ => "",
    };
    if !matches!(kind, "RMC" | "VTG" | "GGA" | "ZDA") {
        return Err(GnssError::Unsupported {
            name: address.to_owned(),
        });
    }
    let Some(data) = data else {
        return Err(malformed(format!("{address}: no data fields")));
    };
    if kind == "VTG" {
        return decode_vtg(address, data);
    }
    let sentence = nmea::parse_nmea_sentence(line).map_err(|e| malformed(e.to_string()))?;
    let fields: Vec<&str> = data.split(',').collect();
    let field = |i: usize| fields.get(i).copied().unwrap_or_default();
    match sentence.message_id {
        SentenceType::RMC => {
            let rmc = nmea::sentences::parse_rmc(sentence)
                .map_err(|e| nmea_field_error(address, RMC_FIELDS, data, e))?;
            let time = nmea_time(field(0)).map_err(|r| bad_field(address, "time", r))?;
            let date = rmc_date(field(8)).map_err(|r| bad_field(address, "date", r))?;
            // `nmea` has checked the syntax; the values are read again here as f64, since
            // the crate's are f32 (0.9 would become 0.89999998).
            let speed = number(address, "speed", field(6))?
                .map(|knots| checked_speed(address, knots * MPS_PER_KNOT))
                .transpose()?;
            let track = number(address, "track", field(7))?
                .map(|deg| checked_track(address, deg))
                .transpose()?;
            let valid = matches!(
                rmc.status_of_fix,
                RmcStatusOfFix::Autonomous | RmcStatusOfFix::Differential
            ) && rmc.faa_mode.is_none_or(faa_valid);
            Ok(GnssReport {
                mode: Some(if valid { FixMode::Fix2d } else { FixMode::None }),
                time_unix_s: date.zip(time).map(|(d, t)| (d * DAY_S) as f64 + t),
                speed_mps: speed.filter(|_| valid),
                track_deg: track.filter(|_| valid),
                ..GnssReport::empty(GnssSentence::Rmc)
            })
        }
        SentenceType::GGA => {
            let gga = nmea::sentences::parse_gga(sentence)
                .map_err(|e| nmea_field_error(address, GGA_FIELDS, data, e))?;
            let mode = match gga.fix_type {
                Some(fix) if fix.is_valid() && gga.altitude.is_some() => FixMode::Fix3d,
                Some(fix) if fix.is_valid() => FixMode::Fix2d,
                _ => FixMode::None,
            };
            Ok(GnssReport {
                mode: Some(mode),
                satellites_used: gga.fix_satellites,
                // Read as f64, not the crate's f32 (as for RMC's speed).
                hdop: number(address, "hdop", field(7))?
                    .map(|h| checked_hdop(address, h))
                    .transpose()?,
                ..GnssReport::empty(GnssSentence::Gga)
            })
        }
        SentenceType::ZDA => {
            let zda = nmea::sentences::parse_zda(sentence)
                .map_err(|e| nmea_field_error(address, ZDA_FIELDS, data, e))?;
            let time = nmea_time(field(0)).map_err(|r| bad_field(address, "time", r))?;
            let date = match (zda.year, zda.month, zda.day) {
                (Some(y), Some(m), Some(d)) => Some(
                    days_from_civil(i64::from(y), u32::from(m), u32::from(d)).ok_or_else(|| {
                        bad_field(
                            address,
                            "day",
                            format!("{y:04}-{m:02}-{d:02} is not a date"),
                        )
                    })?,
                ),
                _ => None,
            };
            Ok(GnssReport {
                time_unix_s: date.zip(time).map(|(d, t)| (d * DAY_S) as f64 + t),
                ..GnssReport::empty(GnssSentence::Zda)
            })
        }
        _ => Err(GnssError::Unsupported {
            name: address.to_owned(),
        }),
    }
}

/// VTG data fields: `track,T,magnetic,M,knots,N,kmh,K[,mode]` (the FAA mode from NMEA 2.3).
/// Speed from the km/h field, else the knots field. Without a mode field the line does not
/// say whether the fix is valid: no speed, no track.
fn decode_vtg(name: &str, data: &str) -> Result<GnssReport, GnssError> {
    let fields: Vec<&str> = data.split(',').collect();
    if !(8..=9).contains(&fields.len()) {
        return Err(bad_field(
            name,
            "fields",
            format!("{} data fields, expected 8 or 9", fields.len()),
        ));
    }
    for (i, unit, field) in [
        (1, "T", "track unit"),
        (3, "M", "magnetic track unit"),
        (5, "N", "knots unit"),
        (7, "K", "km/h unit"),
    ] {
        if !fields[i].is_empty() && fields[i] != unit {
            return Err(bad_field(
                name,
                field,
                format!("{:?} is not {unit:?}", fields[i]),
            ));
        }
    }
    let track = number(name, "track", fields[0])?
        .map(|deg| checked_track(name, deg))
        .transpose()?;
    number(name, "magnetic track", fields[2])?;
    let knots = number(name, "knots", fields[4])?;
    let kmh = number(name, "km/h", fields[6])?;
    let speed = match (kmh, knots) {
        (Some(kmh), _) => Some(checked_speed(name, kmh * MPS_PER_KMH)?),
        (None, Some(knots)) => Some(checked_speed(name, knots * MPS_PER_KNOT)?),
        (None, None) => None,
    };
    let mode = match fields.get(8) {
        None => None,
        Some(letter) => Some(
            faa_mode(letter)
                .ok_or_else(|| bad_field(name, "mode", format!("{letter:?} is not an FAA mode")))?,
        ),
    };
    let valid = mode.is_some_and(faa_valid);
    Ok(GnssReport {
        mode: mode.map(|_| if valid { FixMode::Fix2d } else { FixMode::None }),
        speed_mps: speed.filter(|_| valid),
        track_deg: track.filter(|_| valid),
        ..GnssReport::empty(GnssSentence::Vtg)
    })
}

// ---------------------------------------------------------------------------------------------
// gpsd JSON

/// Any gpsd report: only its class, read first.
#[derive(Deserialize)]
struct Class {
    class: String,
}

/// gpsd's TPV report, the fields read (others ignored).
#[derive(Deserialize)]
struct Tpv {
    mode: Option<u8>,
    time: Option<String>,
    speed: Option<f64>,
    track: Option<f64>,
    climb: Option<f64>,
    eps: Option<f64>,
}

/// One satellite of a SKY report.
#[derive(Deserialize)]
struct Satellite {
    #[serde(default)]
    used: bool,
}

/// gpsd's SKY report, the fields read.
#[derive(Deserialize)]
struct Sky {
    hdop: Option<f64>,
    #[serde(rename = "uSat")]
    used_satellites: Option<u32>,
    satellites: Option<Vec<Satellite>>,
}

/// gpsd's ERROR report.
#[derive(Deserialize)]
struct ErrorReport {
    #[serde(default)]
    message: String,
}

/// Deserializes `line` as `T`; a value of the wrong type is a bad field named by its path.
fn from_json<'a, T: Deserialize<'a>>(class: &str, line: &'a str) -> Result<T, GnssError> {
    let mut de = serde_json::Deserializer::from_str(line);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        match inner.classify() {
            serde_json::error::Category::Data => bad_field(class, &field, inner.to_string()),
            _ => GnssError::InvalidJson {
                reason: inner.to_string(),
            },
        }
    })
}

/// Decodes one gpsd JSON report (TPV, SKY; other classes are unsupported).
pub fn decode_gpsd(line: &str) -> Result<GnssReport, GnssError> {
    let Class { class } =
        serde_json::from_str(line).map_err(|e: serde_json::Error| GnssError::InvalidJson {
            reason: e.to_string(),
        })?;
    match class.as_str() {
        "TPV" => {
            let tpv: Tpv = from_json("TPV", line)?;
            let mode = match tpv.mode {
                None => None,
                Some(0 | 1) => Some(FixMode::None),
                Some(2) => Some(FixMode::Fix2d),
                Some(3) => Some(FixMode::Fix3d),
                Some(m) => return Err(bad_field("TPV", "mode", format!("{m} is not 0-3"))),
            };
            let valid = matches!(mode, Some(FixMode::Fix2d | FixMode::Fix3d));
            let speed = tpv.speed.map(|s| checked_speed("TPV", s)).transpose()?;
            let track = tpv.track.map(|t| checked_track("TPV", t)).transpose()?;
            let speed_err = match tpv.eps {
                Some(eps) if eps < 0.0 => {
                    return Err(bad_field("TPV", "eps", format!("{eps} is negative")));
                }
                eps => eps,
            };
            Ok(GnssReport {
                mode,
                time_unix_s: tpv
                    .time
                    .map(|t| iso8601_unix_s(&t).map_err(|r| bad_field("TPV", "time", r)))
                    .transpose()?,
                speed_mps: speed.filter(|_| valid),
                track_deg: track.filter(|_| valid),
                climb_mps: tpv.climb,
                speed_err_mps: speed_err,
                ..GnssReport::empty(GnssSentence::Tpv)
            })
        }
        "SKY" => {
            let sky: Sky = from_json("SKY", line)?;
            let counted = sky
                .satellites
                .map(|sats| sats.iter().filter(|s| s.used).count() as u32);
            Ok(GnssReport {
                satellites_used: sky.used_satellites.or(counted),
                hdop: sky.hdop.map(|h| checked_hdop("SKY", h)).transpose()?,
                ..GnssReport::empty(GnssSentence::Sky)
            })
        }
        "ERROR" => {
            let ErrorReport { message } = from_json("ERROR", line)?;
            Err(GnssError::Gpsd { message })
        }
        _ => Err(GnssError::Unsupported { name: class }),
    }
}

/// Decodes one line (without its LF; a trailing CR is dropped): gpsd JSON if its first
/// non-blank byte is `{`, else an NMEA sentence from its last `$`, else malformed.
pub fn decode_line(line: &[u8]) -> Result<GnssReport, GnssError> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let start = line.iter().position(|b| !matches!(b, b' ' | b'\t' | b'\r'));
    if start.is_some_and(|i| line[i] == b'{') {
        if line.len() > LINE_MAX_LEN {
            return Err(GnssError::TooLong {
                len: line.len(),
                limit: LINE_MAX_LEN,
            });
        }
        let text = std::str::from_utf8(line).map_err(|_| malformed("gpsd line not UTF-8"))?;
        return decode_gpsd(text);
    }
    let Some(dollar) = line.iter().rposition(|&b| b == b'$') else {
        return Err(malformed("neither an NMEA sentence nor gpsd JSON"));
    };
    let sentence = &line[dollar..];
    if sentence.len() > SENTENCE_MAX_LEN {
        return Err(GnssError::TooLong {
            len: sentence.len(),
            limit: SENTENCE_MAX_LEN,
        });
    }
    let text =
        std::str::from_utf8(sentence).map_err(|_| malformed("non-ascii bytes in a sentence"))?;
    decode_sentence(text)
}

// ---------------------------------------------------------------------------------------------
// The reader

/// Line assembly over [`decode_line`]: bytes in any chunking in, reports out.
///
/// Holds at most one line of [`LINE_MAX_LEN`] bytes (plus CR) between calls.
#[derive(Clone, Debug)]
pub struct GnssReader {
    /// The current line: from its last `$` for a sentence, whole for gpsd JSON.
    line: Vec<u8>,
    /// The line's first non-blank byte was `{`: gpsd JSON, in which `$` is an ordinary byte.
    json: bool,
    /// A non-blank byte has been seen on the current line.
    started: bool,
    /// Length of an overlong line being discarded (from its `$`, for a sentence).
    overlong: Option<usize>,
    /// Whether the last byte seen was a CR (not counted in an overlong line's length).
    last_cr: bool,
    stats: GnssStats,
}

impl Default for GnssReader {
    fn default() -> Self {
        Self::new()
    }
}

impl GnssReader {
    /// A reader with empty counters.
    pub fn new() -> Self {
        Self {
            line: Vec::new(),
            json: false,
            started: false,
            overlong: None,
            last_cr: false,
            stats: GnssStats::default(),
        }
    }

    /// Counters since construction.
    pub fn stats(&self) -> &GnssStats {
        &self.stats
    }

    /// Bytes held waiting for the end of their line.
    pub fn buffered(&self) -> usize {
        self.line.len()
    }

    /// Feed bytes in any chunking; calls `sink` once per complete non-blank line, with its
    /// report or why there is none.
    ///
    /// Lines end at `\n` (a `\r` before it is stripped); blank lines (spaces, tabs, CR) are
    /// ignored. A line whose first non-blank byte is `{` is gpsd JSON; any other line is
    /// judged from its last `$` (bytes before it are dropped uncounted), and is malformed
    /// without one. A line longer than [`LINE_MAX_LEN`] is discarded as it arrives and
    /// reported as [`GnssError::TooLong`].
    pub fn push(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<GnssReport, GnssError>)) {
        for &b in bytes {
            match b {
                b'\n' => self.end_line(&mut sink),
                b'$' if !self.json => {
                    // Whatever came before on this line is garbage, even overlong.
                    self.started = true;
                    self.overlong = None;
                    self.line.clear();
                    self.line.push(b);
                }
                _ => {
                    if !self.started && !matches!(b, b' ' | b'\t' | b'\r') {
                        self.started = true;
                        self.json = b == b'{';
                    }
                    if let Some(len) = &mut self.overlong {
                        *len += 1;
                    } else if self.line.len() > LINE_MAX_LEN {
                        // Room for LINE_MAX_LEN bytes and a CR; this one is over.
                        self.overlong = Some(self.line.len() + 1);
                        self.line = Vec::new();
                    } else {
                        self.line.push(b);
                    }
                }
            }
            self.last_cr = b == b'\r';
        }
    }

    fn end_line(&mut self, sink: &mut impl FnMut(Result<GnssReport, GnssError>)) {
        let result = match self.overlong.take() {
            _ if !self.started => None,
            Some(len) => Some(Err(GnssError::TooLong {
                len: if self.last_cr { len - 1 } else { len },
                limit: LINE_MAX_LEN,
            })),
            None => Some(decode_line(&self.line)),
        };
        self.line.clear();
        self.started = false;
        self.json = false;
        if let Some(result) = result {
            self.stats.count(&result);
            sink(result);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Encoders (for the simulator)

/// Appends `*hh\r\n` to the sentence in `line` (which starts with `$`).
fn finish(mut line: String) -> String {
    let checksum = xor_checksum(line.as_bytes().get(1..).unwrap_or_default());
    // Writing to a String cannot fail.
    let _ = write!(line, "*{checksum:02X}\r\n");
    line
}

/// UTC `unix_s` rounded to 0.01 s: (days since 1970-01-01, `hhmmss.ss`).
fn nmea_day_time(unix_s: f64) -> (i64, String) {
    let cs = (unix_s * 100.0).round() as i64;
    let days = cs.div_euclid(DAY_S * 100);
    let tod = cs.rem_euclid(DAY_S * 100);
    let time = format!(
        "{:02}{:02}{:02}.{:02}",
        tod / 360_000,
        tod / 6000 % 60,
        tod / 100 % 60,
        tod % 100
    );
    (days, time)
}

/// An angle as NMEA `d..dmm.mmmmm,H` with `width` degree digits (2 latitude, 3 longitude),
/// minutes to 1e-5 (about 2 cm), hemisphere letter `pos` or `neg`.
fn nmea_angle(deg: f64, width: usize, pos: char, neg: char) -> String {
    let units = (deg.abs() * 60.0 * 1e5).round() as u64;
    let (whole, minutes) = (units / 6_000_000, units % 6_000_000);
    let hemisphere = if deg < 0.0 { neg } else { pos };
    format!(
        "{whole:0width$}{:02}.{:05},{hemisphere}",
        minutes / 100_000,
        minutes % 100_000
    )
}

/// `$<talker>RMC` (NMEA 2.3, with FAA mode): time of `unix_s` to 0.01 s, date (two-digit
/// year: 2000-2099 read back), position `lat_lon_deg` to 1e-5 arc minute, speed in knots to
/// 0.001, track to 0.01°. Not `valid`: status `V`, mode `N`, empty position, speed and track
/// (time and date kept, as a receiver's clock keeps them). Values are written as given (no
/// range check), so a test can write a bad one.
pub fn encode_rmc(
    talker: &str,
    unix_s: f64,
    lat_lon_deg: [f64; 2],
    speed_mps: f64,
    track_deg: f64,
    valid: bool,
) -> String {
    let (days, time) = nmea_day_time(unix_s);
    let (year, month, day) = civil_from_days(days);
    let date = format!("{day:02}{month:02}{:02}", year.rem_euclid(100));
    if valid {
        finish(format!(
            "${talker}RMC,{time},A,{},{},{:.3},{track_deg:.2},{date},,,A",
            nmea_angle(lat_lon_deg[0], 2, 'N', 'S'),
            nmea_angle(lat_lon_deg[1], 3, 'E', 'W'),
            speed_mps / MPS_PER_KNOT,
        ))
    } else {
        finish(format!("${talker}RMC,{time},V,,,,,,,{date},,,N"))
    }
}

/// `$<talker>VTG` (NMEA 2.3): true track to 0.01°, no magnetic track, speed in knots and km/h
/// to 0.001, FAA mode `A`. Not `valid`: empty values, mode `N`.
pub fn encode_vtg(talker: &str, speed_mps: f64, track_deg: f64, valid: bool) -> String {
    if valid {
        finish(format!(
            "${talker}VTG,{track_deg:.2},T,,M,{:.3},N,{:.3},K,A",
            speed_mps / MPS_PER_KNOT,
            speed_mps / MPS_PER_KMH
        ))
    } else {
        finish(format!("${talker}VTG,,T,,M,,N,,K,N"))
    }
}

/// `$<talker>GGA`: time of day of `unix_s` to 0.01 s, position to 1e-5 arc minute, `quality`
/// (0 no fix, 1 GPS, 2 DGPS, ...), satellites used (two digits), HDOP to 0.1, altitude above
/// mean sea level to 0.1 m (no geoid separation, no differential data). Quality 0: empty
/// position and altitude.
pub fn encode_gga(
    talker: &str,
    unix_s: f64,
    lat_lon_deg: [f64; 2],
    quality: u8,
    satellites: u32,
    hdop: f64,
    altitude_m: f64,
) -> String {
    let (_, time) = nmea_day_time(unix_s);
    if quality == 0 {
        finish(format!(
            "${talker}GGA,{time},,,,,0,{satellites:02},{hdop:.1},,M,,M,,"
        ))
    } else {
        finish(format!(
            "${talker}GGA,{time},{},{},{quality},{satellites:02},{hdop:.1},{altitude_m:.1},M,,M,,",
            nmea_angle(lat_lon_deg[0], 2, 'N', 'S'),
            nmea_angle(lat_lon_deg[1], 3, 'E', 'W'),
        ))
    }
}

/// `$<talker>ZDA`: UTC time of `unix_s` to 0.01 s, day, month, four-digit year, local zone
/// 00:00.
pub fn encode_zda(talker: &str, unix_s: f64) -> String {
    let (days, time) = nmea_day_time(unix_s);
    let (year, month, day) = civil_from_days(days);
    finish(format!(
        "${talker}ZDA,{time},{day:02},{month:02},{year:04},00,00"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// 2026-12-17T07:00:00Z.
    const T0: f64 = 1_797_490_800.0;
    const POS: [f64; 2] = [43.123456, -70.654321];

    // Printed by gpsd 3.22 (`gpsfake -1 -c 0.05` and `gpspipe -w`) from a log of this file's
    // encoders at 5 Hz (RMC, VTG, GGA from T0, speed 2.5-2.9 m/s, track +10° a line, no fix
    // from 3.0 to 4.2 s), with a GSA and two GSV sentences (written by hand) once a second.
    const GPSD_VERSION: &str =
        r#"{"class":"VERSION","release":"3.22","rev":"3.22","proto_major":3,"proto_minor":14}"#;
    const GPSD_DEVICES: &str = r#"{"class":"DEVICES","devices":[{"class":"DEVICE","path":"/dev/pts/3","activated":"2026-12-17T07:02:37.562Z","native":0,"bps":4800,"parity":"N","stopbits":1,"cycle":1.00}]}"#;
    const GPSD_WATCH: &str = r#"{"class":"WATCH","enable":true,"json":true,"nmea":false,"raw":0,"scaled":false,"timing":false,"split24":false,"pps":false}"#;
    const GPSD_DEVICE: &str = r#"{"class":"DEVICE","path":"/dev/pts/3","driver":"NMEA0183","activated":"2026-12-17T07:02:37.562Z","native":0,"bps":4800,"parity":"N","stopbits":1,"cycle":1.00}"#;
    /// From `$GPRMC,070002.20,A,...,5.054,50.00,171226,,,A` and its VTG and GGA.
    const GPSD_TPV_3D: &str = r#"{"class":"TPV","device":"/dev/pts/3","mode":3,"time":"2026-12-17T07:00:02.200Z","ept":0.005,"lat":43.123456000,"lon":-70.654321000,"altHAE":-17.4311,"altMSL":12.3000,"alt":12.3000,"epx":9.670,"epy":10.285,"epv":34.500,"track":50.0000,"magtrack":35.1303,"magvar":-14.9,"speed":2.600,"climb":0.000,"eps":102.85,"epc":345.00,"geoidSep":-29.731,"eph":17.100,"sep":34.200}"#;
    /// From `$GPRMC,070003.00,V,,,,,,,171226,,,N` and its VTG and GGA.
    const GPSD_TPV_NO_FIX: &str = r#"{"class":"TPV","device":"/dev/pts/3","mode":1,"time":"2026-12-17T07:00:03.000Z","ept":0.005}"#;
    const GPSD_SKY: &str = r#"{"class":"SKY","device":"/dev/pts/3","xdop":0.64,"ydop":0.69,"vdop":1.50,"tdop":0.85,"hdop":0.90,"gdop":1.83,"pdop":1.80,"nSat":8,"uSat":8,"satellites":[{"PRN":4,"el":45.0,"az":120.0,"ss":42.0,"used":true,"gnssid":0,"svid":4},{"PRN":5,"el":30.0,"az":60.0,"ss":40.0,"used":true,"gnssid":0,"svid":5},{"PRN":9,"el":60.0,"az":300.0,"ss":45.0,"used":true,"gnssid":0,"svid":9},{"PRN":12,"el":20.0,"az":200.0,"ss":38.0,"used":true,"gnssid":0,"svid":12},{"PRN":24,"el":15.0,"az":90.0,"ss":35.0,"used":true,"gnssid":0,"svid":24},{"PRN":25,"el":50.0,"az":30.0,"ss":44.0,"used":true,"gnssid":0,"svid":25},{"PRN":29,"el":70.0,"az":250.0,"ss":47.0,"used":true,"gnssid":0,"svid":29},{"PRN":31,"el":10.0,"az":330.0,"ss":30.0,"used":true,"gnssid":0,"svid":31}]}"#;

    fn decode(line: &str) -> Result<GnssReport, GnssError> {
        decode_line(line.trim_end_matches(['\r', '\n']).as_bytes())
    }

    fn ok(line: &str) -> GnssReport {
        decode(line).unwrap_or_else(|e| panic!("{line}: {e}"))
    }

    fn close(a: Option<f64>, b: f64, tol: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() <= tol)
    }

    /// The promises of a report: speed and track only with a valid fix, in range.
    fn sane(r: &GnssReport) -> bool {
        let valid = matches!(r.mode, Some(FixMode::Fix2d | FixMode::Fix3d));
        let speed_ok = r
            .speed_mps
            .is_none_or(|v| valid && v.is_finite() && v >= 0.0);
        let track_ok = r
            .track_deg
            .is_none_or(|v| valid && (0.0..360.0).contains(&v));
        speed_ok && track_ok
    }

    /// Feeds `chunks` to a fresh reader; returns every result and the reader.
    fn read<'a>(
        chunks: impl IntoIterator<Item = &'a [u8]>,
    ) -> (Vec<Result<GnssReport, GnssError>>, GnssReader) {
        let mut reader = GnssReader::new();
        let mut got = Vec::new();
        for chunk in chunks {
            reader.push(chunk, |r| got.push(r));
            assert!(reader.buffered() <= LINE_MAX_LEN + 1);
        }
        (got, reader)
    }

    #[test]
    fn civil_dates() {
        for (y, m, d, days) in [
            (1970, 1, 1, 0),
            (1969, 12, 31, -1),
            (2000, 2, 29, 11_016),
            (2000, 3, 1, 11_017),
            (2026, 12, 17, 20_804),
            (2099, 12, 31, 47_481),
            (2100, 3, 1, 47_541),
        ] {
            assert_eq!(days_from_civil(y, m, d), Some(days), "{y}-{m}-{d}");
            assert_eq!(civil_from_days(days), (y, m, d));
        }
        for (y, m, d) in [
            (2026, 2, 29),
            (2100, 2, 29),
            (2026, 4, 31),
            (2026, 13, 1),
            (2026, 1, 0),
        ] {
            assert_eq!(days_from_civil(y, m, d), None, "{y}-{m}-{d}");
        }
        assert_eq!(days_from_civil(2024, 2, 29), Some(19_782));
        for days in (-800_000..800_000).step_by(997) {
            let (y, m, d) = civil_from_days(days);
            assert_eq!(days_from_civil(y, m, d), Some(days));
        }
        assert_eq!(T0 as i64, 20_804 * DAY_S + 7 * 3600);
    }

    #[test]
    fn iso8601_times() {
        assert_eq!(iso8601_unix_s("2026-12-17T07:00:00.000Z"), Ok(T0));
        assert_eq!(iso8601_unix_s("2026-12-17T07:00:02Z"), Ok(T0 + 2.0));
        let t = iso8601_unix_s("2026-12-17T07:00:02.125Z").unwrap();
        assert!((t - (T0 + 2.125)).abs() < 1e-6);
        for bad in [
            "2026-12-17T07:00:00.000",
            "2026-12-17 07:00:00.000Z",
            "2026-02-30T07:00:00.000Z",
            "2026-12-17T24:00:00.000Z",
            "2026-12-17T07:60:00.000Z",
            "2026-12-17T07:00:60.000Z",
            "2026-12-17T07:00:0x.000Z",
            "2026-12-17T07:00:00.0a0Z",
            "+026-12-17T07:00:00.000Z",
            "",
            "ÿÿÿÿ-12-17T07:00:00.000Z",
        ] {
            assert!(iso8601_unix_s(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn rmc_fields_and_validity() {
        // The classic example: 22.4 kn, 84.4°, 23 March (20)94.
        let r = ok("$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A");
        assert_eq!(r.sentence, GnssSentence::Rmc);
        assert_eq!(r.mode, Some(FixMode::Fix2d));
        assert!(close(r.speed_mps, 22.4 * 1852.0 / 3600.0, 1e-12), "{r:?}");
        assert!(close(r.track_deg, 84.4, 1e-12));
        let days = days_from_civil(2094, 3, 23).unwrap();
        assert_eq!(
            r.time_unix_s,
            Some((days * DAY_S + 12 * 3600 + 35 * 60 + 19) as f64)
        );
        assert_eq!((r.climb_mps, r.satellites_used, r.hdop), (None, None, None));
        // Status and FAA mode decide; the values are dropped when the fix is not valid.
        let cases = [
            ("A", "A", true),
            ("A", "D", true),
            ("D", "R", true),
            ("A", "F", true),
            ("A", "P", true),
            ("A", "", true),
            ("V", "A", false),
            ("V", "", false),
            ("A", "N", false),
            ("A", "E", false),
            ("A", "M", false),
            ("A", "S", false),
        ];
        for (status, mode, valid) in cases {
            let line = finish(format!(
                "$GNRMC,070000.00,{status},4307.40736,N,07039.25926,W,4.860,300.00,171226,,,{mode}"
            ));
            let r = ok(&line);
            let want = if valid { FixMode::Fix2d } else { FixMode::None };
            assert_eq!(r.mode, Some(want), "{line}");
            assert_eq!(r.speed_mps.is_some(), valid, "{line}");
            assert_eq!(r.track_deg.is_some(), valid, "{line}");
            assert_eq!(r.time_unix_s, Some(T0), "{line}");
        }
    }

    #[test]
    fn no_fix_lines_with_empty_fields() {
        let cases = [
            (
                finish("$GPRMC,,V,,,,,,,,,,N".into()),
                GnssSentence::Rmc,
                Some(FixMode::None),
            ),
            (
                finish("$GPRMC,235947.00,V,,,,,,,,,".into()),
                GnssSentence::Rmc,
                Some(FixMode::None),
            ),
            (
                finish("$GPVTG,,,,,,,,,N".into()),
                GnssSentence::Vtg,
                Some(FixMode::None),
            ),
            (
                finish("$GPVTG,,T,,M,,N,,K,N".into()),
                GnssSentence::Vtg,
                Some(FixMode::None),
            ),
            (finish("$GPVTG,,T,,M,,N,,K".into()), GnssSentence::Vtg, None),
            (
                finish("$GPGGA,235947.00,,,,,0,00,99.99,,,,,,".into()),
                GnssSentence::Gga,
                Some(FixMode::None),
            ),
            (finish("$GPZDA,,,,,,".into()), GnssSentence::Zda, None),
        ];
        for (line, sentence, mode) in cases {
            let r = ok(&line);
            assert_eq!((r.sentence, r.mode), (sentence, mode), "{line}");
            assert_eq!(
                (r.speed_mps, r.track_deg, r.time_unix_s),
                (None, None, None),
                "{line}"
            );
        }
        // A no-fix RMC with time and date still dates itself; its speed is dropped.
        let r = ok(&finish("$GPRMC,070000.00,V,,,,,1.0,20.0,171226,,,N".into()));
        assert_eq!(
            (r.time_unix_s, r.speed_mps, r.track_deg),
            (Some(T0), None, None)
        );
        let r = ok(&finish("$GPGGA,235947.00,,,,,0,00,99.99,,,,,,".into()));
        assert_eq!((r.satellites_used, r.hdop), (Some(0), Some(99.99)));
    }

    #[test]
    fn vtg_prefers_kmh_and_needs_a_mode() {
        // 5.5 kn is 2.829 m/s, 10.2 km/h 2.833 m/s: the km/h field is used.
        let r = ok(&finish("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,A".into()));
        assert_eq!(r.mode, Some(FixMode::Fix2d));
        assert!(close(r.speed_mps, 10.2 / 3.6, 1e-12), "{r:?}");
        assert!(close(r.track_deg, 54.7, 1e-12));
        let r = ok(&finish("$GPVTG,054.7,T,034.4,M,005.5,N,,K,D".into()));
        assert!(close(r.speed_mps, 5.5 * 1852.0 / 3600.0, 1e-12), "{r:?}");
        // Without the FAA mode (before NMEA 2.3) the line does not say the fix is valid.
        let r = ok("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48");
        assert_eq!((r.mode, r.speed_mps, r.track_deg), (None, None, None));
        let r = ok(&finish("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,E".into()));
        assert_eq!((r.mode, r.speed_mps), (Some(FixMode::None), None));
    }

    #[test]
    fn gga_quality_to_fix_mode() {
        for (quality, altitude, want) in [
            ('0', "545.4", FixMode::None),
            ('1', "545.4", FixMode::Fix3d),
            ('2', "545.4", FixMode::Fix3d),
            ('4', "545.4", FixMode::Fix3d),
            ('5', "545.4", FixMode::Fix3d),
            ('1', "", FixMode::Fix2d),
            ('6', "545.4", FixMode::None),
            ('7', "545.4", FixMode::None),
            ('8', "545.4", FixMode::None),
        ] {
            let line = finish(format!(
                "$GPGGA,123519,4807.038,N,01131.000,E,{quality},08,0.9,{altitude},M,46.9,M,,"
            ));
            let r = ok(&line);
            assert_eq!(r.mode, Some(want), "{line}");
            assert_eq!((r.satellites_used, r.hdop), (Some(8), Some(0.9)), "{line}");
            assert_eq!((r.time_unix_s, r.speed_mps), (None, None));
        }
        let r = ok("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47");
        assert_eq!(r.mode, Some(FixMode::Fix3d));
    }

    #[test]
    fn zda_time_and_date() {
        let r = ok("$GPZDA,160012.71,11,03,2004,-1,00*7D");
        let days = days_from_civil(2004, 3, 11).unwrap();
        let want = (days * DAY_S + 16 * 3600 + 12) as f64 + 0.71;
        assert!(close(r.time_unix_s, want, 1e-6), "{r:?}");
        assert_eq!((r.sentence, r.mode), (GnssSentence::Zda, None));
        let err = decode(&finish("$GPZDA,160012.71,31,02,2004,00,00".into()));
        assert!(
            matches!(err, Err(GnssError::BadField { ref field, .. }) if field == "day"),
            "{err:?}"
        );
    }

    #[test]
    fn any_talker() {
        for talker in ["GP", "GN", "GL", "GA", "BD", "GB", "GQ", "QZ"] {
            let lines = [
                encode_rmc(talker, T0, POS, 2.5, 300.0, true),
                encode_vtg(talker, 2.5, 300.0, true),
                encode_gga(talker, T0, POS, 1, 8, 0.9, 12.3),
                encode_zda(talker, T0),
            ];
            let want = [
                GnssSentence::Rmc,
                GnssSentence::Vtg,
                GnssSentence::Gga,
                GnssSentence::Zda,
            ];
            for (line, want) in lines.iter().zip(want) {
                assert_eq!(ok(line).sentence, want, "{line}");
            }
        }
        // Proprietary addresses are other sentences, whatever their last three letters.
        for line in [
            finish("$PGRMC,,,,,,,,,,,,,".into()),
            finish("$PUBX,00,070000.00".into()),
        ] {
            assert!(
                matches!(decode(&line), Err(GnssError::Unsupported { .. })),
                "{line}"
            );
        }
    }

    #[test]
    fn decode_errors() {
        let long = finish(format!("$GPTXT,{}", "x".repeat(100)));
        let long = long.trim_end();
        let cases: Vec<(String, GnssError)> = vec![
            (
                "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6B".into(),
                GnssError::Checksum {
                    calculated: 0x6A,
                    found: 0x6B,
                },
            ),
            (
                finish("$GPGSV,2,1,08,04,45,120,42,05,30,060,40,09,60,300,45,12,20,200,38".into()),
                GnssError::Unsupported {
                    name: "GPGSV".into(),
                },
            ),
            (
                finish("$GPTXT,01,01,02,hello".into()),
                GnssError::Unsupported {
                    name: "GPTXT".into(),
                },
            ),
            (finish("$GPRMC".into()), malformed("GPRMC: no data fields")),
            (
                finish("$gprmc,".into()),
                malformed("address \"gprmc\" is not a sentence name"),
            ),
            (
                "GPRMC,,V,,,,,,,,,,N*53".into(),
                malformed("neither an NMEA sentence nor gpsd JSON"),
            ),
            ("$GPRMC,,V,,,,,,,,,,N".into(), malformed("no '*' checksum")),
            (
                "$GPRMC,,V,,,,,,,,,,N*5".into(),
                malformed("checksum \"5\" is not two hex digits"),
            ),
            (
                "$GPRMC,,V,,,,,,,,,,N*53 ".into(),
                malformed("checksum \"53 \" is not two hex digits"),
            ),
            (
                long.into(),
                GnssError::TooLong {
                    len: long.len(),
                    limit: SENTENCE_MAX_LEN,
                },
            ),
            (
                "{\"class\":\"TPV\"".into(),
                GnssError::InvalidJson {
                    reason: "EOF while parsing an object at line 1 column 14".into(),
                },
            ),
            (
                "{\"mode\":3}".into(),
                GnssError::InvalidJson {
                    reason: "missing field `class` at line 1 column 10".into(),
                },
            ),
            (
                GPSD_VERSION.into(),
                GnssError::Unsupported {
                    name: "VERSION".into(),
                },
            ),
            (
                r#"{"class":"ERROR","message":"Unrecognized request '?FOO'"}"#.into(),
                GnssError::Gpsd {
                    message: "Unrecognized request '?FOO'".into(),
                },
            ),
        ];
        for (line, want) in cases {
            assert_eq!(decode(&line), Err(want), "{line}");
        }
    }

    #[test]
    fn out_of_range_and_bad_fields_name_the_field() {
        let cases: Vec<(String, &str, &str)> = vec![
            (
                encode_rmc("GP", T0, POS, -1.0, 10.0, true),
                "GPRMC",
                "speed",
            ),
            (
                encode_rmc("GP", T0, POS, 1.0, 400.0, true),
                "GPRMC",
                "track",
            ),
            (encode_rmc("GP", T0, POS, 1.0, -0.5, true), "GPRMC", "track"),
            (
                encode_rmc("GP", T0, POS, f64::NAN, 10.0, true),
                "GPRMC",
                "speed",
            ),
            (
                encode_rmc("GP", T0, POS, f64::INFINITY, 10.0, true),
                "GPRMC",
                "speed",
            ),
            (encode_vtg("GN", -1.0, 10.0, true), "GNVTG", "speed"),
            (encode_vtg("GN", 1.0, 360.5, true), "GNVTG", "track"),
            (encode_vtg("GN", 1.0, f64::NAN, true), "GNVTG", "track"),
            (encode_gga("GP", T0, POS, 1, 8, -0.9, 1.0), "GPGGA", "hdop"),
            (
                finish("$GPRMC,070000.00,X,,,,,,,171226,,,N".into()),
                "GPRMC",
                "status",
            ),
            (
                finish("$GPRMC,070000.00,A,4307.4,N,07039.2,W,fast,1.0,171226,,,A".into()),
                "GPRMC",
                "speed",
            ),
            (
                finish("$GPRMC,250000.00,V,,,,,,,171226,,,N".into()),
                "GPRMC",
                "time",
            ),
            (
                finish("$GPRMC,070000.00,V,,,,,,,300226,,,N".into()),
                "GPRMC",
                "date",
            ),
            (
                finish("$GPRMC,070000.00,V,,,,,,,1712,,,N".into()),
                "GPRMC",
                "date",
            ),
            (
                finish("$GPGGA,123519,4807.038,N,01131.000,E,,08,0.9,545.4,M,,M,,".into()),
                "GPGGA",
                "quality",
            ),
            (
                finish("$GPGGA,123519,4807.038,N,01131.000,E,9,08,0.9,545.4,M,,M,,".into()),
                "GPGGA",
                "quality",
            ),
            (
                finish("$GPGGA,123519,48x7.038,N,01131.000,E,1,08,0.9,545.4,M,,M,,".into()),
                "GPGGA",
                "latitude",
            ),
            (
                finish("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,Z".into()),
                "GPVTG",
                "mode",
            ),
            (
                finish("$GPVTG,054.7,X,034.4,M,005.5,N,010.2,K,A".into()),
                "GPVTG",
                "track unit",
            ),
            (
                finish("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K".replace(",K", "")),
                "GPVTG",
                "fields",
            ),
            (
                finish("$GPVTG,054.7,T,034.4,M,5.5.5,N,,K,A".into()),
                "GPVTG",
                "knots",
            ),
            (
                finish("$GPZDA,160012.71,11,13,2004,00,00".into()),
                "GPZDA",
                "month",
            ),
            (
                r#"{"class":"TPV","mode":3,"speed":-0.1}"#.into(),
                "TPV",
                "speed",
            ),
            (
                r#"{"class":"TPV","mode":3,"track":400}"#.into(),
                "TPV",
                "track",
            ),
            (r#"{"class":"TPV","mode":7}"#.into(), "TPV", "mode"),
            (r#"{"class":"TPV","mode":-1}"#.into(), "TPV", "mode"),
            (
                r#"{"class":"TPV","mode":3,"speed":"fast"}"#.into(),
                "TPV",
                "speed",
            ),
            (r#"{"class":"TPV","mode":3,"eps":-1}"#.into(), "TPV", "eps"),
            (
                r#"{"class":"TPV","time":"yesterday"}"#.into(),
                "TPV",
                "time",
            ),
            (r#"{"class":"SKY","hdop":-1}"#.into(), "SKY", "hdop"),
            (
                r#"{"class":"SKY","satellites":[{"used":1}]}"#.into(),
                "SKY",
                "satellites[0].used",
            ),
        ];
        for (line, sentence, field) in cases {
            match decode(&line) {
                Err(GnssError::BadField {
                    sentence: s,
                    field: f,
                    reason,
                }) => {
                    assert_eq!(
                        (s.as_str(), f.as_str()),
                        (sentence, field),
                        "{line}: {reason}"
                    );
                }
                other => panic!("{line}: {other:?}"),
            }
        }
    }

    #[test]
    fn gpsd_vectors() {
        let r = ok(GPSD_TPV_3D);
        assert_eq!(r.sentence, GnssSentence::Tpv);
        assert_eq!(r.mode, Some(FixMode::Fix3d));
        assert!(close(r.time_unix_s, T0 + 2.2, 1e-6), "{r:?}");
        assert_eq!((r.speed_mps, r.track_deg), (Some(2.6), Some(50.0)));
        assert_eq!((r.climb_mps, r.speed_err_mps), (Some(0.0), Some(102.85)));
        let r = ok(GPSD_TPV_NO_FIX);
        assert_eq!(r.mode, Some(FixMode::None));
        assert_eq!(r.time_unix_s, Some(T0 + 3.0));
        assert_eq!((r.speed_mps, r.track_deg, r.climb_mps), (None, None, None));
        let r = ok(GPSD_SKY);
        assert_eq!(r.sentence, GnssSentence::Sky);
        assert_eq!(
            (r.mode, r.satellites_used, r.hdop),
            (None, Some(8), Some(0.9))
        );
        for (line, class) in [
            (GPSD_VERSION, "VERSION"),
            (GPSD_DEVICES, "DEVICES"),
            (GPSD_WATCH, "WATCH"),
            (GPSD_DEVICE, "DEVICE"),
        ] {
            assert_eq!(
                decode(line),
                Err(GnssError::Unsupported { name: class.into() })
            );
        }
        // A mode-2 TPV keeps its speed, a speed in a no-fix TPV is dropped, and without uSat
        // the used satellites are counted.
        let r = ok(r#"{"class":"TPV","mode":2,"speed":1.5,"track":359.5}"#);
        assert_eq!(
            (r.mode, r.speed_mps, r.track_deg),
            (Some(FixMode::Fix2d), Some(1.5), Some(359.5))
        );
        let r = ok(r#"{"class":"TPV","mode":0,"speed":1.5,"track":359.5}"#);
        assert_eq!(
            (r.mode, r.speed_mps, r.track_deg),
            (Some(FixMode::None), None, None)
        );
        let r = ok(r#"{"class":"TPV","speed":1.5}"#);
        assert_eq!((r.mode, r.speed_mps), (None, None));
        let r = ok(
            r#" {"class":"SKY","satellites":[{"used":true},{"used":false},{"PRN":3},{"used":true}]}"#,
        );
        assert_eq!((r.satellites_used, r.hdop), (Some(2), None));
        let r = ok("\r{\"class\":\"SKY\",\"uSat\":5}");
        assert_eq!(r.satellites_used, Some(5));
        let (got, _) = read([b"\r \t{\"class\":\"SKY\",\"uSat\":5}\r\n".as_slice()]);
        assert_eq!(got, [Ok(r)]);
        let r = ok(r#"{"class":"TPV","mode":3,"track":360.0}"#);
        assert_eq!(r.track_deg, Some(0.0));
    }

    fn stream() -> String {
        [
            encode_rmc("GP", T0, POS, 2.5, 300.0, true),
            encode_vtg("GP", 2.5, 300.0, true),
            encode_gga("GP", T0, POS, 1, 8, 0.9, 12.3),
            format!("{GPSD_TPV_3D}\n"),
            encode_zda("GN", T0),
            format!("{GPSD_SKY}\r\n"),
            encode_rmc("GL", T0 + 0.2, POS, 0.0, 0.0, false),
        ]
        .concat()
    }

    const STREAM_SENTENCES: [GnssSentence; 7] = [
        GnssSentence::Rmc,
        GnssSentence::Vtg,
        GnssSentence::Gga,
        GnssSentence::Tpv,
        GnssSentence::Zda,
        GnssSentence::Sky,
        GnssSentence::Rmc,
    ];

    fn assert_stream(got: &[Result<GnssReport, GnssError>], reader: &GnssReader) {
        let kinds: Vec<_> = got.iter().map(|r| r.as_ref().map(|r| r.sentence)).collect();
        let want: Vec<_> = STREAM_SENTENCES.iter().map(|&s| Ok(s)).collect();
        assert_eq!(kinds, want);
        assert_eq!(
            *reader.stats(),
            GnssStats {
                reports: 7,
                ..GnssStats::default()
            }
        );
        assert_eq!(reader.buffered(), 0);
    }

    #[test]
    fn reader_split_at_every_byte() {
        let text = stream();
        let bytes = text.as_bytes();
        let (whole, reader) = read([bytes]);
        assert_stream(&whole, &reader);
        for at in 0..=bytes.len() {
            let (a, b) = bytes.split_at(at);
            let (got, reader) = read([a, b]);
            assert_eq!(got, whole, "split at {at}");
            assert_stream(&got, &reader);
        }
        let (got, reader) = read(bytes.chunks(1));
        assert_eq!(got, whole);
        assert_stream(&got, &reader);
        // Bare LF endings, and garbage before each `$`.
        let bare = text.replace("\r\n", "\n");
        let (got, reader) = read([bare.as_bytes()]);
        assert_stream(&got, &reader);
        let dirty = text.replace("$G", "\u{0}\u{7f}x*12,$$G");
        let (got, reader) = read([dirty.as_bytes()]);
        assert_stream(&got, &reader);
    }

    #[test]
    fn reader_counts_each_kind_of_failure() {
        let overlong = format!(
            "{{\"class\":\"TPV\",\"x\":\"{}\"}}\r\n",
            "y".repeat(LINE_MAX_LEN)
        );
        let input: Vec<u8> = [
            b"\r\n".as_slice(), // blank
            b"  \t \r\n",       // blank
            b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6B\r\n", // checksum
            encode_rmc("GP", T0, POS, -1.0, 0.0, true).as_bytes(), // bad field
            br#"{"class":"TPV","mode":9}"#, // bad field
            b"\n",
            b"$GPGSV,1,1,00*79\r\n", // other
            GPSD_WATCH.as_bytes(),   // other
            b"\n",
            br#"{"class":"ERROR","message":"bad"}"#, // other (gpsd)
            b"\n",
            b"no dollar\r\n",                              // malformed
            b"{\"class\":\r\n",                            // malformed
            b"$GPRMC,\xff\xfe*00\r\n",                     // malformed
            b"{\"class\":\"\xff\"}\n",                     // malformed
            overlong.as_bytes(),                           // malformed
            encode_vtg("GP", 2.5, 300.0, true).as_bytes(), // report
            b"{\"class\":\"SKY\",\"path\":\"$GPRMC\"}\n",  // report
        ]
        .concat();
        for chunk in [1, 7, 64, input.len()] {
            let (got, reader) = read(input.chunks(chunk));
            let stats = *reader.stats();
            assert_eq!(
                stats,
                GnssStats {
                    reports: 2,
                    checksum_errors: 1,
                    bad_fields: 2,
                    other: 3,
                    malformed: 5,
                },
                "chunk {chunk}"
            );
            assert_eq!(stats.lines(), got.len() as u64);
            assert_eq!(
                got[10],
                Err(GnssError::TooLong {
                    len: overlong.len() - 2,
                    limit: LINE_MAX_LEN
                })
            );
            assert!(
                matches!(got[5], Err(GnssError::Gpsd { .. })),
                "{:?}",
                got[5]
            );
        }
    }

    #[test]
    fn reader_overlong_lines_are_never_held() {
        for extra in [0usize, 1, 2, 5000] {
            let overlong = format!(
                "{{\"class\":\"X{}\"}}\r\n",
                "A".repeat(LINE_MAX_LEN - 13 + extra)
            );
            assert_eq!(overlong.len(), LINE_MAX_LEN + extra + 2);
            let input = format!("{overlong}{}", stream());
            for chunk in [1, 100, input.len()] {
                let (got, reader) = read(input.as_bytes().chunks(chunk));
                if extra == 0 {
                    // Exactly the limit: decoded (a class not read here).
                    assert!(
                        matches!(got[0], Err(GnssError::Unsupported { .. })),
                        "{:?}",
                        got[0]
                    );
                } else {
                    let len = LINE_MAX_LEN + extra;
                    assert_eq!(
                        got[0],
                        Err(GnssError::TooLong {
                            len,
                            limit: LINE_MAX_LEN
                        })
                    );
                }
                let rest = GnssReader {
                    stats: GnssStats {
                        reports: 7,
                        ..GnssStats::default()
                    },
                    ..reader.clone()
                };
                assert_stream(&got[1..], &rest);
                assert_eq!(reader.stats().lines(), 8);
            }
        }
        // A long run without LF holds at most one line's worth.
        let mut reader = GnssReader::new();
        let mut n = 0;
        for _ in 0..100 {
            reader.push(&[b'x'; 1000], |_| n += 1);
            assert!(reader.buffered() <= LINE_MAX_LEN + 1);
        }
        reader.push(b"\n", |r| {
            assert_eq!(
                r,
                Err(GnssError::TooLong {
                    len: 100_000,
                    limit: LINE_MAX_LEN
                })
            );
            n += 1;
        });
        assert_eq!(n, 1);
        // A `$` starts a sentence afresh, even in an overlong line.
        let line = format!(
            "{}{}",
            "x".repeat(2 * LINE_MAX_LEN),
            encode_vtg("GP", 1.0, 2.0, true)
        );
        let (got, _) = read([line.as_bytes()]);
        assert_eq!(got.len(), 1);
        assert!(got[0].is_ok(), "{got:?}");
    }

    #[test]
    fn error_messages() {
        let cases = [
            (
                GnssError::Checksum {
                    calculated: 0x6A,
                    found: 0x0B,
                },
                "bad checksum: calculated 6A, found 0B",
            ),
            (
                GnssError::TooLong {
                    len: 9000,
                    limit: 8192,
                },
                "line too long: 9000 bytes, limit 8192",
            ),
            (
                GnssError::Unsupported {
                    name: "GPGSV".into(),
                },
                "GPGSV: unsupported",
            ),
            (
                GnssError::Gpsd {
                    message: "no such device".into(),
                },
                "gpsd error: no such device",
            ),
            (
                bad_field("GPRMC", "speed", "-1 m/s is not a finite speed >= 0"),
                "GPRMC speed: -1 m/s is not a finite speed >= 0",
            ),
            (
                malformed("no '*' checksum"),
                "malformed line: no '*' checksum",
            ),
            (
                GnssError::InvalidJson {
                    reason: "EOF".into(),
                },
                "invalid json: EOF",
            ),
        ];
        for (err, msg) in cases {
            assert_eq!(err.to_string(), msg);
        }
    }

    #[test]
    fn encoders_write_what_gpsd_read() {
        assert_eq!(
            encode_rmc("GP", T0, POS, 2.5, 300.0, true),
            "$GPRMC,070000.00,A,4307.40736,N,07039.25926,W,4.860,300.00,171226,,,A*72\r\n"
        );
        assert_eq!(
            encode_rmc("GP", T0 + 3.0, POS, 2.5, 300.0, false),
            "$GPRMC,070003.00,V,,,,,,,171226,,,N*78\r\n"
        );
        assert_eq!(
            encode_vtg("GP", 2.5, 300.0, true),
            "$GPVTG,300.00,T,,M,4.860,N,9.000,K,A*3D\r\n"
        );
        assert_eq!(
            encode_vtg("GP", 2.5, 300.0, false),
            "$GPVTG,,T,,M,,N,,K,N*2C\r\n"
        );
        assert_eq!(
            encode_gga("GP", T0, POS, 1, 8, 0.9, 12.3),
            "$GPGGA,070000.00,4307.40736,N,07039.25926,W,1,08,0.9,12.3,M,,M,,*57\r\n"
        );
        assert_eq!(
            encode_gga("GP", T0 + 3.0, POS, 0, 8, 0.9, 12.3),
            "$GPGGA,070003.00,,,,,0,08,0.9,,M,,M,,*63\r\n"
        );
        assert_eq!(
            encode_zda("GP", T0 + 0.005),
            "$GPZDA,070000.01,17,12,2026,00,00*63\r\n"
        );
        // Rounding carries into the next minute, hour and day.
        assert!(
            encode_zda("GP", T0 + 17.0 * 3600.0 - 0.001).starts_with("$GPZDA,000000.00,18,12,2026")
        );
        assert!(nmea_angle(-0.999_999_999, 2, 'N', 'S').starts_with("0100.00000,S"));
    }

    proptest! {
        #[test]
        fn encoded_sentences_round_trip(
            talker in "[A-Z]{2}",
            t_s in 946_684_800.0f64..4_102_444_799.0, // 2000-01-01 .. 2099-12-31
            speed_mps in 0.0f64..60.0,
            track_deg in 0.0f64..360.0,
            valid in any::<bool>(),
            sats in 0u32..40,
            hdop in 0.0f64..50.0,
            chunk in 1usize..80,
        ) {
            prop_assume!(!talker.starts_with('P'));
            let text = [
                encode_rmc(&talker, t_s, POS, speed_mps, track_deg, valid),
                encode_vtg(&talker, speed_mps, track_deg, valid),
                encode_gga(&talker, t_s, POS, u8::from(valid), sats, hdop, 10.0),
                encode_zda(&talker, t_s),
            ]
            .concat();
            let (got, reader) = read(text.as_bytes().chunks(chunk));
            prop_assert_eq!(reader.stats().reports, 4, "{}: {:?}", text, got);
            let r: Vec<GnssReport> = got.into_iter().flatten().collect();
            let mode = if valid { FixMode::Fix2d } else { FixMode::None };
            prop_assert_eq!(r[0].mode, Some(mode));
            prop_assert_eq!(r[1].mode, Some(mode));
            prop_assert_eq!(r[2].mode, Some(if valid { FixMode::Fix3d } else { FixMode::None }));
            // Time to 0.01 s, speed to 0.0005 kn (RMC) or km/h (VTG), track to 0.005°
            // (360.00 read as 0).
            for i in [0, 3] {
                prop_assert!(close(r[i].time_unix_s, t_s, 0.005 + 1e-6), "{:?}", r[i]);
            }
            for (i, tol) in [(0, 0.0005 * MPS_PER_KNOT), (1, 0.0005 * MPS_PER_KMH)] {
                if valid {
                    prop_assert!(close(r[i].speed_mps, speed_mps, tol + 1e-12), "{:?}", r[i]);
                    let track = r[i].track_deg.unwrap_or(f64::NAN);
                    let d = (track - track_deg).rem_euclid(360.0);
                    prop_assert!(d.min(360.0 - d) <= 0.005 + 1e-9, "{:?}", r[i]);
                    prop_assert!((0.0..360.0).contains(&track));
                } else {
                    prop_assert_eq!((r[i].speed_mps, r[i].track_deg), (None, None));
                }
            }
            prop_assert_eq!(r[2].satellites_used, Some(sats));
            prop_assert!(close(r[2].hdop, hdop, 0.05 + 1e-9));
        }

        #[test]
        fn arbitrary_bytes_never_panic(
            bytes in prop::collection::vec(
                prop_oneof![any::<u8>(), Just(b'$'), Just(b'\n'), Just(b'*'), Just(b','), Just(b'{')],
                0..1000,
            ),
            chunk in 1usize..64,
        ) {
            let (got, reader) = read(bytes.chunks(chunk));
            let (whole, _) = read([bytes.as_slice()]);
            prop_assert_eq!(&got, &whole);
            prop_assert_eq!(reader.stats().lines(), got.len() as u64);
            for r in got.iter().flatten() {
                prop_assert!(sane(r), "{:?}", r);
            }
        }

        #[test]
        fn mutated_sentences_never_panic(i in 0usize..4, at in 0usize..80, b in any::<u8>()) {
            let line = [
                encode_rmc("GP", T0, POS, 2.5, 300.0, true),
                encode_vtg("GP", 2.5, 300.0, true),
                encode_gga("GP", T0, POS, 1, 8, 0.9, 12.3),
                encode_zda("GP", T0),
            ][i].clone();
            let mut bytes = line.trim_end().as_bytes().to_vec();
            let at = at % bytes.len();
            bytes[at] = b;
            // With the checksum recomputed, the mutation reaches the field decoders.
            if let Ok(text) = std::str::from_utf8(&bytes) {
                if let Some((body, _)) = text.split_once('*') {
                    if let Ok(r) = decode(&finish(body.to_owned())) {
                        prop_assert!(sane(&r), "{:?}", r);
                    }
                }
            }
            if let Ok(r) = decode_line(&bytes) {
                prop_assert!(sane(&r), "{:?}", r);
            }
        }
    }
}
