//! Fuzz target: both framers and the estimator, as the daemon's filter thread runs them, once
//! with each filter (the inertial navigator, the default, and the report's EKF) on the same
//! input.
//!
//! The input (see `attituded_fuzz::input`) picks the settings and gives the chunks of both
//! ports with their arrival times. Checked after every chunk: every IMU byte is accounted
//! for (frames × frame length + garbage + held = pushed); each bad frame and each bad compass
//! line reached the callback once; every frame is either used or dropped as a duplicate, and
//! each used one reached the callback once. At every frame: IMU time never goes back; an
//! estimate has every value finite, every σ positive, yaw in [0, 360), |pitch| within the
//! report filter's pitch guard (90° for the navigator, which has none), and is `converged` only with every bias σ within the threshold (times the
//! hysteresis); without one the status is `initializing`; a bias belief handed out is
//! usable; and the filter never had to be restarted for a non-finite or
//! non-positive-definite state (the estimator counts those as defects).

#![no_main]

use attituded::estimator::{Estimator, FilterKind};
use attituded::filter::FilterStatus;
use attituded::filter::status::HYSTERESIS;
use attituded::pipeline::{Event, Pipeline};
use attituded_fuzz::input::{self, Chunk, Port, Settings};
use libfuzzer_sys::fuzz_target;

/// What the callbacks saw.
#[derive(Default)]
struct Seen {
    frames: u64,
    imu_errors: u64,
    compass_errors: u64,
    imu_time_s: f64,
}

fn check_frame(est: &Estimator, seen: &mut Seen) {
    seen.frames += 1;
    let t = est.imu_time_s();
    assert!(
        t.is_finite() && t >= seen.imu_time_s,
        "{t} after {}",
        seen.imu_time_s
    );
    seen.imu_time_s = t;
    let stats = est.stats();
    assert_eq!(stats.numerical_reinitializations, 0, "{stats:?}");
    match est.estimate() {
        Some(e) => {
            let values = [e.imu_time_s, e.roll_deg, e.pitch_deg, e.yaw_deg]
                .into_iter()
                .chain(e.rate_dps)
                .chain(e.std_deg)
                .chain(e.bias_dps)
                .chain(e.bias_std_dps);
            for v in values {
                assert!(v.is_finite(), "{e:?}");
            }
            // A running filter's covariance is positive definite (or it is restarted).
            for s in e.std_deg.iter().chain(&e.bias_std_dps) {
                assert!(*s > 0.0, "{e:?}");
            }
            assert!((0.0..360.0).contains(&e.yaw_deg), "{e:?}");
            let pitch_limit = match est.filter_kind() {
                FilterKind::Report => est.config().max_pitch_deg,
                FilterKind::Ins => 90.0,
            };
            assert!(e.pitch_deg.abs() <= pitch_limit, "{e:?}");
            if e.converged {
                let limit = est.config().converged_bias_std_dps * HYSTERESIS;
                let worst = e.bias_std_dps.iter().copied().fold(0.0, f64::max);
                assert!(worst <= limit * (1.0 + 1e-12), "{e:?}");
            }
        }
        None => assert_eq!(est.status(), FilterStatus::Initializing),
    }
    if let Some(b) = est.bias_belief() {
        assert!(b.is_usable(), "{b:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((settings_byte, chunks)) = input::decode(data) else {
        return;
    };
    let s = input::settings(settings_byte);
    assert_eq!(s.estimator.validate(), Ok(()));
    for filter in [FilterKind::Ins, FilterKind::Report] {
        let mut s = s.clone();
        s.estimator.filter = filter;
        run(s, &chunks);
    }
});

/// The chunks through a pipeline of settings `s`, checked after every chunk and frame.
fn run(s: Settings, chunks: &[Chunk]) {
    let mut p = Pipeline::new(s.format, s.correction, s.estimator);
    if let Some(b) = s.warm {
        p.estimator.warm_start(b);
    }
    let frame_len = s.format.frame_len() as u64;
    let mut seen = Seen::default();
    let mut imu_pushed = 0u64;
    for c in chunks {
        match c.port {
            Port::Imu => {
                imu_pushed += c.bytes.len() as u64;
                p.imu_bytes(&c.bytes, c.t_s, |e| match e {
                    Event::Frame(est) => check_frame(est, &mut seen),
                    Event::ImuError(_) => seen.imu_errors += 1,
                    Event::CompassError(e) => panic!("compass error from IMU bytes: {e}"),
                    Event::GnssError(e) => panic!("GNSS error from IMU bytes: {e}"),
                    Event::HeadingSource { .. }
                    | Event::GnssSource { .. }
                    | Event::Declination { .. } => panic!("a source or declination from IMU bytes"),
                });
            }
            Port::Compass => p.compass_bytes(&c.bytes, c.t_s, |e| match e {
                Event::CompassError(_) => seen.compass_errors += 1,
                Event::Frame(_) | Event::ImuError(_) => panic!("IMU event from compass bytes"),
                Event::GnssError(e) => panic!("GNSS error from compass bytes: {e}"),
                // The first heading's source is chosen.
                Event::HeadingSource { .. } => {}
                Event::GnssSource { .. } | Event::Declination { .. } => {
                    panic!("a GNSS event from compass bytes")
                }
            }),
        }
        let k = *p.imu.stats();
        assert!((p.imu.buffered() as u64) < frame_len);
        assert_eq!(
            k.frames * frame_len + k.garbage_bytes + p.imu.buffered() as u64,
            imu_pushed,
            "{k:?}"
        );
        assert_eq!(k.crc_errors, seen.imu_errors);
        let cs = *p.compass.stats();
        assert_eq!(
            cs.checksum_errors + cs.bad_heading + cs.other_sentences + cs.malformed,
            seen.compass_errors,
            "{cs:?}"
        );
        let es = p.estimator.stats();
        assert_eq!(es.imu_frames + es.duplicate_frames, k.frames, "{es:?}");
        assert_eq!(es.imu_frames, seen.frames);
    }
}
