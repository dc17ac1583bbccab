//! Runs as MCAP, the log format Foxglove and PlotJuggler open: `attituded export CAPTURE
//! --mcap FILE` converts a capture, and the daemon's recorder writes one beside each segment
//! with `[record] mcap = true`. Every message is JSON with a JSON Schema (`schemas`):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/attitude` | `attituded.Attitude` | roll, pitch, yaw, rates and their 1σ, status: the `{prefix}/attitude` message |
//! | `/tf` | `foxglove.FrameTransform` | the same attitude as the body (FLU, `base_link`) in ENU (`enu`), for the 3D panel |
//! | `/gyro_bias` | `attituded.GyroBias` | biases and their 1σ |
//! | `/motion` | `attituded.Motion` | heave (positive up), periods, amplitudes |
//! | `/status/filter` | `attituded.FilterStatus` | the filter's counters (`filter` of `{prefix}/status`) |
//! | `/raw/imu` | `attituded.RawImu` | the IMU frames (one in `decimation`, the channel's metadata) |
//! | `/raw/compass` | `attituded.RawHeading` | the headings |
//! | `/raw/gnss` | `attituded.RawGnss` | the GNSS reports |
//!
//! No I/O here but the writer the caller hands over.

pub mod from_capture;
pub mod log;
pub mod raw;
pub mod schemas;

pub use from_capture::{ExportRates, export};
pub use log::{ExportError, McapLog, Written};
