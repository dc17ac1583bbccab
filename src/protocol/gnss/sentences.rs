//! The receiver's NMEA 0183 sentences (docs/wire-formats.md §3.3): RMC, VTG, GGA and ZDA
//! decoded into a [`GnssReport`] on the sentence layer's envelope, and their encoders for the
//! simulator. Other sentences are normal traffic, `Unsupported`.

use super::report::{
    FixMode, GnssError, GnssReport, GnssSentence, bad_field, checked_hdop, checked_speed,
    checked_track, checked_variation, malformed,
};
use crate::protocol::sentence::{EnvelopeError, Sentence, angle_fields, encode};
use crate::protocol::utc::{DAY_S, civil_from_days, days_from_civil, nmea_time, rmc_date};
use nmea::SentenceType;
use nmea::sentences::rmc::RmcStatusOfFix;
use nmea::sentences::{FaaMode, FixType};

/// m/s per knot: a knot is one nautical mile (1852 m, exactly) per hour.
pub(super) const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;
/// m/s per km/h.
pub(super) const MPS_PER_KMH: f64 = 1000.0 / 3600.0;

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

/// An NMEA angle, `d..dmm.mmmm` and its hemisphere letter (`positive` or `negative`), deg;
/// both empty is `None`. At most `max_deg`, minutes below 60.
fn nmea_angle_field(
    sentence: &str,
    field: &str,
    text: &str,
    hemisphere: &str,
    [positive, negative]: [&str; 2],
    max_deg: f64,
) -> Result<Option<f64>, GnssError> {
    if text.is_empty() && hemisphere.is_empty() {
        return Ok(None);
    }
    let value = number(sentence, field, text)?
        .ok_or_else(|| bad_field(sentence, field, format!("empty, with {hemisphere:?}")))?;
    let degrees = (value / 100.0).trunc();
    let minutes = value - 100.0 * degrees;
    let deg = degrees + minutes / 60.0;
    if value < 0.0 || minutes >= 60.0 || deg > max_deg {
        return Err(bad_field(
            sentence,
            field,
            format!("{text:?} is not an angle"),
        ));
    }
    match hemisphere {
        h if h == positive => Ok(Some(deg)),
        h if h == negative => Ok(Some(-deg)),
        h => Err(bad_field(
            sentence,
            field,
            format!("hemisphere {h:?} is not {positive} or {negative}"),
        )),
    }
}

/// A dual-antenna receiver's true heading on the GNSS stream (HDT, THS, `$PASHR`), read as
/// the compass port reads it (docs/wire-formats.md §2.3); one that says it is not valid, or
/// leaves the heading empty, is a report without a heading.
fn decode_heading(line: &str, address: &str) -> Result<GnssReport, GnssError> {
    use crate::protocol::compass::{self, CompassError};
    let heading = match compass::decode_sentence(line) {
        Ok(h) => Some(h.heading_deg),
        Err(CompassError::NotValid { .. } | CompassError::EmptyHeading { .. }) => None,
        Err(CompassError::OutOfRange { heading_deg }) => {
            return Err(bad_field(
                address,
                "heading",
                format!("{heading_deg} is not in [0, 360]"),
            ));
        }
        Err(e) => return Err(malformed(format!("{address}: {e}"))),
    };
    Ok(GnssReport {
        heading_deg: heading,
        ..GnssReport::empty(GnssSentence::Heading)
    })
}

/// RMC's magnetic variation, `d.d,E|W`, deg (E positive): a value without its direction, or
/// a direction alone, says nothing (`None`).
fn rmc_variation(sentence: &str, value: &str, direction: &str) -> Result<Option<f64>, GnssError> {
    let sign = match direction {
        "E" => 1.0,
        "W" => -1.0,
        "" => return Ok(None),
        d => {
            return Err(bad_field(
                sentence,
                "variation E/W",
                format!("{d:?} is not E or W"),
            ));
        }
    };
    match number(sentence, "variation", value)? {
        Some(v) if v < 0.0 => Err(bad_field(
            sentence,
            "variation",
            format!("{v} is negative (the sign is the E/W letter)"),
        )),
        Some(v) => checked_variation(sentence, "variation", sign * v).map(Some),
        None => Ok(None),
    }
}

/// The latitude and longitude at `fields[at..at + 4]` (RMC from 2, GGA from 1), if both.
fn nmea_position(
    sentence: &str,
    fields: &[&str],
    at: usize,
) -> Result<Option<[f64; 2]>, GnssError> {
    let f = |i: usize| fields.get(at + i).copied().unwrap_or_default();
    let lat = nmea_angle_field(sentence, "latitude", f(0), f(1), ["N", "S"], 90.0)?;
    let lon = nmea_angle_field(sentence, "longitude", f(2), f(3), ["E", "W"], 180.0)?;
    Ok(lat.zip(lon).map(|(lat, lon)| [lat, lon]))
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

/// The sentence layer's envelope, in this reader's errors: `TooLong` names its limit, the
/// checksum is its own counter, every other fault is malformed.
fn envelope(line: &str) -> Result<Sentence<'_>, GnssError> {
    Sentence::parse(line).map_err(|e| match e {
        EnvelopeError::TooLong { len } => GnssError::TooLong {
            len,
            limit: crate::protocol::sentence::SENTENCE_MAX_LEN,
        },
        EnvelopeError::Checksum { calculated, found } => GnssError::Checksum { calculated, found },
        other => malformed(other.to_string()),
    })
}

