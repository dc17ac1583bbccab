//! The byte-stream outputs (NMEA 0183, TSS1, Signal K): their thread, fed by the publishing
//! thread (`stream_out`), and the UDP, TCP and serial sinks it writes to without ever blocking
//! (`sinks`).

pub mod sinks;
pub mod stream_out;
