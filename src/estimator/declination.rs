//! The magnetic declination that turns a magnetic heading (HDM, or an HDG that leaves its
//! variation empty) into a true one (docs/wire-formats.md §2.4). In order: the variation the
//! GNSS receiver states (RMC, gpsd's TPV `magvar`); the World Magnetic Model 2025 at the
//! receiver's position and date ([`crate::geomag`]); `compass.declination_deg`. An HDG's own
//! variation field comes first of all, sentence by sentence, in the compass reader. Without
//! any, a magnetic heading is taken as true: the status says so. Pure: no clock, no I/O.

use serde::Serialize;

use crate::geomag;
use crate::protocol::gnss::GnssReport;
use crate::protocol::utc::{DAY_S, civil_from_days};

/// A position this far from the last one (either coordinate), deg, or this much later, s,
/// takes the model again: the declination changes by less than 0.1° over either.
const WMM_MOVE_DEG: f64 = 0.05;
const WMM_AGE_S: f64 = 86_400.0;

/// Below this horizontal field the declination is not a usable compass correction (near the
/// magnetic poles, as the WMM report warns), nT.
const WMM_MIN_HORIZONTAL_NT: f64 = 2_000.0;

/// Where the declination in use comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeclinationSource {
    /// The GNSS receiver's stated variation (RMC, TPV `magvar`).
    Gnss,
    /// The World Magnetic Model 2025 at the receiver's position and date.
    Wmm2025,
    /// `compass.declination_deg`.
    Config,
    /// None: magnetic headings are taken as true.
    #[default]
    None,
}

impl DeclinationSource {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Gnss => "gnss",
            Self::Wmm2025 => "wmm2025",
            Self::Config => "config",
            Self::None => "none",
        }
    }
}

/// The declination in use and where it comes from.
#[derive(Clone, Debug, Default)]
pub struct Declination {
    configured: Option<f64>,
    stated_deg: Option<f64>,
    /// The model's value and the position and UTC it was taken at.
    model: Option<(f64, [f64; 2], f64)>,
    /// Positions where the model gave no usable value (out of its dates, at a magnetic pole).
    model_refusals: u64,
    /// Why the model last refused, for the log.
    last_refusal: Option<String>,
}

impl Declination {
    /// With `configured` (`compass.declination_deg`) as the last resort.
    pub fn new(configured: Option<f64>) -> Self {
        Self {
            configured,
            ..Self::default()
        }
    }

    /// A GNSS report, with the UTC of the latest fix that stated one (s since 1970). Returns
    /// whether the declination in use changed.
    pub fn on_gnss(&mut self, r: &GnssReport, utc_s: Option<f64>) -> bool {
        let before = self.current();
        if let Some(v) = r.variation_deg {
            self.stated_deg = Some(v);
        }
        if let (Some(pos), Some(utc)) = (r.lat_lon_deg, utc_s) {
            let due = self.model.is_none_or(|(_, at, t)| {
                (pos[0] - at[0]).abs() > WMM_MOVE_DEG
                    || (pos[1] - at[1]).abs() > WMM_MOVE_DEG
                    || (utc - t).abs() > WMM_AGE_S
            });
            if due {
                match model_declination_deg(pos, utc) {
                    Ok(d) => self.model = Some((d, pos, utc)),
                    Err(why) => {
                        self.model = None;
                        self.model_refusals += 1;
                        self.last_refusal = Some(why);
                    }
                }
            }
        }
        self.current() != before
    }

    /// The declination in use, deg (E positive), and its source.
    pub fn current(&self) -> (Option<f64>, DeclinationSource) {
        if let Some(d) = self.stated_deg {
            (Some(d), DeclinationSource::Gnss)
        } else if let Some((d, _, _)) = self.model {
            (Some(d), DeclinationSource::Wmm2025)
        } else if let Some(d) = self.configured {
            (Some(d), DeclinationSource::Config)
        } else {
            (None, DeclinationSource::None)
        }
    }

    /// Positions at which the model gave no usable declination, and the last reason.
    pub fn model_refusals(&self) -> (u64, Option<&str>) {
        (self.model_refusals, self.last_refusal.as_deref())
    }
}

