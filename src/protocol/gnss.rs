//! The GNSS receiver's stream (docs/wire-formats.md §3): NMEA 0183 RMC, VTG, GGA and ZDA
//! sentences from a receiver on a serial port, or gpsd's JSON reports (TPV, SKY) when the
//! receiver is read through gpsd. Both are lines, and one reader takes either, line by line, so
//! a capture of the stream replays whichever source made it.
//!
//! [`GnssReader`] assembles lines from bytes in any chunking, decodes each into a
//! [`GnssReport`] or a [`GnssError`], and counts both. Pure: no I/O, no clock.

/// Longest accepted line, bytes without CR LF (gpsd's TPV and SKY reports are longer than any
/// NMEA sentence; a SKY with 24 satellites is about 2.5 KB).
pub const LINE_MAX_LEN: usize = 8192;

/// The receiver's fix, as NMEA (GGA quality, RMC status) or gpsd (`mode`) states it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FixMode {
    /// No fix: position and velocity are not to be used.
    None,
    /// A two-dimensional fix.
    #[serde(rename = "2d")]
    Fix2d,
    /// A three-dimensional fix.
    #[serde(rename = "3d")]
    Fix3d,
}

/// Which line a report came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum GnssSentence {
    Rmc,
    Vtg,
    Gga,
    Zda,
    /// gpsd's time-position-velocity report.
    Tpv,
    /// gpsd's sky view (satellites, dilution of precision).
    Sky,
}

/// What one line said. A field the line does not carry, or leaves empty, is `None`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssReport {
    pub sentence: GnssSentence,
    /// The fix, where the line states one (RMC status A/V, GGA quality, TPV mode).
    pub mode: Option<FixMode>,
    /// UTC of the fix, s since the Unix epoch (RMC date + time, ZDA, TPV `time`). GGA and VTG
    /// carry no date, so none.
    pub time_unix_s: Option<f64>,
    /// Speed over ground, m/s (RMC, VTG, TPV `speed`).
    pub speed_mps: Option<f64>,
    /// Course over ground, true, deg in [0, 360) (RMC, VTG, TPV `track`).
    pub track_deg: Option<f64>,
    /// Vertical speed, m/s, up positive (TPV `climb`).
    pub climb_mps: Option<f64>,
    /// Speed error estimate (95 %), m/s (TPV `eps`).
    pub speed_err_mps: Option<f64>,
    /// Satellites used in the fix (GGA, SKY `uSat` or the count of `used` satellites).
    pub satellites_used: Option<u32>,
    /// Horizontal dilution of precision (GGA, SKY `hdop`).
    pub hdop: Option<f64>,
}
