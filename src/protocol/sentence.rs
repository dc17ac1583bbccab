//! The NMEA 0183 sentence layer, read and written: the envelope `$<address>,<fields>*hh` (or
//! `!` for an encapsulation sentence such as AIS `!AIVDM`), its checksum, its address (a two-character talker and a sentence id, or a proprietary `P…`
//! address) and its comma-separated fields.
//!
//! [`Sentence::parse`] checks one line's envelope and checksum and splits it; the compass
//! and GNSS readers decode the fields of the sentences they read from it. [`encode`] writes
//! the envelope round a body, for the NMEA 0183 output and the simulator. Pure: no I/O.

use std::fmt::Write as _;

/// Longest sentence read, bytes without CR LF. NMEA 0183 §5.3 says 82 including `$` and
/// CR LF, but real receivers write longer proprietary and GSV lines (103-106 characters from
/// Unicore, Skytraq and Broadcom units in gpsd's test corpus); a quarter of a kilobyte holds them
/// and still bounds a line. The `nmea` crate, which decodes RMC, GGA and HDT here, reads up
/// to its own `SENTENCE_MAX_LEN` (102).
pub const SENTENCE_MAX_LEN: usize = 256;

/// NMEA 0183's own limit: 82 characters, counting the `$` and CR LF. Longer sentences are
/// read (up to [`SENTENCE_MAX_LEN`]) and counted apart.
pub const STANDARD_MAX_LEN: usize = 82;

/// Whether a sentence of `len` bytes from its `$`, without CR LF, is over NMEA's limit.
pub const fn over_standard(len: usize) -> bool {
    len + 2 > STANDARD_MAX_LEN
}

/// An optional E-positive angle as the two fields `abs,E|W` (one decimal), or two empty
/// fields `,` when `None`: HDG's deviation and variation, RMC's variation.
pub fn angle_fields(angle_deg: Option<f64>) -> String {
    match angle_deg {
        Some(a) => format!("{:.1},{}", a.abs(), if a < 0.0 { 'W' } else { 'E' }),
        None => ",".to_owned(),
    }
}

/// XOR checksum of the bytes between `$` and `*`.
pub fn xor_checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |c, b| c ^ b)
}

/// `$<body>*hh\r\n`: `body` is the address and the fields, as they go between `$` and `*`.
pub fn encode(body: &str) -> String {
    let mut line = String::with_capacity(body.len() + 6);
    line.push('$');
    line.push_str(body);
    // Writing to a String cannot fail.
    let _ = write!(line, "*{:02X}\r\n", xor_checksum(body.as_bytes()));
    line
}

/// Why a line is not a well-formed sentence. Owns its evidence.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum EnvelopeError {
    /// Longer than [`SENTENCE_MAX_LEN`].
    #[error("sentence too long: {len} bytes, limit {limit}", limit = SENTENCE_MAX_LEN)]
    TooLong {
        /// Length of the line without CR LF.
        len: usize,
    },
    /// A byte that is not ASCII.
    #[error("non-ascii bytes in a sentence")]
    NonAscii,
    /// The line does not start with `$` (or `!`, an encapsulation sentence).
    #[error("no '$' at start")]
    NoDollar,
    /// No `*` before the checksum.
    #[error("no '*' checksum")]
    NoChecksum,
    /// What follows `*` is not exactly two hex digits.
    #[error("checksum {hex:?} is not two hex digits")]
    ChecksumDigits {
        /// Everything after the first `*`.
        hex: String,
    },
    /// The checksum after `*` does not match the XOR of the sentence.
    #[error("bad checksum: calculated {calculated:02X}, found {found:02X}")]
    Checksum {
        /// XOR of the bytes between `$` and `*`.
        calculated: u8,
        /// The two hex digits after `*`.
        found: u8,
    },
    /// The address (before the first comma) is not 2-10 upper-case letters and digits.
    #[error("address {address:?} is not a sentence name")]
    Address {
        /// The address as found.
        address: String,
    },
}

/// One well-formed sentence with a right checksum, borrowed from its line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sentence<'a> {
    line: &'a str,
    address: &'a str,
    data: Option<&'a str>,
}

