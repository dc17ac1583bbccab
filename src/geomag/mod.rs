//! The World Magnetic Model 2025 (WMM2025): the Earth's main magnetic field at a position
//! and date, for turning a magnetic compass heading into a true one (true = magnetic +
//! declination, east positive).
//!
//! Pure code: no I/O, no clock. The coefficients are NOAA NCEI / BGS's official `WMM.COF` of
//! WMM2025 (epoch 2025.0, header `2025.0 WMM-2025 11/13/2024`), embedded unchanged as
//! `WMM2025.COF` beside this file. The World Magnetic Model is a work of the United States
//! government and in the public domain. The model is valid from 2025.0 to 2030.0 (decimal
//! years) and from 1 km below to 850 km above the WGS84 ellipsoid; [`field`] refuses anything
//! outside that rather than extrapolate.
//!
//! The computation is the one of the WMM technical report: geodetic latitude and height on
//! WGS84 to geocentric spherical coordinates, Schmidt semi-normalised associated Legendre
//! functions to degree and order 12, the Gauss coefficients moved to the date by their
//! secular variation (g + Δt·ġ), and the field rotated back from the geocentric to the
//! geodetic north/east/down frame. The unit tests check it on NOAA's published test values
//! (`WMM2025_TEST_VALUES.txt`).
//!
//! At a geographic pole (|latitude| = 90°) the longitude still names the meridian that
//! "north" runs along: the field is that of a point 10⁻¹² rad (about 6 µm) from the pole on
//! that meridian, so nothing is divided by zero and the declination is the limit along it.
//! Near the magnetic poles the horizontal field is weak and the declination, though
//! computed, is an unreliable heading correction (the WMM's "blackout zone", H < 2000 nT):
//! callers can read [`MagneticField::horizontal_nt`].

use std::sync::OnceLock;

/// The coefficient file, as NOAA publishes it.
const COF: &str = include_str!("WMM2025.COF");

/// The model name and epoch the embedded file must declare in its header.
const MODEL_NAME: &str = "WMM-2025";
const EPOCH: f64 = 2025.0;

/// The model's validity in decimal years: from [`VALID_FROM`] to [`VALID_UNTIL`], both
/// included.
pub const VALID_FROM: f64 = 2025.0;
pub const VALID_UNTIL: f64 = 2030.0;

/// The heights above the WGS84 ellipsoid the model is valid for, in metres.
pub const MIN_HEIGHT_M: f64 = -1_000.0;
pub const MAX_HEIGHT_M: f64 = 850_000.0;

/// The degree (and order) of the spherical-harmonic expansion.
const N_MAX: usize = 12;

/// The geomagnetic reference radius, m.
const REFERENCE_RADIUS_M: f64 = 6_371_200.0;
/// WGS84 semi-major axis (m) and flattening.
const WGS84_A_M: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// The smallest cosine of the geocentric latitude used (see the module doc, on the poles).
const POLE_GUARD: f64 = 1e-12;

/// The main field at a point, in the geodetic north/east/down frame, nT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagneticField {
    /// X: northward component.
    pub north_nt: f64,
    /// Y: eastward component.
    pub east_nt: f64,
    /// Z: downward component.
    pub down_nt: f64,
}

impl MagneticField {
    /// D, the declination (magnetic variation): the angle from true north to the horizontal
    /// field, degrees, east positive, in (-180, 180].
    pub fn declination_deg(&self) -> f64 {
        self.east_nt.atan2(self.north_nt).to_degrees()
    }

    /// I, the inclination (dip): the angle from the horizontal down to the field, degrees,
    /// positive downward (northern magnetic hemisphere).
    pub fn inclination_deg(&self) -> f64 {
        self.down_nt.atan2(self.horizontal_nt()).to_degrees()
    }

    /// H, the horizontal intensity, nT.
    pub fn horizontal_nt(&self) -> f64 {
        self.north_nt.hypot(self.east_nt)
    }

    /// F, the total intensity, nT.
    pub fn total_nt(&self) -> f64 {
        self.horizontal_nt().hypot(self.down_nt)
    }
}

