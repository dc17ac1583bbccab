//! One MCAP file being written: a channel per topic (`schemas`), JSON messages, each logged
//! and published at its own `time_unix_s` (host UTC when its bytes were read). Writes only to
//! the `Write + Seek` it is given.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use serde::Serialize;

use super::raw::{RawDecoder, RawErrors, RawSample};
use super::schemas::Topic;
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterStatusMsg};
use crate::settings::ReplaySettings;
use crate::stream::Port;

/// The frame the body is drawn in, and the body's own (`/tf`), as ROS names them.
pub const WORLD_FRAME: &str = "enu";
pub const BODY_FRAME: &str = "base_link";

/// Why the file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// `/status/filter`: the filter part of the status with its times.
#[derive(Clone, Debug, Serialize)]
pub struct FilterStatusRecord<'a> {
    pub imu_time_s: f64,
    pub time_unix_s: f64,
    #[serde(flatten)]
    pub filter: &'a FilterStatusMsg,
}

/// What was written: messages per topic name, and the raw bytes that did not decode.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Written {
    pub messages: BTreeMap<&'static str, u64>,
    pub raw_errors: RawErrors,
    /// Bytes of the messages' payloads.
    pub payload_bytes: u64,
}

impl Written {
    /// Messages on every topic.
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// An MCAP file being written.
pub struct McapLog<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: BTreeMap<Topic, u16>,
    sequence: u32,
    raw: RawDecoder,
    written: Written,
}

/// Nanoseconds since 1970 of `unix_s` (0 before 1970 or when not finite).
fn nanos(unix_s: f64) -> u64 {
    if unix_s.is_finite() && unix_s > 0.0 {
        // Whole seconds apart: a product of the whole would round to 256 ns today.
        let secs = unix_s.floor();
        (secs as u64).saturating_mul(1_000_000_000) + ((unix_s - secs) * 1e9).round() as u64
    } else {
        0
    }
}

impl<W: Write + Seek> McapLog<W> {
    /// A file on `w` with every topic's channel; raw IMU frames kept one in `raw_imu_every`.
    pub fn new(w: W, settings: &ReplaySettings, raw_imu_every: u64) -> Result<Self, ExportError> {
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("attituded ", env!("CARGO_PKG_VERSION")));
        let mut writer = opts.create(w)?;
        let mut channels = BTreeMap::new();
        for t in Topic::ALL {
            let schema = writer.add_schema(t.schema_name(), "jsonschema", t.schema().as_bytes())?;
            let mut meta = BTreeMap::new();
            if t == Topic::RawImu {
                meta.insert("decimation".to_string(), raw_imu_every.max(1).to_string());
            }
            let id = writer.add_channel(schema, t.name(), "json", &meta)?;
            channels.insert(t, id);
        }
        Ok(Self {
            writer,
            channels,
            sequence: 0,
            raw: RawDecoder::new(settings, raw_imu_every),
            written: Written::default(),
        })
    }

    fn put<T: Serialize + ?Sized>(
        &mut self,
        topic: Topic,
        unix_s: f64,
        value: &T,
    ) -> Result<(), ExportError> {
        let data = serde_json::to_vec(value)?;
        let Some(&channel_id) = self.channels.get(&topic) else {
            return Ok(());
        };
        let t = nanos(unix_s);
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: self.sequence,
                log_time: t,
                publish_time: t,
            },
            &data,
        )?;
        *self.written.messages.entry(topic.name()).or_insert(0) += 1;
        self.written.payload_bytes += data.len() as u64;
        Ok(())
    }

    /// Bytes of `port` that arrived at host UTC `unix_s` (host monotonic `arrival_s`): their
    /// samples on the raw topics.
    pub fn chunk(
        &mut self,
        unix_s: f64,
        arrival_s: f64,
        port: Port,
        bytes: &[u8],
    ) -> Result<(), ExportError> {
        let mut samples = Vec::new();
        self.raw.push(port, bytes, arrival_s, |s| samples.push(s));
        self.written.raw_errors = self.raw.errors;
        for s in samples {
            match s {
                RawSample::Imu(r) => self.put(Topic::RawImu, unix_s, &r)?,
                RawSample::Heading(r) => self.put(Topic::RawHeading, unix_s, &r)?,
                RawSample::Gnss(r) => self.put(Topic::RawGnss, unix_s, &r)?,
            }
        }
        Ok(())
    }

    /// One of the daemon's messages on its topic; the attitude also as `/tf`, the status as
    /// its filter's counters (the publishing thread completes the rest of it, after this).
    /// Telemetry (a rounded copy of the attitude for the shore link) is not written.
    pub fn message(&mut self, m: &Message) -> Result<(), ExportError> {
        match m {
            Message::Attitude(a) => {
                self.put(Topic::Attitude, a.time_unix_s, a)?;
                self.put(Topic::Transform, a.time_unix_s, &transform(a))?;
            }
            Message::GyroBias(b) => self.put(Topic::GyroBias, b.time_unix_s, b)?,
            Message::Motion(mo) => self.put(Topic::Motion, mo.time_unix_s, mo.as_ref())?,
            Message::Status(s) => {
                self.filter_status(&FilterStatusRecord {
                    imu_time_s: s.imu_time_s,
                    time_unix_s: s.time_unix_s,
                    filter: &s.filter,
                })?;
            }
            Message::Telemetry(_) => {}
        }
        Ok(())
    }

    /// The filter's counters on `/status/filter`.
    pub fn filter_status(&mut self, r: &FilterStatusRecord<'_>) -> Result<(), ExportError> {
        self.put(Topic::FilterStatus, r.time_unix_s, r)
    }

    /// Counts so far.
    pub fn written(&self) -> &Written {
        &self.written
    }

    /// Writes the summary and the footer; the file is complete.
    pub fn finish(mut self) -> Result<Written, ExportError> {
        self.writer.finish()?;
        Ok(self.written)
    }
}

/// `foxglove.FrameTransform`: the body (FLU) in ENU at the attitude's time, at the origin.
#[derive(Serialize)]
struct Transform {
    timestamp: Stamp,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Xyz,
    rotation: Xyzw,
}

#[derive(Serialize)]
struct Stamp {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

fn transform(a: &AttitudeMsg) -> Transform {
    let n = nanos(a.time_unix_s);
    let [x, y, z, w] = crate::outputs::ros2::quat_enu_flu(a.roll_deg, a.pitch_deg, a.yaw_deg);
    Transform {
        timestamp: Stamp {
            sec: n / 1_000_000_000,
            nsec: n % 1_000_000_000,
        },
        parent_frame_id: WORLD_FRAME,
        child_frame_id: BODY_FRAME,
        translation: Xyz {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        rotation: Xyzw { x, y, z, w },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanoseconds_of_times() {
        assert_eq!(nanos(1.5), 1_500_000_000);
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
        assert_eq!(nanos(1_766_000_000.25), 1_766_000_000_250_000_000);
    }
}