/// Decodes one NMEA sentence (from its `$`, without CR LF), any talker.
///
/// RMC and GGA go through the `nmea` crate's decoders; their time and date fields are
/// read here too, because the crate gives them as `chrono` values (this crate does not
/// depend on chrono) and reads RMC's two-digit years 83-99 as 1983-1999. VTG is decoded here
/// (`nmea` 0.6 never read its km/h field when the knots unit letter is there, nor its FAA
/// mode), and so is ZDA (`nmea` refuses a signed local zone, which NMEA allows). Read as gpsd
/// reads them: the Motorola RMC ([`motorola_rmc`]) and a GGA with an empty quality (no fix).
pub fn decode_sentence(line: &str) -> Result<GnssReport, GnssError> {
    let sentence = envelope(line)?;
    let (address, data) = (sentence.address(), sentence.data());
    // A talker sentence (two characters, not `P`, which starts a proprietary address).
    let kind = sentence.id().unwrap_or_default();
    if matches!(kind, "HDT" | "THS") || address == "PASHR" {
        return decode_heading(line, address);
    }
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
    let fields: Vec<&str> = data.split(',').collect();
    let field = |i: usize| fields.get(i).copied().unwrap_or_default();
    match kind {
        "ZDA" => return decode_zda(address, &fields),
        "GGA" if fields.len() == GGA_FIELDS.len() && field(5).is_empty() => {
            return gga_without_quality(address, &fields);
        }
        _ => {}
    }
    // The Motorola RMC goes to `nmea` in the standard form.
    let standard = if kind == "RMC" {
        motorola_rmc(address, &fields)
    } else {
        None
    };
    let (line, data) = match &standard {
        Some(s) => {
            let s = s.trim_end();
            (s, &s[address.len() + 2..s.len() - 3])
        }
        None => (line, data),
    };
    let sentence = nmea::parse_nmea_sentence(line).map_err(|e| malformed(e.to_string()))?;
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
            let position = nmea_position(address, &fields, 2)?.filter(|_| valid);
            // The Motorola form's variation has no direction: not read.
            let variation = if standard.is_some() {
                None
            } else {
                rmc_variation(address, field(9), field(10))?.filter(|_| valid)
            };
            Ok(GnssReport {
                mode: Some(if valid { FixMode::Fix2d } else { FixMode::None }),
                lat_lon_deg: position,
                variation_deg: variation,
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
            let position = nmea_position(address, &fields, 1)?.filter(|_| mode != FixMode::None);
            Ok(GnssReport {
                mode: Some(mode),
                lat_lon_deg: position,
                satellites_used: gga.fix_satellites,
                // Read as f64, not the crate's f32 (as for RMC's speed).
                hdop: number(address, "hdop", field(7))?
                    .map(|h| checked_hdop(address, h))
                    .transpose()?,
                ..GnssReport::empty(GnssSentence::Gga)
            })
        }
        _ => Err(GnssError::Unsupported {
            name: address.to_owned(),
        }),
    }
}

/// The Motorola Oncore's RMC, `...,date,variation,mode`: eleven fields, the FAA mode letter
/// where the variation's E/W belongs (gpsd reads it so). Given as the standard twelve-field
/// RMC with the variation left empty (it has no direction); `None` for any other RMC. An `E`
/// there stays a direction: it is read as the standard form.
fn motorola_rmc(address: &str, fields: &[&str]) -> Option<String> {
    let [head @ .., _variation, mode] = fields else {
        return None;
    };
    let motorola =
        fields.len() == 11 && !matches!(*mode, "E" | "W" | "") && faa_mode(mode).is_some();
    motorola.then(|| encode(&format!("{address},{},,,{mode}", head.join(","))))
}

/// A GGA whose quality field is empty (a cold start's `$GPGGA,,,,,,,,,,,,,,*56`, or a
/// receiver without a fix yet): no fix, as gpsd reads it; the satellites and HDOP as sent.
fn gga_without_quality(address: &str, fields: &[&str]) -> Result<GnssReport, GnssError> {
    let satellites = match fields[6] {
        "" => None,
        s if s.len() <= 3 && s.bytes().all(|b| b.is_ascii_digit()) => s.parse().ok(),
        s => {
            return Err(bad_field(
                address,
                "satellites",
                format!("{s:?} is not a count"),
            ));
        }
    };
    Ok(GnssReport {
        mode: Some(FixMode::None),
        satellites_used: satellites,
        hdop: number(address, "hdop", fields[7])?
            .map(|h| checked_hdop(address, h))
            .transpose()?,
        ..GnssReport::empty(GnssSentence::Gga)
    })
}