/// Why [`field`] gave no field.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum GeomagError {
    #[error("latitude {value} deg is not a finite value in [-90, 90]")]
    Latitude { value: f64 },
    #[error("longitude {value} deg is not finite")]
    Longitude { value: f64 },
    #[error(
        "height {value_m} m is not a finite value in [{min}, {max}] m above the WGS84 \
         ellipsoid (the WMM2025's range)",
        min = MIN_HEIGHT_M,
        max = MAX_HEIGHT_M
    )]
    Height { value_m: f64 },
    #[error(
        "date {value} is outside the WMM2025's validity, {from:.1}..={until:.1}",
        from = VALID_FROM,
        until = VALID_UNTIL
    )]
    Date { value: f64 },
    /// The embedded coefficient file did not parse: a build defect, which a unit test keeps
    /// from shipping.
    #[error("the embedded WMM2025 coefficient file is unusable: {reason}")]
    Coefficients { reason: String },
}

/// The Gauss coefficients at the epoch and their secular variation, indexed `[n][m]`, nT and
/// nT/year.
#[derive(Debug)]
struct Model {
    g: [[f64; N_MAX + 1]; N_MAX + 1],
    h: [[f64; N_MAX + 1]; N_MAX + 1],
    g_dot: [[f64; N_MAX + 1]; N_MAX + 1],
    h_dot: [[f64; N_MAX + 1]; N_MAX + 1],
}

/// Reads a `WMM.COF` file: a header line (epoch, model name, release date), one line
/// `n m g h ġ ḣ` for each degree 1..=12 and order 0..=n, and a line of 9s.
fn parse(text: &str) -> Result<Model, String> {
    let mut lines = text.lines();
    let header = lines.next().ok_or("the file is empty")?;
    let mut head = header.split_whitespace();
    let epoch = head.next().and_then(|s| s.parse::<f64>().ok());
    let name = head.next();
    if epoch != Some(EPOCH) || name != Some(MODEL_NAME) {
        return Err(format!(
            "header {header:?} does not declare epoch {EPOCH:.1} of {MODEL_NAME}"
        ));
    }
    let zero = [[0.0; N_MAX + 1]; N_MAX + 1];
    let mut model = Model {
        g: zero,
        h: zero,
        g_dot: zero,
        h_dot: zero,
    };
    let mut seen = [[false; N_MAX + 1]; N_MAX + 1];
    let mut ended = false;
    for line in lines {
        if line.trim_start().starts_with("9999") {
            ended = true;
            break;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [n, m, g, h, g_dot, h_dot] = fields.as_slice() else {
            return Err(format!("line {line:?} has not six fields"));
        };
        let index = |s: &str| {
            s.parse::<usize>()
                .map_err(|e| format!("line {line:?}: degree or order {s:?}: {e}"))
        };
        let number = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("line {line:?}: {s:?} is not a number"))
        };
        let (n, m) = (index(n)?, index(m)?);
        if n == 0 || n > N_MAX || m > n {
            return Err(format!("line {line:?}: no term of degree {n}, order {m}"));
        }
        if seen[n][m] {
            return Err(format!("line {line:?}: degree {n}, order {m} again"));
        }
        seen[n][m] = true;
        model.g[n][m] = number(g)?;
        model.h[n][m] = number(h)?;
        model.g_dot[n][m] = number(g_dot)?;
        model.h_dot[n][m] = number(h_dot)?;
    }
    if !ended {
        return Err("no end line (of 9s)".into());
    }
    for (n, row) in seen.iter().enumerate().skip(1) {
        if let Some(m) = row[..=n].iter().position(|s| !s) {
            return Err(format!("no term of degree {n}, order {m}"));
        }
    }
    Ok(model)
}

/// The embedded model, parsed once.
fn model() -> Result<&'static Model, GeomagError> {
    static MODEL: OnceLock<Result<Model, String>> = OnceLock::new();
    MODEL
        .get_or_init(|| parse(COF))
        .as_ref()
        .map_err(|reason| GeomagError::Coefficients {
            reason: reason.clone(),
        })
}

