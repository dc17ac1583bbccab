//! The raw sensor samples of a run: each port's bytes decoded again, by framers of its own (the
//! estimator's are not touched), into the records of the `/raw/*` topics.

use serde::Serialize;

use crate::protocol::compass::{CompassReader, HeadingKind};
use crate::protocol::gnss::{GnssReader, GnssReport, GnssSentence};
use crate::protocol::kvh::KvhFramer;
use crate::protocol::{ImuFramer, ImuSample};
use crate::settings::ReplaySettings;
use crate::stream::Port;

/// One IMU frame (`/raw/imu`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RawImu {
    pub arrival_s: f64,
    pub counter: u32,
    pub gyro_dps: [f64; 3],
    pub accel_g: [f64; 3],
    pub gyro_valid: [bool; 3],
    pub accel_valid: [bool; 3],
    pub temperature_c: f64,
}

/// One heading (`/raw/compass`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RawHeading {
    pub arrival_s: f64,
    pub true_heading_deg: f64,
    pub sentence: &'static str,
}

/// One GNSS report (`/raw/gnss`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RawGnss {
    pub arrival_s: f64,
    pub sentence: &'static str,
    pub mode: Option<&'static str>,
    pub fix_time_unix_s: Option<f64>,
    pub speed_mps: Option<f64>,
    pub track_deg: Option<f64>,
    pub climb_mps: Option<f64>,
    pub speed_err_mps: Option<f64>,
    pub satellites_used: Option<u32>,
    pub hdop: Option<f64>,
}

/// A decoded sample of any port.
#[derive(Clone, Debug, PartialEq)]
pub enum RawSample {
    Imu(RawImu),
    Heading(RawHeading),
    Gnss(RawGnss),
}

/// Bytes that did not decode, per port (the framers' own counters say why).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RawErrors {
    pub imu: u64,
    pub compass: u64,
    pub gnss: u64,
}

/// The three framers, set up as the run's settings say (IMU format, gyro units, compass
/// corrections).
pub struct RawDecoder {
    imu: KvhFramer,
    compass: CompassReader,
    gnss: GnssReader,
    /// deg/s per gyro field.
    gyro_dps_per_unit: f64,
    /// Only every `imu_every`-th IMU frame becomes a sample.
    imu_every: u64,
    imu_frames: u64,
    pub errors: RawErrors,
}

impl RawDecoder {
    /// Keeps one IMU frame in `imu_every` (at least 1).
    pub fn new(settings: &ReplaySettings, imu_every: u64) -> Self {
        Self {
            imu: KvhFramer::new(settings.imu_format),
            compass: CompassReader::new(settings.compass_correction()),
            gnss: GnssReader::new(),
            gyro_dps_per_unit: settings.estimator.gyro_scale().to_degrees(),
            imu_every: imu_every.max(1),
            imu_frames: 0,
            errors: RawErrors::default(),
        }
    }

    /// The samples in `bytes` of `port`, which arrived at `arrival_s`.
    pub fn push(
        &mut self,
        port: Port,
        bytes: &[u8],
        arrival_s: f64,
        mut out: impl FnMut(RawSample),
    ) {
        match port {
            Port::Imu => {
                let (every, scale) = (self.imu_every, self.gyro_dps_per_unit);
                let (frames, errors) = (&mut self.imu_frames, &mut self.errors.imu);
                ImuFramer::push(&mut self.imu, bytes, |r| match r {
                    Ok(s) => {
                        if *frames % every == 0 {
                            out(RawSample::Imu(imu(&s, arrival_s, scale)));
                        }
                        *frames += 1;
                    }
                    Err(_) => *errors += 1,
                });
            }
            Port::Compass => {
                let errors = &mut self.errors.compass;
                self.compass.push(bytes, |r| match r {
                    Ok(h) => out(RawSample::Heading(RawHeading {
                        arrival_s,
                        true_heading_deg: h.true_deg,
                        sentence: heading_word(h.kind),
                    })),
                    Err(_) => *errors += 1,
                });
            }
            Port::Gnss => {
                let errors = &mut self.errors.gnss;
                self.gnss.push(bytes, |r| match r {
                    Ok(g) => out(RawSample::Gnss(gnss(&g, arrival_s))),
                    Err(_) => *errors += 1,
                });
            }
        }
    }
}

