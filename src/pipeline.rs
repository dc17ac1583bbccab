//! Bytes in, estimates out: the two framers feeding the estimator, exactly as the daemon's
//! filter thread and the offline replay both run them. No I/O: each call carries the bytes
//! and their host arrival time, and a callback hears about every frame and every bad input.

use crate::estimator::{Estimator, EstimatorConfig};
use crate::protocol::compass::{CompassCorrection, CompassError, CompassReader};
use crate::protocol::kvh::{FrameError, ImuFormat, ImuFrame, KvhFramer};

/// A read holding more than this much IMU time of frames was a backlog behind a reader stall
/// (USB-serial adapters batch up to 16 ms; a stall leaves a full buffer): its host time is not
/// used to detect sensor outages, s.
pub const BACKLOG_S: f64 = 0.05;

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
    /// Frames of the chunk being processed (reused buffer).
    frames: Vec<Result<ImuFrame, FrameError>>,
}

impl Pipeline {
    pub fn new(format: ImuFormat, correction: CompassCorrection, cfg: EstimatorConfig) -> Self {
        Self {
            kvh: KvhFramer::new(format),
            compass: CompassReader::new(correction),
            estimator: Estimator::new(cfg),
            frames: Vec::new(),
        }
    }

    /// IMU port bytes that arrived at `arrival_s` (host monotonic seconds).
    ///
    /// A read that returns several frames was a backlog: a frame followed by m more frames in
    /// the same read was received at least m / rate before the read returned (the unit makes
    /// frames no faster than its rate). Each frame is stamped so, and a read of more than
    /// `BACKLOG_S` of frames is not trusted for outage detection, which keeps a reader stall
    /// from looking like an outage to the sequence-counter clock.
    pub fn imu_bytes(&mut self, bytes: &[u8], arrival_s: f64, mut on: impl FnMut(Event<'_>)) {
        let frames = &mut self.frames;
        frames.clear();
        self.kvh.push(bytes, |r| frames.push(r));
        let period = 1.0 / self.estimator.config().imu_rate_hz;
        let mut after = self.frames.iter().filter(|r| r.is_ok()).count();
        let trust = after as f64 * period <= BACKLOG_S;
        for r in self.frames.drain(..) {
            match r {
                Ok(frame) => {
                    after -= 1;
                    let stamp = arrival_s - after as f64 * period;
                    if self
                        .estimator
                        .on_imu_stamped(&frame, stamp, trust)
                        .is_some()
                    {
                        on(Event::Frame(&self.estimator));
                    }
                }
                Err(e) => on(Event::ImuError(e)),
            }
        }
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