/// The WMM2025 main field at geodetic latitude `lat_deg` and longitude `lon_deg` (degrees,
/// east positive, any finite value), `height_m` above the WGS84 ellipsoid, on
/// `decimal_year` (see [`decimal_year`]).
pub fn field(
    lat_deg: f64,
    lon_deg: f64,
    height_m: f64,
    decimal_year: f64,
) -> Result<MagneticField, GeomagError> {
    if !(-90.0..=90.0).contains(&lat_deg) {
        return Err(GeomagError::Latitude { value: lat_deg });
    }
    if !lon_deg.is_finite() {
        return Err(GeomagError::Longitude { value: lon_deg });
    }
    if !(MIN_HEIGHT_M..=MAX_HEIGHT_M).contains(&height_m) {
        return Err(GeomagError::Height { value_m: height_m });
    }
    if !(VALID_FROM..=VALID_UNTIL).contains(&decimal_year) {
        return Err(GeomagError::Date {
            value: decimal_year,
        });
    }
    let model = model()?;
    let dt = decimal_year - EPOCH;

    // Geodetic to geocentric spherical coordinates (WGS84).
    let phi = lat_deg.to_radians();
    let (sin_phi, cos_phi) = phi.sin_cos();
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let rc = WGS84_A_M / (1.0 - e2 * sin_phi * sin_phi).sqrt();
    let p = (rc + height_m) * cos_phi;
    let z = (rc * (1.0 - e2) + height_m) * sin_phi;
    let r = p.hypot(z);
    let phi_c = z.atan2(p);
    // x = cos θ and s = sin θ of the geocentric colatitude θ.
    let x = phi_c.sin();
    let s = phi_c.cos().max(POLE_GUARD);

    // Schmidt semi-normalised P_n^m(cos θ) and their derivatives with respect to θ.
    let mut pnm = [[0.0; N_MAX + 1]; N_MAX + 1];
    let mut dpnm = [[0.0; N_MAX + 1]; N_MAX + 1];
    pnm[0][0] = 1.0;
    for n in 1..=N_MAX {
        let nf = n as f64;
        for m in 0..=n {
            let mf = m as f64;
            if m == n {
                let k = if n == 1 {
                    1.0
                } else {
                    ((2.0 * nf - 1.0) / (2.0 * nf)).sqrt()
                };
                pnm[n][n] = k * s * pnm[n - 1][n - 1];
                dpnm[n][n] = k * (s * dpnm[n - 1][n - 1] + x * pnm[n - 1][n - 1]);
            } else {
                let a = 2.0 * nf - 1.0;
                let b = ((nf - 1.0).powi(2) - mf * mf).max(0.0).sqrt();
                let c = (nf * nf - mf * mf).sqrt();
                let (p2, dp2) = if n >= 2 {
                    (pnm[n - 2][m], dpnm[n - 2][m])
                } else {
                    (0.0, 0.0)
                };
                pnm[n][m] = (a * x * pnm[n - 1][m] - b * p2) / c;
                dpnm[n][m] = (a * (x * dpnm[n - 1][m] - s * pnm[n - 1][m]) - b * dp2) / c;
            }
        }
    }

    // The field in the geocentric frame: X' north, Y' east, Z' down.
    let lambda = lon_deg.to_radians();
    let (mut xp, mut yp, mut zp) = (0.0, 0.0, 0.0);
    let ratio = REFERENCE_RADIUS_M / r;
    let mut radial = ratio * ratio; // (a/r)^(n+2), from n = 0
    for n in 1..=N_MAX {
        radial *= ratio;
        let nf = n as f64;
        for m in 0..=n {
            let g = model.g[n][m] + dt * model.g_dot[n][m];
            let h = model.h[n][m] + dt * model.h_dot[n][m];
            let (sin_ml, cos_ml) = (m as f64 * lambda).sin_cos();
            let cos_term = g * cos_ml + h * sin_ml;
            xp += radial * cos_term * dpnm[n][m];
            yp += radial * m as f64 * (g * sin_ml - h * cos_ml) * pnm[n][m];
            zp -= radial * (nf + 1.0) * cos_term * pnm[n][m];
        }
    }
    yp /= s;

    // Rotated to the geodetic frame.
    let (sin_psi, cos_psi) = (phi_c - phi).sin_cos();
    Ok(MagneticField {
        north_nt: xp * cos_psi - zp * sin_psi,
        east_nt: yp,
        down_nt: xp * sin_psi + zp * cos_psi,
    })
}

