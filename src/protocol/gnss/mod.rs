//! The GNSS receiver's stream (docs/wire-formats.md §3): NMEA 0183 RMC, VTG, GGA and ZDA
//! sentences from a receiver on a serial port, or gpsd's JSON reports (TPV, SKY) when the
//! receiver is read through gpsd. Both are lines, and one reader takes either, line by line, so
//! a capture of the stream replays whichever source made it.
//!
//! [`decode_line`] is a pure function of one line; [`GnssReader`] assembles lines from bytes in
//! any chunking, decodes each into a [`GnssReport`] or a [`GnssError`], and counts both. The
//! encoders (`encode_rmc`, `encode_vtg`, `encode_gga`, `encode_zda`) serve the simulator. Pure:
//! no I/O, no clock. Not here: what a report means to the filter (the pipeline's business), and
//! talking to gpsd (the daemon sends the `?WATCH` command and hands the reader what it reads).
//!
//! The files: `report` (what a line says, its errors and counters), `sentences` (NMEA),
//! `gpsd` (gpsd's JSON), and here the line dispatch and the reader.

mod gpsd;
mod report;
mod sentences;

pub use gpsd::decode_gpsd;
pub use report::{FixMode, GnssError, GnssReport, GnssSentence, GnssStats};
pub use sentences::{
    decode_sentence, encode_gga, encode_rmc, encode_rmc_stating, encode_vtg, encode_zda,
};

pub use crate::protocol::sentence::SENTENCE_MAX_LEN;
use crate::protocol::source::SourceName;
use report::malformed;

/// Longest accepted line, bytes without CR LF. gpsd's SKY reports are longer than any NMEA
/// sentence: one with 24 satellites is about 2.5 KB, and u-blox F9P and X20P receivers,
/// tracking over a hundred signals, make SKY reports of 8.2-12.8 kB. 64 KiB holds them; a
/// longer line is dropped as it arrives, never held whole.
pub const LINE_MAX_LEN: usize = 65_536;

/// Decodes one line (without its LF; a trailing CR is dropped): gpsd JSON if its first
/// non-blank byte is `{`, else an NMEA sentence from its last `$`, else malformed.
pub fn decode_line(line: &[u8]) -> Result<GnssReport, GnssError> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let start = line.iter().position(|b| !matches!(b, b' ' | b'\t' | b'\r'));
    if start.is_some_and(|i| line[i] == b'{') {
        if line.len() > LINE_MAX_LEN {
            return Err(GnssError::TooLong {
                len: line.len(),
                limit: LINE_MAX_LEN,
            });
        }
        let text = std::str::from_utf8(line).map_err(|_| malformed("gpsd line not UTF-8"))?;
        return decode_gpsd(text);
    }
    // From the last `$`; else from the last `!` of an encapsulation sentence (AIS), whose
    // six-bit payload never holds a `!`.
    let last = |c: u8| line.iter().rposition(|&b| b == c);
    let Some(dollar) = last(b'$').or_else(|| last(b'!')) else {
        return Err(malformed("neither an NMEA sentence nor gpsd JSON"));
    };
    let sentence = &line[dollar..];
    if sentence.len() > SENTENCE_MAX_LEN {
        return Err(GnssError::TooLong {
            len: sentence.len(),
            limit: SENTENCE_MAX_LEN,
        });
    }
    let text =
        std::str::from_utf8(sentence).map_err(|_| malformed("non-ascii bytes in a sentence"))?;
    // A decoded sentence is `$` address `,`: its receiver is the address's talker, the
    // first two letters; a heading's source is its whole address, as on the compass port.
    decode_sentence(text).map(|r| {
        let address = text
            .get(1..)
            .and_then(|t| t.split([',', '*']).next())
            .unwrap_or_default();
        let source = if r.sentence == GnssSentence::Heading {
            address
        } else {
            address.get(..2).unwrap_or_default()
        };
        GnssReport {
            source: SourceName::new(source),
            ..r
        }
    })
}

/// Line assembly over [`decode_line`]: bytes in any chunking in, reports out.
///
/// Holds at most one line of [`LINE_MAX_LEN`] bytes (plus CR) between calls.
#[derive(Clone, Debug)]
pub struct GnssReader {
    /// The current line: from its last `$` for a sentence, whole for gpsd JSON.
    line: Vec<u8>,
    /// The line's first non-blank byte was `{`: gpsd JSON, in which `$` is an ordinary byte.
    json: bool,
    /// A non-blank byte has been seen on the current line.
    started: bool,
    /// Length of an overlong line being discarded (from its `$`, for a sentence).
    overlong: Option<usize>,
    /// Whether the last byte seen was a CR (not counted in an overlong line's length).
    last_cr: bool,
    stats: GnssStats,
}

impl Default for GnssReader {
    fn default() -> Self {
        Self::new()
    }
}

impl GnssReader {
    /// A reader with empty counters.
    pub fn new() -> Self {
        Self {
            line: Vec::new(),
            json: false,
            started: false,
            overlong: None,
            last_cr: false,
            stats: GnssStats::default(),
        }
    }

    /// Counters since construction.
    pub fn stats(&self) -> &GnssStats {
        &self.stats
    }

    /// Bytes held waiting for the end of their line.
    pub fn buffered(&self) -> usize {
        self.line.len()
    }

    /// Feed bytes in any chunking; calls `sink` once per complete non-blank line, with its
    /// report or why there is none.
    ///
    /// Lines end at `\n` (a `\r` before it is stripped); blank lines (spaces, tabs, CR) are
    /// ignored. A line whose first non-blank byte is `{` is gpsd JSON; any other line is
    /// judged from its last `$` (bytes before it are dropped uncounted), and is malformed
    /// without one. A line longer than [`LINE_MAX_LEN`] is discarded as it arrives and
    /// reported as [`GnssError::TooLong`].
    pub fn push(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<GnssReport, GnssError>)) {
        for &b in bytes {
            match b {
                b'\n' => self.end_line(&mut sink),
                b'$' if !self.json => {
                    // Whatever came before on this line is garbage, even overlong.
                    self.started = true;
                    self.overlong = None;
                    self.line.clear();
                    self.line.push(b);
                }
                _ => {
                    if !self.started && !matches!(b, b' ' | b'\t' | b'\r') {
                        self.started = true;
                        self.json = b == b'{';
                    }
                    if let Some(len) = &mut self.overlong {
                        *len += 1;
                    } else if self.line.len() > LINE_MAX_LEN {
                        // Room for LINE_MAX_LEN bytes and a CR; this one is over.
                        self.overlong = Some(self.line.len() + 1);
                        self.line = Vec::new();
                    } else {
                        self.line.push(b);
                    }
                }
            }
            self.last_cr = b == b'\r';
        }
    }

    fn end_line(&mut self, sink: &mut impl FnMut(Result<GnssReport, GnssError>)) {
        let result = match self.overlong.take() {
            _ if !self.started => None,
            Some(len) => Some(Err(GnssError::TooLong {
                len: if self.last_cr { len - 1 } else { len },
                limit: LINE_MAX_LEN,
            })),
            None => {
                let len = self.line.len() - usize::from(self.line.last() == Some(&b'\r'));
                if !self.json && crate::protocol::sentence::over_standard(len) {
                    self.stats.long_sentences += 1;
                }
                Some(decode_line(&self.line))
            }
        };
        self.line.clear();
        self.started = false;
        self.json = false;
        if let Some(result) = result {
            self.stats.count(&result);
            sink(result);
        }
    }
}

#[cfg(test)]
mod tests;
