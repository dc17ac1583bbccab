//! The GNSS reader's tests: every decoder through `decode_line`, the reader over byte streams,
//! and the encoders read back.

use super::report::bad_field;
use super::sentences::{MPS_PER_KMH, MPS_PER_KNOT, nmea_angle};
use super::*;
use crate::protocol::utc::{DAY_S, days_from_civil};
use proptest::prelude::*;

/// `line` (from its `$`) with its checksum and CR LF.
fn finish(line: String) -> String {
    crate::protocol::sentence::encode(line.get(1..).unwrap_or_default())
}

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
    let long = finish(format!("$GPTXT,{}", "x".repeat(SENTENCE_MAX_LEN)));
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
            finish("$GPGGA,123519,4807.038,N,01131.000,E,,0x,0.9,545.4,M,,M,,".into()),
            "GPGGA",
            "satellites",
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
                long_sentences: 0,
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

/// `!<body>*hh`: an encapsulation sentence as an AIS receiver writes it.
fn encapsulated(body: &str) -> String {
    let sum = crate::protocol::sentence::xor_checksum(body.as_bytes());
    format!("!{body}*{sum:02X}")
}

/// Lines seen from real receivers (gpsd's test corpus and Signal K's sample logs), read as
/// gpsd reads them.
#[test]
fn a_dual_antenna_receiver_s_headings_are_read_on_the_gnss_stream() {
    let ths = ok("$GNTHS,244.28,A*11");
    assert_eq!(
        (ths.sentence, ths.heading_deg),
        (GnssSentence::Heading, Some(244.28))
    );
    assert_eq!(ths.source.as_str(), "GNTHS");
    let pashr = ok("$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0*03");
    assert_eq!(
        (pashr.heading_deg, pashr.source.as_str()),
        (Some(10.51), "PASHR")
    );
    // Not valid (THS mode V): a report without a heading, not an error.
    let v = ok(&finish("$GNTHS,244.28,V".into()));
    assert_eq!((v.sentence, v.heading_deg), (GnssSentence::Heading, None));
    assert!(matches!(
        decode(&finish("$GPHDT,361.0,T".into())),
        Err(GnssError::BadField { .. })
    ));
    let att = ok(r#"{"class":"ATT","device":"/dev/ttyUSB1","heading":182.5,"pitch":1.0}"#);
    assert_eq!(
        (att.sentence, att.heading_deg),
        (GnssSentence::Att, Some(182.5))
    );
    assert_eq!(att.source.as_str(), "ttyUSB1");
    assert!(decode(r#"{"class":"ATT","heading":400.0}"#).is_err());
    // Magnetic headings stay other traffic here.
    assert!(matches!(
        decode("$04HDM,186.5,M*2C"),
        Err(GnssError::Unsupported { .. })
    ));
}

#[test]
fn positions_and_variations_are_read_from_valid_fixes_only() {
    let rmc = ok("$GPRMC,000001.00,A,3536.0000,N,13948.0000,E,5.0,90.0,010626,7.1,W,A*1B");
    let [lat, lon] = rmc.lat_lon_deg.unwrap();
    assert!(
        (lat - 35.6).abs() < 1e-12 && (lon - 139.8).abs() < 1e-12,
        "{rmc:?}"
    );
    assert_eq!(rmc.variation_deg, Some(-7.1));
    let gga = ok("$GPGGA,000000.00,3336.5000,S,01824.0000,W,1,08,0.9,10.0,M,40.0,M,,*58");
    let [lat, lon] = gga.lat_lon_deg.unwrap();
    assert!(
        (lat + 33.608_333_333).abs() < 1e-8 && (lon + 18.4).abs() < 1e-12,
        "{gga:?}"
    );
    // No fix: no position, no variation.
    let no_fix = ok("$GPRMC,000001.00,V,3536.0000,N,13948.0000,E,,,010626,7.1,W,N*3F");
    assert_eq!((no_fix.lat_lon_deg, no_fix.variation_deg), (None, None));
    let no_fix = ok("$GPGGA,000000.00,3536.0000,N,13948.0000,E,0,00,99.9,,M,,M,,*60");
    assert_eq!(no_fix.lat_lon_deg, None);
    // The Motorola form's variation has no direction; the position is read.
    let motorola = ok("$GPRMC,212614.879,A,4839.9488,N,00214.8863,E,0.56,344.41,181207,0,A*77");
    assert_eq!(motorola.variation_deg, None);
    assert!(motorola.lat_lon_deg.is_some());
    // Strict where it matters: a negative variation (the sign is the letter), 75 minutes.
    for bad in [
        "$GPRMC,000001.00,A,3536.0000,N,13948.0000,E,5.0,90.0,010626,-7.1,W,A*36",
        "$GPRMC,000001.00,A,3575.0000,N,13948.0000,E,5.0,90.0,010626,,,A*63",
    ] {
        assert!(
            matches!(
                decode(bad),
                Err(GnssError::BadField { .. } | GnssError::Malformed { .. })
            ),
            "{bad}: {:?}",
            decode(bad)
        );
    }
    let tpv = ok(
        r#"{"class":"TPV","mode":3,"lat":35.6,"lon":139.8,"magvar":-7.4,"speed":1.0,"track":10.0}"#,
    );
    assert_eq!(
        (tpv.lat_lon_deg, tpv.variation_deg),
        (Some([35.6, 139.8]), Some(-7.4))
    );
    let tpv = ok(r#"{"class":"TPV","mode":1,"lat":35.6,"lon":139.8}"#);
    assert_eq!(tpv.lat_lon_deg, None);
    assert!(decode(r#"{"class":"TPV","mode":3,"lat":95.0,"lon":139.8}"#).is_err());
}

#[test]
fn real_receiver_lines_are_read_as_gpsd_reads_them() {
    // A Motorola Oncore RMC: the FAA mode letter where the variation's E/W belongs.
    let r = ok("$GPRMC,212614.879,A,4839.9488,N,00214.8863,E,0.56,344.41,181207,0,A*77");
    assert_eq!(r.mode, Some(FixMode::Fix2d));
    assert!(close(r.speed_mps, 0.56 * MPS_PER_KNOT, 1e-9), "{r:?}");
    assert_eq!(r.track_deg, Some(344.41));
    let day = days_from_civil(2007, 12, 18).unwrap();
    assert!(
        close(r.time_unix_s, (day * DAY_S) as f64 + 77_174.879, 1e-6),
        "{r:?}"
    );
    // The same form with a mode of no fix keeps no speed.
    let r = ok(&finish(
        "$GPRMC,212614.879,A,4839.9488,N,00214.8863,E,0.56,344.41,181207,0,N".into(),
    ));
    assert_eq!((r.mode, r.speed_mps), (Some(FixMode::None), None));
    // ZDA with a signed local zone.
    let r = ok("$GPZDA,005947.00,08,07,2010,+00,00*4E");
    let day = days_from_civil(2010, 7, 8).unwrap();
    assert_eq!(r.time_unix_s, Some((day * DAY_S) as f64 + 3587.0));
    let r = ok(&finish("$GPZDA,005947.00,08,07,2010,-05,30".into()));
    assert_eq!(r.time_unix_s, Some((day * DAY_S) as f64 + 3587.0));
    // GGA with an empty quality, and a cold start's empty GGA: no fix.
    let r = ok("$GPGGA,105025.80,5612.9999,N,00306.7096,W,,2,60.000,160.002,M,,M,,*56");
    assert_eq!(
        (r.mode, r.satellites_used, r.hdop),
        (Some(FixMode::None), Some(2), Some(60.0))
    );
    let r = ok("$GPGGA,,,,,,,,,,,,,,*56");
    assert_eq!(
        (r.sentence, r.mode, r.satellites_used, r.hdop),
        (GnssSentence::Gga, Some(FixMode::None), None, None)
    );
    // AIS from a combined GPS/AIS receiver is other traffic, not malformed.
    for line in [
        "!AIVDM,1,1,,A,15RTgt0PAso;90TKcjM8h6g208CQ,0*4A".to_owned(),
        encapsulated("AIVDO,1,1,,,B5NJ;PP005l4ot5Isbl03wsUkP06,0"),
    ] {
        let name = line[1..6].to_owned();
        assert_eq!(
            decode(&line),
            Err(GnssError::Unsupported { name }),
            "{line}"
        );
    }
}

/// Real receivers write proprietary and GSV lines of 103-106 characters, and gpsd SKY reports
/// of up to 12.8 kB (u-blox F9P, X20P): all are read, and a line is still bounded.
#[test]
fn the_line_limits_fit_real_receivers() {
    for len in [103, 106, SENTENCE_MAX_LEN] {
        let body = format!("PSTI,030,{}", "1".repeat(len - 9 - 4));
        let line = finish(format!("${body}"));
        assert_eq!(line.trim_end().len(), len, "{line}");
        assert_eq!(
            decode(&line),
            Err(GnssError::Unsupported {
                name: "PSTI".into()
            })
        );
    }
    // Read, and counted apart when over NMEA's 82 characters (80 and CR LF).
    let lines: Vec<String> = [78, 80, 81, 103]
        .iter()
        .map(|&len| finish(format!("$PSTI,030,{}", "1".repeat(len - 9 - 4))))
        .collect();
    let (got, reader) = read(lines.iter().map(|l| l.as_bytes()));
    assert_eq!(got.len(), 4);
    assert_eq!(
        (reader.stats().other, reader.stats().long_sentences),
        (4, 2)
    );
    let long = finish(format!("$GPGSV,{}", "1".repeat(SENTENCE_MAX_LEN)));
    assert!(matches!(decode(&long), Err(GnssError::TooLong { .. })));
    // gpsd's JSON is not NMEA: no limit of 82.
    assert_eq!(
        read([format!("{GPSD_SKY}\n").as_bytes()])
            .1
            .stats()
            .long_sentences,
        0
    );
    let satellites: Vec<String> = (0..135)
        .map(|i| {
            format!(
                r#"{{"PRN":{i},"el":45.0,"az":120.0,"ss":42.0,"used":{},"gnssid":0,"svid":{i},"health":1,"qual":7}}"#,
                i % 3 == 0
            )
        })
        .collect();
    let sky = format!(
        r#"{{"class":"SKY","device":"/dev/ttyACM0","hdop":0.6,"satellites":[{}]}}"#,
        satellites.join(",")
    );
    assert!(sky.len() > 12_000, "{}", sky.len());
    let (got, reader) = read([format!("{sky}\r\n").as_bytes()]);
    assert_eq!(got.len(), 1);
    let r = got[0].as_ref().unwrap();
    assert_eq!((r.satellites_used, r.hdop), (Some(45), Some(0.6)));
    assert_eq!(reader.stats().reports, 1);
    let huge = format!(
        "{{\"class\":\"SKY\",\"x\":\"{}\"}}\n",
        "y".repeat(LINE_MAX_LEN)
    );
    let (got, _) = read([huge.as_bytes()]);
    assert!(
        matches!(got[..], [Err(GnssError::TooLong { .. })]),
        "{got:?}"
    );
}