impl<'a> Sentence<'a> {
    /// Checks `line` (from its `$` or `!`, without CR LF): at most [`SENTENCE_MAX_LEN`], ASCII, one
    /// `*` followed by exactly two hex digits and nothing else, the checksum right, and an
    /// address of 2-10 upper-case letters and digits. In that order: the first failure is
    /// the one reported.
    pub fn parse(line: &'a str) -> Result<Self, EnvelopeError> {
        if line.len() > SENTENCE_MAX_LEN {
            return Err(EnvelopeError::TooLong { len: line.len() });
        }
        if !line.is_ascii() {
            return Err(EnvelopeError::NonAscii);
        }
        let Some(rest) = line.strip_prefix('$').or_else(|| line.strip_prefix('!')) else {
            return Err(EnvelopeError::NoDollar);
        };
        let Some((body, hex)) = rest.split_once('*') else {
            return Err(EnvelopeError::NoChecksum);
        };
        let found = (hex.len() == 2)
            .then(|| u8::from_str_radix(hex, 16).ok())
            .flatten()
            .filter(|_| hex.bytes().all(|b| b.is_ascii_hexdigit()))
            .ok_or_else(|| EnvelopeError::ChecksumDigits {
                hex: hex.to_owned(),
            })?;
        let calculated = xor_checksum(body.as_bytes());
        if calculated != found {
            return Err(EnvelopeError::Checksum { calculated, found });
        }
        let (address, data) = match body.split_once(',') {
            Some((address, data)) => (address, Some(data)),
            None => (body, None),
        };
        let well_formed = (2..=10).contains(&address.len())
            && address
                .bytes()
                .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit());
        if !well_formed {
            return Err(EnvelopeError::Address {
                address: address.to_owned(),
            });
        }
        Ok(Self {
            line,
            address,
            data,
        })
    }

    /// The whole line, `$` (or `!`) to checksum.
    pub fn line(&self) -> &'a str {
        self.line
    }

    /// The address: talker and sentence id (`GPRMC`), or a proprietary address (`PASHR`).
    pub fn address(&self) -> &'a str {
        self.address
    }

    /// The two-character talker (`GP`, `HC`, `24`) of a five-character address that is not
    /// proprietary; `None` otherwise.
    pub fn talker(&self) -> Option<&'a str> {
        self.standard().map(|_| &self.address[..2])
    }

    /// The sentence id after the talker (`RMC`, `HDT`); `None` for a proprietary or an
    /// address of another length.
    pub fn id(&self) -> Option<&'a str> {
        self.standard().map(|_| &self.address[2..])
    }

    /// Whether the address is proprietary: it starts with `P`.
    pub fn is_proprietary(&self) -> bool {
        self.address.starts_with('P')
    }

    /// Whether this is an encapsulation sentence (`!`, as AIS `!AIVDM` and `!AIVDO`).
    pub fn is_encapsulated(&self) -> bool {
        self.line.starts_with('!')
    }

    fn standard(&self) -> Option<()> {
        (self.address.len() == 5 && !self.is_proprietary()).then_some(())
    }

    /// Everything after the address's comma, up to `*`; `None` when there is no comma.
    pub fn data(&self) -> Option<&'a str> {
        self.data
    }

    /// The data fields, split at commas (none when there is no data).
    pub fn fields(&self) -> Vec<&'a str> {
        self.data
            .map(|d| d.split(',').collect())
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_splits_the_address_and_the_fields() {
        let s = Sentence::parse("$HCHDG,123.4,0.0,E,7.1,W*52").unwrap();
        assert_eq!(s.address(), "HCHDG");
        assert_eq!((s.talker(), s.id()), (Some("HC"), Some("HDG")));
        assert_eq!(s.fields(), ["123.4", "0.0", "E", "7.1", "W"]);
        assert!(!s.is_proprietary());
        let p = Sentence::parse("$PHTRO,1.00,M,2.00,T*4B").unwrap();
        assert_eq!((p.talker(), p.id()), (None, None));
        assert!(p.is_proprietary());
        // An AIS line from a combined GPS/AIS receiver (gpsd's test corpus).
        let ais = Sentence::parse("!AIVDM,1,1,,A,15RTgt0PAso;90TKcjM8h6g208CQ,0*4A").unwrap();
        assert!(ais.is_encapsulated());
        assert_eq!((ais.talker(), ais.id()), (Some("AI"), Some("VDM")));
        let bare_line = encode("GPTXT");
        let bare = Sentence::parse(bare_line.trim_end()).unwrap();
        assert_eq!((bare.data(), bare.fields().len()), (None, 0));
    }

    #[test]
    fn encode_round_trips_through_parse() {
        for body in [
            "HCHDT,116.3,T",
            "PHTRO,1.00,M,2.00,T",
            "GPZDA,005947.00,08,07,2010,00,00",
        ] {
            let line = encode(body);
            assert!(line.ends_with("\r\n"), "{line:?}");
            let s = Sentence::parse(line.trim_end()).unwrap();
            assert_eq!(format!("{},{}", s.address(), s.data().unwrap()), body);
        }
        assert_eq!(encode("HCHDT,116.3,T"), "$HCHDT,116.3,T*2C\r\n");
    }

    #[test]
    fn each_envelope_fault_is_named_in_order() {
        let long = format!("$GPTXT,{}*00", "x".repeat(SENTENCE_MAX_LEN));
        let (lower, short) = (encode("hchdt,116.3,T"), encode("H,116.3,T"));
        let cases = [
            (long.as_str(), EnvelopeError::TooLong { len: long.len() }),
            ("$HCHDT,116.3,T*2C\u{e9}", EnvelopeError::NonAscii),
            ("HCHDT,116.3,T*2C", EnvelopeError::NoDollar),
            ("$HCHDT,116.3,T", EnvelopeError::NoChecksum),
            (
                "$HCHDT,116.3,T*2C0",
                EnvelopeError::ChecksumDigits { hex: "2C0".into() },
            ),
            (
                "$HCHDT,116.3,T*+C",
                EnvelopeError::ChecksumDigits { hex: "+C".into() },
            ),
            (
                "$HCHDT,116.3,T*2D",
                EnvelopeError::Checksum {
                    calculated: 0x2C,
                    found: 0x2D,
                },
            ),
            (
                lower.trim_end(),
                EnvelopeError::Address {
                    address: "hchdt".into(),
                },
            ),
            (
                short.trim_end(),
                EnvelopeError::Address {
                    address: "H".into(),
                },
            ),
        ];
        for (line, want) in cases {
            assert_eq!(Sentence::parse(line), Err(want), "{line:?}");
        }
    }
}