/// The declination (degrees, east positive) at a position and date: [`field`]'s
/// [`MagneticField::declination_deg`].
pub fn declination_deg(
    lat_deg: f64,
    lon_deg: f64,
    height_m: f64,
    decimal_year: f64,
) -> Result<f64, GeomagError> {
    field(lat_deg, lon_deg, height_m, decimal_year).map(|f| f.declination_deg())
}

/// A calendar date (UTC, Gregorian) as the decimal year the WMM takes: the year plus the
/// days before `day` in it over the days of the year (1 January is `year.0`; 2 July 2028,
/// day 184 of 366, is 2028.5). None for an invalid date (month not 1..=12, day not in the
/// month).
pub fn decimal_year(year: i32, month: u32, day: u32) -> Option<f64> {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    let index = usize::try_from(month.checked_sub(1)?).ok()?;
    let in_month = DAYS.get(index)? + u32::from(leap && month == 2);
    if day == 0 || day > in_month {
        return None;
    }
    let before = DAYS[..index].iter().sum::<u32>() + u32::from(leap && month > 2);
    let in_year = if leap { 366.0 } else { 365.0 };
    Some(f64::from(year) + f64::from(before + day - 1) / in_year)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NOAA's `WMM2025_TEST_VALUES.txt` (all its rows): date, height km, latitude, longitude;
    /// X, Y, Z, H, F (nT, rounded to 0.1), I, D (deg, rounded to 0.01); Ẋ, Ẏ, Ż, Ḣ, Ḟ
    /// (nT/yr, to 0.1), İ, Ḋ (deg/yr, to 0.01). The grid variation column is left out.
    const TEST_VALUES: [[f64; 18]; 12] = [
        [
            2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5, 6523.2, 55178.5, 83.21, 1.28, -8.3,
            59.5, 31.1, -7.0, 30.1, 0.01, 0.52,
        ],
        [
            2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2, 39677.9, 41064.3, -14.93, -0.16,
            9.5, -23.1, 79.4, 9.6, -11.2, 0.11, -0.03,
        ],
        [
            2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5, 16898.1, 54698.2, -72.00, 68.78,
            33.3, -8.6, 95.5, 4.0, -89.6, 0.03, -0.12,
        ],
        [
            2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8, 6216.7, 52964.9, 83.26, 0.85, -7.7,
            56.5, 28.7, -6.9, 27.6, 0.01, 0.52,
        ],
        [
            2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1, 37688.7, 39032.1, -15.08, -0.15,
            9.2, -21.0, 72.9, 9.2, -10.0, 0.11, -0.03,
        ],
        [
            2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7, 15917.1, 52035.0, -72.19,
            68.21, 30.6, -8.0, 89.2, 3.9, -83.8, 0.03, -0.11,
        ],
        [
            2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4, 6507.5, 55253.9, 83.24, 2.59, -8.3,
            59.5, 31.1, -5.6, 30.3, 0.01, 0.53,
        ],
        [
            2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8, 39702.0, 41036.9, -14.65, -0.24,
            9.5, -23.1, 79.4, 9.6, -10.7, 0.11, -0.03,
        ],
        [
            2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7, 16908.3, 54474.2, -71.92, 68.49,
            33.3, -8.6, 95.5, 4.2, -89.5, 0.04, -0.12,
        ],
        [
            2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5, 6201.1, 53034.3, 83.29, 2.16, -7.7,
            56.5, 28.7, -5.6, 27.8, 0.01, 0.52,
        ],
        [
            2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8, 37711.8, 39007.4, -14.81, -0.23,
            9.2, -21.0, 72.9, 9.3, -9.7, 0.11, -0.03,
        ],
        [
            2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7, 15927.0, 51825.7, -72.10,
            67.93, 30.6, -8.0, 89.2, 4.0, -83.7, 0.03, -0.11,
        ],
    ];

    /// Half the rounding step of the published values, and a hair for their own rounding.
    const NT_TOL: f64 = 0.05 + 1e-6;
    const DEG_TOL: f64 = 0.005 + 1e-6;

    fn near(what: &str, row: usize, got: f64, want: f64, tol: f64) {
        assert!(
            (got - want).abs() <= tol,
            "row {row} {what}: {got} vs {want} (tolerance {tol})"
        );
    }

    #[test]
    fn the_embedded_coefficients_parse() {
        let m = parse(COF).unwrap();
        assert_eq!(m.g[1][0], -29351.8);
        assert_eq!(m.g_dot[1][0], 12.0);
        assert_eq!(m.h[1][1], 4545.4);
        assert_eq!(m.h_dot[12][12], -0.1);
        assert!(model().is_ok());
    }

    #[test]
    fn a_damaged_coefficient_file_is_refused() {
        let header_2020 = COF.replacen("2025.0", "2020.0", 1);
        assert!(parse(&header_2020).unwrap_err().contains("header"));
        let no_end: String = COF.lines().take(91).map(|l| format!("{l}\n")).collect();
        assert!(parse(&no_end).unwrap_err().contains("end line"));
        let missing: String = COF
            .lines()
            .filter(|l| !l.starts_with(" 12  5 "))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(
            parse(&missing).unwrap_err(),
            "no term of degree 12, order 5"
        );
        let garbled = COF.replacen("-29351.8", "-29351.8x", 1);
        assert!(parse(&garbled).unwrap_err().contains("not a number"));
        assert!(parse("").is_err());
    }

    #[test]
    fn matches_all_of_noaas_test_values() {
        for (row, v) in TEST_VALUES.iter().enumerate() {
            let [year, h_km, lat, lon, x, y, z, h, f, i, d, ..] = *v;
            let b = field(lat, lon, h_km * 1000.0, year).unwrap();
            near("X", row, b.north_nt, x, NT_TOL);
            near("Y", row, b.east_nt, y, NT_TOL);
            near("Z", row, b.down_nt, z, NT_TOL);
            near("H", row, b.horizontal_nt(), h, NT_TOL);
            near("F", row, b.total_nt(), f, NT_TOL);
            near("I", row, b.inclination_deg(), i, DEG_TOL);
            near("D", row, b.declination_deg(), d, DEG_TOL);
            let dd = declination_deg(lat, lon, h_km * 1000.0, year).unwrap();
            assert_eq!(dd, b.declination_deg());
        }
    }

    #[test]
    fn the_secular_variation_matches_noaas_test_values() {
        // The components are linear in time, so a year's difference is their rate exactly.
        for (row, v) in TEST_VALUES.iter().enumerate() {
            let [
                year,
                h_km,
                lat,
                lon,
                ..,
                x_dot,
                y_dot,
                z_dot,
                h_dot,
                f_dot,
                i_dot,
                d_dot,
            ] = *v;
            let b = field(lat, lon, h_km * 1000.0, year).unwrap();
            let b1 = field(lat, lon, h_km * 1000.0, year + 1.0).unwrap();
            let (xd, yd, zd) = (
                b1.north_nt - b.north_nt,
                b1.east_nt - b.east_nt,
                b1.down_nt - b.down_nt,
            );
            let (x, y, z) = (b.north_nt, b.east_nt, b.down_nt);
            let (h, f) = (b.horizontal_nt(), b.total_nt());
            let hd = (x * xd + y * yd) / h;
            let fd = (x * xd + y * yd + z * zd) / f;
            let id = ((h * zd - z * hd) / (f * f)).to_degrees();
            let dd = ((x * yd - y * xd) / (h * h)).to_degrees();
            near("Xdot", row, xd, x_dot, NT_TOL);
            near("Ydot", row, yd, y_dot, NT_TOL);
            near("Zdot", row, zd, z_dot, NT_TOL);
            near("Hdot", row, hd, h_dot, NT_TOL);
            near("Fdot", row, fd, f_dot, NT_TOL);
            near("Idot", row, id, i_dot, DEG_TOL);
            near("Ddot", row, dd, d_dot, DEG_TOL);
        }
    }

    #[test]
    fn the_derived_quantities_follow_the_components() {
        let b = MagneticField {
            north_nt: 3.0,
            east_nt: -4.0,
            down_nt: 12.0,
        };
        assert_eq!(b.horizontal_nt(), 5.0);
        assert_eq!(b.total_nt(), 13.0);
        assert!((b.declination_deg() - (-53.130_102_354)).abs() < 1e-6);
        assert!((b.inclination_deg() - 67.380_135_052).abs() < 1e-6);
    }

    #[test]
    fn the_poles_give_a_finite_field_continuous_along_the_meridian() {
        for lat in [90.0, -90.0] {
            for lon in [0.0, 45.0, -120.0] {
                let pole = field(lat, lon, 0.0, 2026.0).unwrap();
                let near_pole = field(lat * (1.0 - 1e-9), lon, 0.0, 2026.0).unwrap();
                for (a, b) in [
                    (pole.north_nt, near_pole.north_nt),
                    (pole.east_nt, near_pole.east_nt),
                    (pole.down_nt, near_pole.down_nt),
                ] {
                    assert!(a.is_finite());
                    assert!((a - b).abs() < 0.01, "{lat} {lon}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn the_longitude_wraps() {
        let a = field(-80.0, 240.0, 0.0, 2025.0).unwrap();
        let b = field(-80.0, -120.0, 0.0, 2025.0).unwrap();
        assert!((a.north_nt - b.north_nt).abs() < 1e-6);
        assert!((a.east_nt - b.east_nt).abs() < 1e-6);
        assert!((a.down_nt - b.down_nt).abs() < 1e-6);
    }

    #[test]
    fn inputs_out_of_range_are_refused() {
        use GeomagError::*;
        let at = |lat, lon, h, t| field(lat, lon, h, t).unwrap_err();
        assert_eq!(at(90.5, 0.0, 0.0, 2026.0), Latitude { value: 90.5 });
        assert_eq!(at(-91.0, 0.0, 0.0, 2026.0), Latitude { value: -91.0 });
        assert!(matches!(at(f64::NAN, 0.0, 0.0, 2026.0), Latitude { value } if value.is_nan()));
        assert_eq!(
            at(0.0, f64::INFINITY, 0.0, 2026.0),
            Longitude {
                value: f64::INFINITY
            }
        );
        assert!(matches!(at(0.0, f64::NAN, 0.0, 2026.0), Longitude { .. }));
        assert_eq!(at(0.0, 0.0, -1500.0, 2026.0), Height { value_m: -1500.0 });
        assert_eq!(at(0.0, 0.0, 900e3, 2026.0), Height { value_m: 900e3 });
        assert!(matches!(at(0.0, 0.0, f64::NAN, 2026.0), Height { .. }));
        assert_eq!(at(0.0, 0.0, 0.0, 2024.99), Date { value: 2024.99 });
        assert_eq!(at(0.0, 0.0, 0.0, 2030.01), Date { value: 2030.01 });
        assert!(matches!(at(0.0, 0.0, 0.0, f64::NAN), Date { .. }));
        assert!(matches!(
            declination_deg(0.0, 0.0, 0.0, 2031.0),
            Err(Date { .. })
        ));
        // The ends of the ranges are in.
        assert!(field(-90.0, 0.0, -1000.0, 2025.0).is_ok());
        assert!(field(90.0, 0.0, 850e3, 2030.0).is_ok());
        let message = at(0.0, 0.0, 0.0, 2031.5).to_string();
        assert!(
            message.contains("2031.5") && message.contains("2025.0..=2030.0"),
            "{message}"
        );
        let message = at(0.0, 0.0, 1e6, 2026.0).to_string();
        assert!(
            message.contains("1000000") && message.contains("850000"),
            "{message}"
        );
    }

    #[test]
    fn decimal_years_count_days() {
        assert_eq!(decimal_year(2025, 1, 1), Some(2025.0));
        assert_eq!(decimal_year(2025, 12, 31), Some(2025.0 + 364.0 / 365.0));
        assert_eq!(decimal_year(2028, 7, 2), Some(2028.5));
        assert_eq!(decimal_year(2027, 3, 1), Some(2027.0 + 59.0 / 365.0));
        assert_eq!(decimal_year(2028, 3, 1), Some(2028.0 + 60.0 / 366.0));
        assert_eq!(decimal_year(2028, 2, 29), Some(2028.0 + 59.0 / 366.0));
        assert_eq!(decimal_year(2000, 2, 29), Some(2000.0 + 59.0 / 366.0));
        for (y, m, d) in [
            (2025, 2, 29),
            (1900, 2, 29),
            (2025, 4, 31),
            (2025, 0, 1),
            (2025, 13, 1),
            (2025, 1, 0),
            (2025, 1, 32),
        ] {
            assert_eq!(decimal_year(y, m, d), None, "{y}-{m}-{d}");
        }
    }
}
