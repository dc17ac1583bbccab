//! Pure wire-format framers for the serial streams: no I/O, no clocks.
//!
//! `kvh` frames the IMU's binary output. `sentence` is the NMEA 0183 sentence layer (envelope,
//! checksum, address, fields; read and written) that `compass` (the heading sentences),
//! `gnss` (the receiver's sentences and gpsd's JSON) and the NMEA 0183 output stand on;
//! `utc` reads and writes their dates and times; `source` picks one instrument where a port
//! carries several. An IMU framer yields the neutral [`ImuSample`] the estimator consumes and
//! implements [`ImuFramer`], so another IMU protocol is one more file here (see
//! `docs/architecture.md`).

pub mod compass;
pub mod gnss;
pub mod kvh;
pub mod sentence;
pub mod source;
pub mod utc;

/// A wrapping sample counter, as an IMU numbers its frames: `value` in `0..modulus`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Counter {
    pub value: u32,
    /// How many values the counter takes before it wraps (128 for a 7-bit counter).
    pub modulus: u32,
}

/// One IMU sample, whatever the protocol that carried it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// The sample counter: IMU time is counted from it (`estimator::clock`).
    pub counter: Counter,
    /// Gyro x, y, z in the IMU's axes, as sent: rad/s or rad per sample, by the unit's
    /// configuration (the estimator's `gyro_units`).
    pub gyro: [f32; 3],
    /// Specific force x, y, z in the IMU's axes, in g.
    pub accel_g: [f32; 3],
    /// Whether each gyro axis is valid (the unit says so and the value is finite).
    pub gyro_valid: [bool; 3],
    /// Whether each accelerometer axis is valid (the unit says so and the value is finite).
    pub accel_valid: [bool; 3],
    /// Unit temperature, °C.
    pub temperature_c: f32,
}

/// Counters an IMU framer keeps. Every byte pushed is in exactly one place: a delivered
/// frame (`frames × frame_len`), `garbage_bytes`, or the framer's buffer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FramerStats {
    /// Frames delivered as `Ok` (including those with a non-finite field).
    pub frames: u64,
    /// Candidate frames rejected for their checksum (a CRC for KVH).
    pub crc_errors: u64,
    /// Bytes skipped while searching for a frame start, including the bytes of rejected
    /// frames that were not part of a later frame.
    pub garbage_bytes: u64,
    /// Delivered frames in which at least one gyro/accel field was NaN or infinite.
    pub non_finite: u64,
}

/// A stateful IMU framer: serial bytes in, in any chunking; samples and bad frames out.
pub trait ImuFramer {
    /// A frame that was found but could not be accepted.
    type Error: std::error::Error + Send + Sync + 'static;

    /// Feed bytes as they arrive; calls `sink` once per frame found or per bad frame.
    fn push(&mut self, bytes: &[u8], sink: impl FnMut(Result<ImuSample, Self::Error>));

    /// Counters since construction.
    fn stats(&self) -> &FramerStats;

    /// Bytes held waiting for the rest of a frame.
    fn buffered(&self) -> usize;

    /// The length of one frame on the wire, bytes (a decoding-failure watch counts in these).
    fn frame_len(&self) -> usize;
}