/// ZDA data fields: `hhmmss.ss,dd,mm,yyyy,zh,zm` (UTC time, day, month, year, and the local
/// zone's hours, which may carry a sign, and minutes). The zone is checked, not used: the
/// time is UTC. Without the whole date, no time.
fn decode_zda(address: &str, fields: &[&str]) -> Result<GnssReport, GnssError> {
    let &[time, day, month, year, zone_h, zone_m] = fields else {
        return Err(bad_field(
            address,
            "fields",
            format!("{} data fields, expected 6", fields.len()),
        ));
    };
    let time = nmea_time(time).map_err(|r| bad_field(address, "time", r))?;
    let part = |name: &str, text: &str, width: usize| -> Result<Option<u32>, GnssError> {
        match text {
            "" => Ok(None),
            t if t.len() == width && t.bytes().all(|b| b.is_ascii_digit()) => Ok(t.parse().ok()),
            t => Err(bad_field(
                address,
                name,
                format!("{t:?} is not {width} digits"),
            )),
        }
    };
    let (day, month, year) = (
        part("day", day, 2)?,
        part("month", month, 2)?,
        part("year", year, 4)?,
    );
    if let Some(m) = month.filter(|m| !(1..=12).contains(m)) {
        return Err(bad_field(address, "month", format!("{m} is not 1-12")));
    }
    let hours = zone_h.strip_prefix(['+', '-']).unwrap_or(zone_h);
    let hours_ok = zone_h.is_empty()
        || (!hours.is_empty()
            && hours.len() <= 2
            && hours.bytes().all(|b| b.is_ascii_digit())
            && hours.parse::<u32>().is_ok_and(|h| h <= 14));
    if !hours_ok {
        return Err(bad_field(
            address,
            "zone hours",
            format!("{zone_h:?} is not -14 to +14"),
        ));
    }
    if part("zone minutes", zone_m, 2)?.is_some_and(|m| m >= 60) {
        return Err(bad_field(
            address,
            "zone minutes",
            format!("{zone_m:?} is not 00-59"),
        ));
    }
    let date = match (year, month, day) {
        (Some(y), Some(m), Some(d)) => {
            Some(days_from_civil(i64::from(y), m, d).ok_or_else(|| {
                bad_field(
                    address,
                    "day",
                    format!("{y:04}-{m:02}-{d:02} is not a date"),
                )
            })?)
        }
        _ => None,
    };
    Ok(GnssReport {
        time_unix_s: date.zip(time).map(|(d, t)| (d * DAY_S) as f64 + t),
        ..GnssReport::empty(GnssSentence::Zda)
    })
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
pub(super) fn nmea_angle(deg: f64, width: usize, pos: char, neg: char) -> String {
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
    encode_rmc_stating(
        talker,
        unix_s,
        lat_lon_deg,
        speed_mps,
        track_deg,
        valid,
        None,
    )
}

/// [`encode_rmc`] stating the magnetic variation `variation_deg` (E positive, one decimal)
/// when `valid`, as receivers do from their own model.
pub fn encode_rmc_stating(
    talker: &str,
    unix_s: f64,
    lat_lon_deg: [f64; 2],
    speed_mps: f64,
    track_deg: f64,
    valid: bool,
    variation_deg: Option<f64>,
) -> String {
    let (days, time) = nmea_day_time(unix_s);
    let (year, month, day) = civil_from_days(days);
    let date = format!("{day:02}{month:02}{:02}", year.rem_euclid(100));
    if valid {
        let variation = angle_fields(variation_deg);
        encode(&format!(
            "{talker}RMC,{time},A,{},{},{:.3},{track_deg:.2},{date},{variation},A",
            nmea_angle(lat_lon_deg[0], 2, 'N', 'S'),
            nmea_angle(lat_lon_deg[1], 3, 'E', 'W'),
            speed_mps / MPS_PER_KNOT,
        ))
    } else {
        encode(&format!("{talker}RMC,{time},V,,,,,,,{date},,,N"))
    }
}

/// `$<talker>VTG` (NMEA 2.3): true track to 0.01°, no magnetic track, speed in knots and km/h
/// to 0.001, FAA mode `A`. Not `valid`: empty values, mode `N`.
pub fn encode_vtg(talker: &str, speed_mps: f64, track_deg: f64, valid: bool) -> String {
    if valid {
        encode(&format!(
            "{talker}VTG,{track_deg:.2},T,,M,{:.3},N,{:.3},K,A",
            speed_mps / MPS_PER_KNOT,
            speed_mps / MPS_PER_KMH
        ))
    } else {
        encode(&format!("{talker}VTG,,T,,M,,N,,K,N"))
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
        encode(&format!(
            "{talker}GGA,{time},,,,,0,{satellites:02},{hdop:.1},,M,,M,,"
        ))
    } else {
        encode(&format!(
            "{talker}GGA,{time},{},{},{quality},{satellites:02},{hdop:.1},{altitude_m:.1},M,,M,,",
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
    encode(&format!(
        "{talker}ZDA,{time},{day:02},{month:02},{year:04},00,00"
    ))
}
