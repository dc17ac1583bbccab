//! `attituded export CAPTURE --mcap FILE`: a capture (simulated, or recorded by the daemon)
//! through the replay's framers and estimator, in arrival order, into an MCAP file: the
//! messages the daemon would have published at the given rates (on its schedule,
//! `pipeline::Grid`), the filter's counters, and the raw samples.
//!
//! A capture keeps host monotonic seconds, not UTC, so the file's times are the capture's
//! own seconds (Foxglove shows them as seconds after 1970-01-01); a recording by the daemon
//! with `[record] mcap` carries host UTC instead.

use std::io::{Seek, Write};

use super::log::{ExportError, FilterStatusRecord, McapLog, Written};
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterStatusMsg, GyroBiasMsg, MotionMsg};
use crate::pipeline::{Event, Grid};
use crate::settings::ReplaySettings;
use crate::stream::capture::Capture;

/// Rates of the exported topics (per s of IMU time) and the raw IMU decimation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExportRates {
    /// `/attitude`, `/tf` and `/motion` (the daemon's default is 100 Hz).
    pub attitude_hz: f64,
    /// `/gyro_bias` and `/status/filter`.
    pub bias_hz: f64,
    /// One IMU frame in this many on `/raw/imu`.
    pub raw_imu_every: u64,
}

impl Default for ExportRates {
    fn default() -> Self {
        Self {
            attitude_hz: 100.0,
            bias_hz: 1.0,
            raw_imu_every: 10,
        }
    }
}

/// Writes `capture`, estimated with `settings`, to `w` as MCAP.
pub fn export<W: Write + Seek>(
    capture: &Capture,
    settings: &ReplaySettings,
    rates: ExportRates,
    w: W,
) -> Result<Written, ExportError> {
    let mut log = McapLog::new(w, settings, rates.raw_imu_every)?;
    let mut pipeline = settings.pipeline();
    let (mut att, mut bias) = (Grid::new(rates.attitude_hz), Grid::new(rates.bias_hz));
    // Half a frame: a frame a little early for its multiple of the period is the one due.
    let slack = 0.5 / settings.estimator.imu_rate_hz;
    let mut failed: Option<ExportError> = None;
    for (row, bytes) in capture.chunks() {
        // No UTC in a capture: its own seconds stand for it.
        let unix_s = row.t_s;
        log.chunk(unix_s, row.t_s, row.port, bytes)?;
        let mut due = Vec::new();
        pipeline.push(row.port, bytes, row.t_s, |e| {
            let Event::Frame(est) = e else {
                return;
            };
            let t = est.imu_time_s();
            let Some(e) = est.estimate() else {
                return;
            };
            if att.due(t, slack) {
                if let Some(m) = est.motion() {
                    due.push(Message::Motion(Box::new(MotionMsg::new(
                        e.imu_time_s,
                        m,
                        unix_s,
                    ))));
                }
                due.push(Message::Attitude(AttitudeMsg::new(&e, unix_s)));
            }
            if bias.due(t, slack) {
                due.push(Message::GyroBias(GyroBiasMsg::new(&e, unix_s)));
                let filter = FilterStatusMsg::of(est, est.status());
                let r = FilterStatusRecord {
                    imu_time_s: t,
                    time_unix_s: unix_s,
                    filter: &filter,
                };
                if let Err(err) = log.filter_status(&r) {
                    failed.get_or_insert(err);
                }
            }
        });
        if let Some(e) = failed.take() {
            return Err(e);
        }
        for m in &due {
            log.message(m)?;
        }
    }
    log.finish()
}
