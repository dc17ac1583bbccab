//! gpsd's JSON reports (docs/wire-formats.md §3.5), as the daemon reads them from gpsd's
//! socket: TPV and SKY decoded into a [`GnssReport`], `ERROR` kept apart so that gpsd's
//! message can be logged, every other class normal traffic.

use super::report::{
    FixMode, GnssError, GnssReport, GnssSentence, bad_field, checked_hdop, checked_position,
    checked_speed, checked_track, checked_variation,
};
use crate::protocol::source::SourceName;
use crate::protocol::utc::iso8601_unix_s;
use serde::Deserialize;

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
    lat: Option<f64>,
    lon: Option<f64>,
    magvar: Option<f64>,
    device: Option<String>,
}

/// gpsd's ATT report, the field read: the true heading, deg.
#[derive(Deserialize)]
struct Att {
    heading: Option<f64>,
    device: Option<String>,
}

/// The end of gpsd's device name, at most 8 characters: `/dev/ttyUSB0` is `ttyUSB0`;
/// `gpsd` without one.
fn device_source(device: Option<&str>) -> SourceName {
    let device = device.unwrap_or("gpsd");
    let tail = device.rsplit('/').next().unwrap_or(device);
    let cut = tail.char_indices().rev().nth(7).map_or(0, |(i, _)| i);
    SourceName::new(&tail[cut..])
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
            let position = match (tpv.lat, tpv.lon) {
                (Some(lat), Some(lon)) if valid => Some(checked_position("TPV", lat, lon)?),
                _ => None,
            };
            let variation = tpv
                .magvar
                .map(|v| checked_variation("TPV", "magvar", v))
                .transpose()?;
            Ok(GnssReport {
                mode,
                source: device_source(tpv.device.as_deref()),
                lat_lon_deg: position,
                variation_deg: variation,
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
        "ATT" => {
            let att: Att = from_json("ATT", line)?;
            let heading = match att.heading {
                Some(h) if h.is_finite() && (0.0..=360.0).contains(&h) => Some(h % 360.0),
                Some(h) => {
                    return Err(bad_field(
                        "ATT",
                        "heading",
                        format!("{h} is not in [0, 360]"),
                    ));
                }
                None => None,
            };
            Ok(GnssReport {
                heading_deg: heading,
                source: device_source(att.device.as_deref()),
                ..GnssReport::empty(GnssSentence::Att)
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