/// The model's declination at sea level at `pos` at `utc_s`, or why not.
fn model_declination_deg(pos: [f64; 2], utc_s: f64) -> Result<f64, String> {
    let days = (utc_s / DAY_S as f64).floor();
    if !days.is_finite() {
        return Err(format!("time {utc_s} s is not a date"));
    }
    let (y, m, d) = civil_from_days(days as i64);
    let year = i32::try_from(y)
        .ok()
        .and_then(|y| geomag::decimal_year(y, m, d))
        .ok_or_else(|| format!("{y}-{m:02}-{d:02} is not a date"))?;
    let field = geomag::field(pos[0], pos[1], 0.0, year).map_err(|e| e.to_string())?;
    if field.horizontal_nt() < WMM_MIN_HORIZONTAL_NT {
        return Err(format!(
            "horizontal field {:.0} nT at {:.2}, {:.2}: too near a magnetic pole for a compass",
            field.horizontal_nt(),
            pos[0],
            pos[1]
        ));
    }
    Ok(field.declination_deg())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::gnss::decode_line;

    /// 2026-06-01 00:00 UTC.
    const JUNE_2026_S: f64 = 1_780_272_000.0;

    fn report(line: &str) -> GnssReport {
        decode_line(line.as_bytes()).unwrap()
    }

    #[test]
    fn the_receiver_s_variation_comes_before_the_model_and_the_model_before_the_config() {
        let mut d = Declination::new(Some(-1.0));
        assert_eq!(d.current(), (Some(-1.0), DeclinationSource::Config));
        // A GGA off Tokyo with a fix: the model at that place and date.
        let gga = report("$GPGGA,000000.00,3536.0000,N,13948.0000,E,1,08,0.9,10.0,M,40.0,M,,*5C");
        assert!(gga.lat_lon_deg.is_some(), "{gga:?}");
        assert!(d.on_gnss(&gga, Some(JUNE_2026_S)));
        let (wmm, source) = d.current();
        assert_eq!(source, DeclinationSource::Wmm2025);
        let june = geomag::decimal_year(2026, 6, 1).unwrap();
        let expected = geomag::declination_deg(35.6, 139.8, 0.0, june).unwrap();
        assert!((wmm.unwrap() - expected).abs() < 1e-9, "{wmm:?} {expected}");
        assert!(wmm.unwrap() < -6.0 && wmm.unwrap() > -9.0, "{wmm:?}");
        // The same place again: not taken again, not changed.
        assert!(!d.on_gnss(&gga, Some(JUNE_2026_S + 60.0)));
        // An RMC stating 7.1 W: that.
        let rmc = report("$GPRMC,000001.00,A,3536.0000,N,13948.0000,E,5.0,90.0,010626,7.1,W,A*1B");
        assert_eq!(rmc.variation_deg, Some(-7.1), "{rmc:?}");
        assert!(d.on_gnss(&rmc, Some(JUNE_2026_S + 1.0)));
        assert_eq!(d.current(), (Some(-7.1), DeclinationSource::Gnss));
    }

    #[test]
    fn the_model_refuses_dates_it_does_not_cover_and_the_magnetic_poles() {
        let mut d = Declination::new(None);
        let gga = report("$GPGGA,000000.00,3536.0000,N,13948.0000,E,1,08,0.9,10.0,M,40.0,M,,*5C");
        // 2019: before the model's epoch.
        d.on_gnss(&gga, Some(1_560_000_000.0));
        assert_eq!(d.current(), (None, DeclinationSource::None));
        let (n, why) = d.model_refusals();
        assert_eq!(n, 1);
        assert!(why.unwrap().contains("2019"), "{why:?}");
        // Near the north magnetic pole (about 85.8 N, 139 E in 2026).
        let pole = GnssReport {
            lat_lon_deg: Some([85.8, 139.0]),
            ..gga
        };
        d.on_gnss(&pole, Some(JUNE_2026_S));
        assert_eq!(d.current(), (None, DeclinationSource::None));
        assert!(d.model_refusals().1.unwrap().contains("magnetic pole"));
    }
}
