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

/// Headings held for their IMU frame at most (a silent IMU must not grow the queue).
pub const MAX_PENDING_HEADINGS: usize = 16;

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
    /// Headings waiting for the IMU frame they arrived after: (host arrival s, true heading deg).
    pending_headings: std::collections::VecDeque<(f64, f64)>,
    /// Host stamp of the latest IMU frame processed.
    last_imu_stamp_s: f64,
}

impl Pipeline {
    pub fn new(format: ImuFormat, correction: CompassCorrection, cfg: EstimatorConfig) -> Self {
        Self {
            kvh: KvhFramer::new(format),
            compass: CompassReader::new(correction),
            estimator: Estimator::new(cfg),
            frames: Vec::new(),
            pending_headings: std::collections::VecDeque::new(),
            last_imu_stamp_s: f64::NEG_INFINITY,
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
                    // Headings that arrived before this frame belong to the frame before it.
                    while let Some(&(h_arrival, heading)) = self.pending_headings.front() {
                        if h_arrival >= stamp {
                            break;
                        }
                        self.pending_headings.pop_front();
                        self.estimator.on_heading(heading);
                    }
                    self.last_imu_stamp_s = stamp;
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

    /// Compass port bytes that arrived at `arrival_s` (host monotonic seconds). Each heading is
    /// tied to the IMU time at which it arrived (SPEC §5): it is applied just after the last IMU
    /// frame stamped before it, so an IMU read that is still queued behind the compass line does
    /// not move it, whatever the interleaving of the two ports' reads.
    pub fn compass_bytes(&mut self, bytes: &[u8], arrival_s: f64, mut on: impl FnMut(Event<'_>)) {
        let (est, pending, last) = (
            &mut self.estimator,
            &mut self.pending_headings,
            self.last_imu_stamp_s,
        );
        self.compass.push(bytes, |r| match r {
            // The IMU is already past this line's arrival: this is its frame.
            Ok(h) if arrival_s < last && pending.is_empty() => est.on_heading(h.true_deg),
            Ok(h) => {
                if pending.len() >= MAX_PENDING_HEADINGS {
                    if let Some((_, old)) = pending.pop_front() {
                        est.on_heading(old);
                    }
                }
                pending.push_back((arrival_s, h.true_deg));
            }
            Err(e) => on(Event::CompassError(e)),
        });
    }
}