fn imu(s: &ImuSample, arrival_s: f64, scale: f64) -> RawImu {
    RawImu {
        arrival_s,
        counter: s.counter.value,
        gyro_dps: s.gyro.map(|g| f64::from(g) * scale),
        accel_g: s.accel_g.map(f64::from),
        gyro_valid: s.gyro_valid,
        accel_valid: s.accel_valid,
        temperature_c: f64::from(s.temperature_c),
    }
}

fn heading_word(k: HeadingKind) -> &'static str {
    match k {
        HeadingKind::Hdg => "HDG",
        HeadingKind::Hdm => "HDM",
        HeadingKind::Hdt => "HDT",
        HeadingKind::Ths => "THS",
        HeadingKind::Pashr => "PASHR",
    }
}

fn gnss(g: &GnssReport, arrival_s: f64) -> RawGnss {
    RawGnss {
        arrival_s,
        sentence: match g.sentence {
            GnssSentence::Rmc => "RMC",
            GnssSentence::Vtg => "VTG",
            GnssSentence::Gga => "GGA",
            GnssSentence::Zda => "ZDA",
            GnssSentence::Tpv => "TPV",
            GnssSentence::Sky => "SKY",
            GnssSentence::Heading => "heading",
            GnssSentence::Att => "ATT",
        },
        mode: g.mode.map(|m| m.as_str()),
        fix_time_unix_s: g.time_unix_s,
        speed_mps: g.speed_mps,
        track_deg: g.track_deg,
        climb_mps: g.climb_mps,
        speed_err_mps: g.speed_err_mps,
        satellites_used: g.satellites_used,
        hdop: g.hdop,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::schemas::Topic;

    fn keys<T: Serialize>(v: &T) -> Vec<String> {
        let mut k: Vec<String> = serde_json::to_value(v)
            .unwrap()
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        k.sort();
        k
    }

    fn sorted(t: Topic) -> Vec<String> {
        let mut k: Vec<String> = t.fields().iter().map(|s| s.to_string()).collect();
        k.sort();
        k
    }

    #[test]
    fn each_record_has_the_fields_its_schema_lists() {
        let s = ReplaySettings::default();
        let mut d = RawDecoder::new(&s, 1);
        let mut got = Vec::new();
        d.push(Port::Compass, b"$HCHDT,123.4,T*2D\r\n", 1.5, |r| {
            got.push(r)
        });
        d.push(
            Port::Gnss,
            b"$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,A*25\r\n",
            2.0,
            |r| got.push(r),
        );
        let [RawSample::Heading(h), RawSample::Gnss(g)] = &got[..] else {
            panic!("{got:?} (errors {:?})", d.errors);
        };
        assert!((h.true_heading_deg - 123.4).abs() < 1e-4, "{h:?}");
        assert_eq!((h.sentence, h.arrival_s), ("HDT", 1.5));
        assert_eq!(g.sentence, "VTG");
        assert!(
            (g.speed_mps.unwrap() - 5.5 * 1852.0 / 3600.0).abs() < 0.01,
            "{g:?}"
        );
        assert_eq!(keys(h), sorted(Topic::RawHeading));
        assert_eq!(keys(g), sorted(Topic::RawGnss));
        let i = RawImu {
            arrival_s: 0.0,
            counter: 0,
            gyro_dps: [0.0; 3],
            accel_g: [0.0; 3],
            gyro_valid: [true; 3],
            accel_valid: [true; 3],
            temperature_c: 20.0,
        };
        assert_eq!(keys(&i), sorted(Topic::RawImu));
    }
}
