//! UTC dates and times as NMEA and gpsd write them: civil dates to days since 1970-01-01 and
//! back, NMEA `hhmmss.ss` and `ddmmyy`, and gpsd's ISO 8601. Pure arithmetic, no clock and
//! no `chrono`; leap seconds are not counted, as in Unix time.

/// Seconds in a UTC day (leap seconds are not counted, as in Unix time).
pub const DAY_S: i64 = 86_400;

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
pub fn days_from_civil(year: i64, month: u32, day: u32) -> Option<i64> {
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
pub fn civil_from_days(days: i64) -> (i64, u32, u32) {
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
pub fn nmea_time(field: &str) -> Result<Option<f64>, String> {
    if field.is_empty() {
        return Ok(None);
    }
    let (Some(hh), Some(mm), Some(ss)) = (field.get(..2), field.get(2..4), field.get(4..)) else {
        return Err(format!("{field:?} is not hhmmss.ss"));
    };
    seconds_of_day(hh, mm, ss).map(Some)
}

/// RMC `ddmmyy` as days since 1970-01-01; the two-digit year is 2000-2099. Empty is `None`.
pub fn rmc_date(field: &str) -> Result<Option<i64>, String> {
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
pub fn iso8601_unix_s(text: &str) -> Result<f64, String> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// 2026-12-17T07:00:00Z.
    const T0: f64 = 1_797_490_800.0;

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
}
