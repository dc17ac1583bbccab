//! Pure wire-format framers for the two serial ports (SPEC §3): no I/O, no clocks.
//!
//! `kvh` frames the IMU's binary output, `compass` the NMEA 0183 heading sentences.

pub mod compass;
pub mod kvh;
