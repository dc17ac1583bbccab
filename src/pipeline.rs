//! Bytes in, estimates out: the two framers feeding the estimator, exactly as the daemon's
//! filter thread and the offline replay both run them. No I/O: each call carries the bytes
//! and their host arrival time, and a callback hears about every frame and every bad input.

use crate::estimator::{Estimator, EstimatorConfig};
use crate::protocol::compass::{CompassCorrection, CompassError, CompassReader};
use crate::protocol::kvh::{FrameError, ImuFormat, KvhFramer};

/// What a push produced, one at a time.
pub enum Event<'a> {
    /// An IMU frame went through the estimator (which the callback may read).
    Frame(&'a Estimator),
    ImuError(FrameError),
    CompassError(CompassError),
}

/// The framers and the estimator.
pub struct Pipeline {
    pub kvh: KvhFramer,
    pub compass: CompassReader,
    pub estimator: Estimator,
}

impl Pipeline {
    pub fn new(format: ImuFormat, correction: CompassCorrection, cfg: EstimatorConfig) -> Self {
        Self {
            kvh: KvhFramer::new(format),
            compass: CompassReader::new(correction),
            estimator: Estimator::new(cfg),
        }
    }

    /// IMU port bytes that arrived at `arrival_s` (host monotonic seconds).
    pub fn imu_bytes(&mut self, bytes: &[u8], arrival_s: f64, mut on: impl FnMut(Event<'_>)) {
        let est = &mut self.estimator;
        self.kvh.push(bytes, |r| match r {
            Ok(frame) => {
                if est.on_imu(&frame, arrival_s).is_some() {
                    on(Event::Frame(est));
                }
            }
            Err(e) => on(Event::ImuError(e)),
        });
    }

    /// Compass port bytes; each heading is tied to the IMU time at which it arrived.
    pub fn compass_bytes(&mut self, bytes: &[u8], mut on: impl FnMut(Event<'_>)) {
        let est = &mut self.estimator;
        self.compass.push(bytes, |r| match r {
            Ok(h) => est.on_heading(h.true_deg),
            Err(e) => on(Event::CompassError(e)),
        });
    }
}
