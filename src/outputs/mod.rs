//! The boat's languages: the estimate stream turned into what other programs on board read.
//! Each profile is pure (no I/O, no zenoh), off by default, and runs outside the filter
//! thread, from the same messages the JSON output gets (`contract::Message`).
//!
//! Two kinds:
//! - byte-stream profiles ([`StreamEncoder`]): NMEA 0183 (`nmea0183`), TSS1 (`tss1`) and
//!   Signal K deltas (`signalk`), written by the daemon's output thread to UDP, a TCP server
//!   or a serial port;
//! - zenoh profiles (`contract::Encoder`): Keelson (`keelson`) and ROS 2 as rmw_zenoh carries
//!   it (`ros2`), put by the publishing thread beside the JSON keys.
//!
//! Signs, units and frames are each profile's own; each file says which it uses.

pub mod config;
pub mod heave_slot;
pub mod keelson;
pub mod nmea0183;
pub mod rate;
pub mod ros2;
pub mod signalk;
pub mod tss1;

pub use config::OutputsConfig;

use crate::contract::Message;

/// One byte-stream output profile.
pub trait StreamEncoder: Send {
    /// The profile's name ("nmea0183").
    fn name(&self) -> &'static str;
    /// The most attitude messages a second of IMU time it uses (its fastest rate, Hz): the
    /// daemon hands it no more than that.
    fn rate_hz(&self) -> f64;
    /// Appends to `out` the frames (sentences, lines, deltas) `msg` gives at this time, each
    /// complete in itself: a UDP sink sends each as one datagram, a stream sink writes them
    /// one after the other.
    fn encode(&mut self, msg: &Message, out: &mut Vec<Vec<u8>>);
}
