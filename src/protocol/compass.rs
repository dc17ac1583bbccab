//! NMEA 0183 heading sentences from the compass (docs/wire-formats.md §2): HDG, HDM and HDT,
//! and a dual-antenna receiver's or an INS's true heading, THS and PASHR.
//!
//! [`decode_sentence`] is a pure function of one line; [`CompassReader`] is the separate
//! stateful step that assembles lines from serial bytes, counts what it skips and turns
//! sentences into true headings. The encoders serve the simulator. No I/O here.

pub use super::sentence::SENTENCE_MAX_LEN;
use super::sentence::{EnvelopeError, Sentence, angle_fields, encode};
use super::source::SourceName;

/// Which heading sentence a value came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum HeadingKind {
    /// Magnetic heading with optional deviation and variation.
    Hdg,
    /// Magnetic heading.
    Hdm,
    /// True heading.
    Hdt,
    /// True heading with a mode letter (a dual-antenna GNSS receiver).
    Ths,
    /// True heading of the proprietary `$PASHR` attitude sentence (an INS or a dual-antenna
    /// receiver).
    Pashr,
}

impl HeadingKind {
    /// Whether the sentence's heading is true (no deviation or declination to add).
    pub const fn is_true(self) -> bool {
        matches!(self, Self::Hdt | Self::Ths | Self::Pashr)
    }
}

/// One decoded heading sentence, as sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingSentence {
    /// Which sentence this was.
    pub kind: HeadingKind,
    /// Heading in degrees, magnetic (HDG, HDM) or true (HDT, THS, PASHR), in [0, 360).
    pub heading_deg: f64,
    /// Magnetic deviation (HDG only), degrees, E positive, W negative; `None` if empty.
    pub deviation_deg: Option<f64>,
    /// Magnetic variation (HDG only), degrees, E positive, W negative; `None` if empty.
    pub variation_deg: Option<f64>,
}

/// Configured corrections, used where a sentence leaves the field empty (E positive).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CompassCorrection {
    /// Deviation of the compass installation, degrees.
    pub deviation_deg: f64,
    /// Magnetic declination (variation) at the operating area, degrees; `None`: not known
    /// (a magnetic heading is then taken as true, [`DeclinationUse::Missing`]).
    pub declination_deg: Option<f64>,
}

/// Why a line did not yield a heading. Owns its evidence; never borrows the line.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum CompassError {
    /// The checksum after `*` does not match the XOR of the sentence.
    #[error("bad checksum: calculated {calculated:02X}, found {found:02X}")]
    Checksum {
        /// XOR of the bytes between `$` and `*`.
        calculated: u8,
        /// The two hex digits after `*`.
        found: u8,
    },
    /// A heading sentence whose heading field is empty.
    #[error("{sentence}: empty heading field")]
    EmptyHeading {
        /// Talker and sentence type, e.g. `HCHDG`.
        sentence: String,
    },
    /// A heading sentence that says its heading is not valid (THS mode `V`, PASHR without a
    /// GNSS position).
    #[error("{sentence}: {reason}")]
    NotValid {
        /// Talker and sentence type, or the proprietary address.
        sentence: String,
        /// What the sentence says.
        reason: String,
    },
    /// A heading that is not finite or not in [0, 360].
    #[error("heading out of range: {heading_deg} deg")]
    OutOfRange {
        /// The value as decoded.
        heading_deg: f64,
    },
    /// A well-formed sentence that is not HDG, HDM or HDT.
    #[error("{sentence}: not a heading sentence")]
    Unsupported {
        /// Talker and sentence type, e.g. `GPGGA`.
        sentence: String,
    },
    /// A line that is not a well-formed sentence.
    #[error("malformed sentence: {reason}")]
    Malformed {
        /// What was wrong.
        reason: String,
    },
    /// A line longer than [`SENTENCE_MAX_LEN`], discarded.
    #[error("sentence too long: {len} bytes, limit {limit}", limit = SENTENCE_MAX_LEN)]
    TooLong {
        /// Length of the line without CR LF (from its `$`, if any).
        len: usize,
    },
}

impl CompassError {
    /// Whether this is normal traffic (a well-formed sentence of another type), to be counted
    /// and not warned of.
    pub fn is_normal_traffic(&self) -> bool {
        matches!(self, Self::Unsupported { .. })
    }
}

fn malformed(reason: impl Into<String>) -> CompassError {
    CompassError::Malformed {
        reason: reason.into(),
    }
}

/// Checks a heading in degrees: finite, in [0, 360]; 360 becomes 0 (and -0 becomes 0).
fn checked_heading(heading_deg: f64) -> Result<f64, CompassError> {
    if heading_deg.is_finite() && (0.0..=360.0).contains(&heading_deg) {
        Ok(if heading_deg == 360.0 {
            0.0
        } else {
            heading_deg + 0.0
        })
    } else {
        Err(CompassError::OutOfRange { heading_deg })
    }
}

/// Parses a non-empty heading field; `nan`, `inf` and the like are out of range.
fn heading_field(field: &str, sentence: &str) -> Result<f64, CompassError> {
    if field.is_empty() {
        return Err(CompassError::EmptyHeading {
            sentence: sentence.to_owned(),
        });
    }
    let value: f64 = field
        .parse()
        .map_err(|_| malformed(format!("heading {field:?} is not a number")))?;
    checked_heading(value)
}

/// Parses an optional angle with its E/W letter (HDG deviation, variation).
fn signed_angle(name: &str, value: &str, letter: &str) -> Result<Option<f64>, CompassError> {
    if value.is_empty() {
        return match letter {
            "" | "E" | "W" => Ok(None),
            _ => Err(malformed(format!(
                "{name} direction {letter:?} is not E or W"
            ))),
        };
    }
    let magnitude: f64 = value
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && (0.0..=180.0).contains(v))
        .ok_or_else(|| malformed(format!("{name} {value:?} is not a number in [0, 180]")))?;
    match letter {
        "E" => Ok(Some(magnitude)),
        "W" => Ok(Some(-magnitude)),
        _ => Err(malformed(format!(
            "{name} direction {letter:?} is not E or W"
        ))),
    }
}

/// HDG data fields: `x.x,x.x,a,x.x,a` (heading, deviation, E/W, variation, E/W).
fn decode_hdg(data: &str, sentence: &str) -> Result<HeadingSentence, CompassError> {
    let mut fields = data.split(',');
    let mut next = || fields.next();
    let (Some(heading), Some(dev), Some(dev_dir), Some(var), Some(var_dir), None) =
        (next(), next(), next(), next(), next(), next())
    else {
        let count = data.split(',').count();
        return Err(malformed(format!("{sentence}: {count} fields, expected 5")));
    };
    Ok(HeadingSentence {
        kind: HeadingKind::Hdg,
        heading_deg: heading_field(heading, sentence)?,
        deviation_deg: signed_angle("deviation", dev, dev_dir)?,
        variation_deg: signed_angle("variation", var, var_dir)?,
    })
}

/// HDM data fields: `x.x,M`.
fn decode_hdm(data: &str, sentence: &str) -> Result<HeadingSentence, CompassError> {
    let Some((heading, "M")) = data.split_once(',') else {
        return Err(malformed(format!(
            "{sentence}: expected \"x.x,M\", got {data:?}"
        )));
    };
    Ok(HeadingSentence {
        kind: HeadingKind::Hdm,
        heading_deg: heading_field(heading, sentence)?,
        deviation_deg: None,
        variation_deg: None,
    })
}

/// THS data fields: `x.x,a` (true heading, mode: `A` autonomous, `E` estimated, `M` manual,
/// `S` simulator, `V` not valid).
fn decode_ths(data: &str, sentence: &str) -> Result<HeadingSentence, CompassError> {
    let Some((heading, mode)) = data.split_once(',') else {
        return Err(malformed(format!(
            "{sentence}: expected \"x.x,a\", got {data:?}"
        )));
    };
    match mode {
        "A" | "E" | "M" | "S" => {}
        "V" => {
            return Err(CompassError::NotValid {
                sentence: sentence.to_owned(),
                reason: "mode V (not valid)".into(),
            });
        }
        _ => {
            return Err(malformed(format!(
                "{sentence}: mode {mode:?} is not A, E, M, S or V"
            )));
        }
    }
    Ok(HeadingSentence {
        kind: HeadingKind::Ths,
        heading_deg: heading_field(heading, sentence)?,
        deviation_deg: None,
        variation_deg: None,
    })
}

/// PASHR data fields: `hhmmss.sss,HHH.HH,T,RRR.RR,PPP.PP,hhh.hh,r.rrr,p.ppp,h.hhh,q[,s]`
/// (time, true heading, `T`, roll, pitch, heave, their and the heading's σ, GNSS quality,
/// and the INS status where sent). The heading only is read; quality 0 (no GNSS position)
/// leaves it unaided, so it is not valid.
fn decode_pashr(data: &str, sentence: &str) -> Result<HeadingSentence, CompassError> {
    let fields: Vec<&str> = data.split(',').collect();
    if !(10..=11).contains(&fields.len()) {
        return Err(malformed(format!(
            "{sentence}: {} fields, expected 10 or 11",
            fields.len()
        )));
    }
    if fields[2] != "T" {
        return Err(malformed(format!(
            "{sentence}: heading reference {:?} is not T",
            fields[2]
        )));
    }
    if fields[9] == "0" {
        return Err(CompassError::NotValid {
            sentence: sentence.to_owned(),
            reason: "GNSS quality 0 (no position)".into(),
        });
    }
    Ok(HeadingSentence {
        kind: HeadingKind::Pashr,
        heading_deg: heading_field(fields[1], sentence)?,
        deviation_deg: None,
        variation_deg: None,
    })
}

/// Decodes one sentence (without CR LF), any talker id.
///
/// The envelope is the sentence layer's ([`Sentence::parse`]); HDT's fields go through the
/// `nmea` crate's own decoder; HDG and HDM, which `nmea` 0.6 does not decode, are decoded
/// here.
pub fn decode_sentence(line: &str) -> Result<HeadingSentence, CompassError> {
    let sentence = Sentence::parse(line).map_err(|e| match e {
        EnvelopeError::TooLong { len } => CompassError::TooLong { len },
        EnvelopeError::Checksum { calculated, found } => {
            CompassError::Checksum { calculated, found }
        }
        other => malformed(other.to_string()),
    })?;
    let name = sentence.address();
    let data = sentence.data().unwrap_or_default();
    match sentence.id() {
        Some("HDG") => decode_hdg(data, name),
        Some("HDM") => decode_hdm(data, name),
        Some("THS") => decode_ths(data, name),
        _ if name == "PASHR" => decode_pashr(data, name),
        Some("HDT") => {
            let parsed = nmea::parse_nmea_sentence(line)
                .and_then(nmea::sentences::parse_hdt)
                .map_err(|e| malformed(format!("{name}: {e}")))?;
            let heading = parsed.heading.ok_or_else(|| CompassError::EmptyHeading {
                sentence: name.to_owned(),
            })?;
            Ok(HeadingSentence {
                kind: HeadingKind::Hdt,
                heading_deg: checked_heading(f64::from(heading))?,
                deviation_deg: None,
                variation_deg: None,
            })
        }
        _ => Err(CompassError::Unsupported {
            sentence: name.to_owned(),
        }),
    }
}

/// Wraps degrees into [0, 360).
pub(crate) fn wrap_deg(deg: f64) -> f64 {
    let wrapped = deg.rem_euclid(360.0);
    // rem_euclid rounds tiny negative inputs up to exactly 360.
    if wrapped >= 360.0 { 0.0 } else { wrapped }
}

/// How a heading's declination was found (docs/wire-formats.md §2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeclinationUse {
    /// A true heading: none needed.
    NotNeeded,
    /// The sentence's own variation field (HDG).
    Sentence,
    /// The reader's declination ([`CompassCorrection::declination_deg`]).
    Given,
    /// None known: the magnetic heading is taken as true.
    Missing,
}

/// How `s` finds its declination with `cfg`.
pub fn declination_use(s: &HeadingSentence, cfg: &CompassCorrection) -> DeclinationUse {
    if s.kind.is_true() {
        DeclinationUse::NotNeeded
    } else if s.variation_deg.is_some() {
        DeclinationUse::Sentence
    } else if cfg.declination_deg.is_some() {
        DeclinationUse::Given
    } else {
        DeclinationUse::Missing
    }
}

/// True heading in [0, 360) (docs/wire-formats.md §2.4): HDT, THS and PASHR as is; HDG:
/// magnetic + (deviation or `cfg.deviation_deg`) + (variation or `cfg.declination_deg`); HDM:
/// magnetic + `cfg.deviation_deg` + `cfg.declination_deg`. Without a declination, none is
/// added.
pub fn true_heading_deg(s: &HeadingSentence, cfg: &CompassCorrection) -> f64 {
    let correction_deg = if s.kind.is_true() {
        0.0
    } else {
        s.deviation_deg.unwrap_or(cfg.deviation_deg)
            + s.variation_deg.or(cfg.declination_deg).unwrap_or(0.0)
    };
    wrap_deg(s.heading_deg + correction_deg)
}

/// Counters kept by [`CompassReader`]; every non-blank line lands in exactly one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CompassStats {
    /// Heading sentences decoded.
    pub sentences: u64,
    /// Lines with a bad checksum.
    pub checksum_errors: u64,
    /// Heading sentences with an empty, out-of-range or not-valid heading.
    pub bad_heading: u64,
    /// Well-formed sentences of other types.
    pub other_sentences: u64,
    /// Lines that are not sentences, or too long.
    pub malformed: u64,
    /// Sentences longer than NMEA's 82 characters that were read (counted also above).
    pub long_sentences: u64,
}

/// A true heading from one sentence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heading {
    /// True heading in degrees, [0, 360).
    pub true_deg: f64,
    /// The sentence it came from.
    pub kind: HeadingKind,
    /// Its address (`HCHDG`, `GPTHS`, `PASHR`): the instrument, for one source per port.
    pub source: SourceName,
    /// Where its declination came from.
    pub declination: DeclinationUse,
}

/// Line assembly over [`decode_sentence`]: bytes in any chunking in, headings out.
///
/// Holds at most one sentence of [`SENTENCE_MAX_LEN`] bytes (plus CR) between calls.
#[derive(Clone, Debug)]
pub struct CompassReader {
    cfg: CompassCorrection,
    /// The current line from its last `$` (or from its start if none yet).
    line: Vec<u8>,
    /// Length of an overlong line being discarded, counted from its `$`.
    overlong: Option<usize>,
    /// Whether the last byte seen was a CR (not counted in an overlong line's length).
    last_cr: bool,
    stats: CompassStats,
}

impl CompassReader {
    /// A reader applying `cfg` where sentences leave corrections empty.
    pub fn new(cfg: CompassCorrection) -> Self {
        Self {
            cfg,
            line: Vec::with_capacity(SENTENCE_MAX_LEN + 1),
            overlong: None,
            last_cr: false,
            stats: CompassStats::default(),
        }
    }

    /// Counters since construction.
    pub fn stats(&self) -> &CompassStats {
        &self.stats
    }

    /// The declination for magnetic headings from now on (`None`: not known), deg.
    pub fn set_declination(&mut self, declination_deg: Option<f64>) {
        self.cfg.declination_deg = declination_deg;
    }

    /// The corrections in use.
    pub fn correction(&self) -> CompassCorrection {
        self.cfg
    }

    /// Feed bytes in any chunking; calls `sink` once per complete line that is a
    /// heading or an error.
    ///
    /// Lines end at `\n` (a `\r` before it is stripped). Bytes before the last `$` on a
    /// line are dropped uncounted (the sentence is judged on its own); a line without
    /// any `$` is malformed. A line longer than
    /// [`SENTENCE_MAX_LEN`] is discarded and reported as [`CompassError::TooLong`].
    /// Blank lines are ignored.
    pub fn push(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<Heading, CompassError>)) {
        for &b in bytes {
            match b {
                b'\n' => self.end_line(&mut sink),
                b'$' => {
                    // Whatever came before on this line is garbage, even overlong.
                    self.overlong = None;
                    self.line.clear();
                    self.line.push(b);
                }
                _ => {
                    if let Some(len) = &mut self.overlong {
                        *len += 1;
                    } else if self.line.len() > SENTENCE_MAX_LEN {
                        // Room for SENTENCE_MAX_LEN bytes and a CR; this one is over.
                        self.overlong = Some(self.line.len() + 1);
                        self.line.clear();
                    } else {
                        self.line.push(b);
                    }
                }
            }
            self.last_cr = b == b'\r';
        }
    }

    fn end_line(&mut self, sink: &mut impl FnMut(Result<Heading, CompassError>)) {
        let result = if let Some(len) = self.overlong.take() {
            let len = if self.last_cr { len - 1 } else { len };
            Some(Err(CompassError::TooLong { len }))
        } else {
            if self.line.last() == Some(&b'\r') {
                self.line.pop();
            }
            if self.line.is_empty() {
                None
            } else {
                if super::sentence::over_standard(self.line.len()) {
                    self.stats.long_sentences += 1;
                }
                Some(self.decode_line())
            }
        };
        self.line.clear();
        let Some(result) = result else { return };
        let counter = match &result {
            Ok(_) => &mut self.stats.sentences,
            Err(CompassError::Checksum { .. }) => &mut self.stats.checksum_errors,
            Err(
                CompassError::EmptyHeading { .. }
                | CompassError::OutOfRange { .. }
                | CompassError::NotValid { .. },
            ) => &mut self.stats.bad_heading,
            Err(CompassError::Unsupported { .. }) => &mut self.stats.other_sentences,
            Err(CompassError::Malformed { .. } | CompassError::TooLong { .. }) => {
                &mut self.stats.malformed
            }
        };
        *counter += 1;
        sink(result);
    }

    fn decode_line(&self) -> Result<Heading, CompassError> {
        let line = std::str::from_utf8(&self.line)
            .map_err(|_| malformed(EnvelopeError::NonAscii.to_string()))?;
        let sentence = decode_sentence(line)?;
        // A decoded line is `$` address `,` ...: the address is well formed.
        let address = line
            .get(1..)
            .and_then(|l| l.split([',', '*']).next())
            .unwrap_or_default();
        Ok(Heading {
            true_deg: true_heading_deg(&sentence, &self.cfg),
            kind: sentence.kind,
            source: SourceName::new(address),
            declination: declination_use(&sentence, &self.cfg),
        })
    }
}

/// `$<talker>HDG,<magnetic>,<deviation>,<E|W>,<variation>,<E|W>*hh\r\n`; `talker` is two
/// characters. Values with one decimal; empty fields for `None`.
pub fn encode_hdg(
    talker: &str,
    magnetic_deg: f64,
    deviation_deg: Option<f64>,
    variation_deg: Option<f64>,
) -> String {
    encode(&format!(
        "{talker}HDG,{magnetic_deg:.1},{},{}",
        angle_fields(deviation_deg),
        angle_fields(variation_deg)
    ))
}

/// `$<talker>HDM,<magnetic>,M*hh\r\n`, heading with one decimal.
pub fn encode_hdm(talker: &str, magnetic_deg: f64) -> String {
    encode(&format!("{talker}HDM,{magnetic_deg:.1},M"))
}

/// `$<talker>HDT,<true>,T*hh\r\n`, heading with one decimal.
pub fn encode_hdt(talker: &str, true_deg: f64) -> String {
    encode(&format!("{talker}HDT,{true_deg:.1},T"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `line` (from its `$`) with its checksum and CR LF.
    fn finish(line: String) -> String {
        encode(&line[1..])
    }

    const NO_CORRECTION: CompassCorrection = CompassCorrection {
        deviation_deg: 0.0,
        declination_deg: None,
    };

    fn close(a: f64, b: f64, tol: f64) -> bool {
        let d = (a - b).rem_euclid(360.0);
        d.min(360.0 - d) <= tol
    }

    /// Feeds `chunks` into a reader with `cfg`; returns every result and the stats.
    fn read<'a>(
        cfg: CompassCorrection,
        chunks: impl IntoIterator<Item = &'a [u8]>,
    ) -> (Vec<Result<Heading, CompassError>>, CompassStats) {
        let mut reader = CompassReader::new(cfg);
        let mut got = Vec::new();
        for chunk in chunks {
            reader.push(chunk, |r| got.push(r));
            assert!(reader.line.len() <= SENTENCE_MAX_LEN + 1);
        }
        (got, *reader.stats())
    }

    #[test]
    fn spec_examples() {
        let cases = [
            (
                "$HCHDG,123.4,0.0,E,7.1,W*52",
                HeadingKind::Hdg,
                123.4,
                Some(0.0),
                Some(-7.1),
                116.3,
            ),
            (
                "$HCHDM,123.4,M*2D",
                HeadingKind::Hdm,
                123.4,
                None,
                None,
                123.4,
            ),
            (
                "$HCHDT,116.3,T*2C",
                HeadingKind::Hdt,
                116.3,
                None,
                None,
                116.3,
            ),
        ];
        for (line, kind, heading_deg, deviation_deg, variation_deg, true_deg) in cases {
            let s = decode_sentence(line).unwrap();
            assert_eq!(s.kind, kind, "{line}");
            assert!((s.heading_deg - heading_deg).abs() < 1e-4, "{line}: {s:?}");
            assert_eq!(s.deviation_deg, deviation_deg, "{line}");
            assert_eq!(s.variation_deg, variation_deg, "{line}");
            assert!(
                close(true_heading_deg(&s, &NO_CORRECTION), true_deg, 1e-4),
                "{line}"
            );
        }
    }

    #[test]
    fn empty_corrections_use_configured_ones() {
        let line = encode_hdg("HC", 98.3, None, None);
        assert_eq!(line, "$HCHDG,98.3,,,,*70\r\n");
        let cfg = CompassCorrection {
            deviation_deg: 1.5,
            declination_deg: Some(-7.1),
        };
        let cases = [
            (line.as_str(), 98.3 + 1.5 - 7.1),
            (&finish("$HCHDG,98.3,2.0,W,,".into()), 98.3 - 2.0 - 7.1),
            (&finish("$HCHDG,98.3,,,3.0,E".into()), 98.3 + 1.5 + 3.0),
            (&encode_hdm("HC", 98.3), 98.3 + 1.5 - 7.1),
            (&encode_hdt("HC", 98.3), 98.3),
        ];
        for (line, want) in cases {
            let s = decode_sentence(line.trim_end()).unwrap_or_else(|e| panic!("{line}: {e}"));
            let got = true_heading_deg(&s, &cfg);
            assert!(close(got, want, 1e-4), "{line}: {got} vs {want}");
        }
    }

    #[test]
    fn true_heading_wraps() {
        let cfg = CompassCorrection {
            deviation_deg: 0.0,
            declination_deg: Some(-10.0),
        };
        for (magnetic_deg, want) in [(5.0, 355.0), (355.0, 345.0), (10.0, 0.0)] {
            let s = HeadingSentence {
                kind: HeadingKind::Hdm,
                heading_deg: magnetic_deg,
                deviation_deg: None,
                variation_deg: None,
            };
            let got = true_heading_deg(&s, &cfg);
            assert!((0.0..360.0).contains(&got));
            assert!(close(got, want, 1e-9), "{magnetic_deg}: {got}");
        }
        assert_eq!(wrap_deg(-1e-20), 0.0);
    }

    #[test]
    fn encoder_round_trips_any_talker() {
        let cases = [
            (
                encode_hdg("HC", 123.4, Some(0.0), Some(-7.1)),
                HeadingKind::Hdg,
                123.4,
                116.3,
            ),
            (
                encode_hdg("II", 0.0, Some(-1.2), Some(3.4)),
                HeadingKind::Hdg,
                0.0,
                2.2,
            ),
            (
                encode_hdg("GP", 359.9, None, Some(0.5)),
                HeadingKind::Hdg,
                359.9,
                0.4,
            ),
            (encode_hdm("HE", 12.3), HeadingKind::Hdm, 12.3, 12.3),
            (encode_hdm("AB", 359.96), HeadingKind::Hdm, 0.0, 0.0),
            (encode_hdt("GN", 271.8), HeadingKind::Hdt, 271.8, 271.8),
            (encode_hdt("HE", 0.04), HeadingKind::Hdt, 0.0, 0.0),
        ];
        assert_eq!(cases[0].0, "$HCHDG,123.4,0.0,E,7.1,W*52\r\n");
        assert_eq!(encode_hdm("HC", 123.4), "$HCHDM,123.4,M*2D\r\n");
        assert_eq!(encode_hdt("HC", 116.3), "$HCHDT,116.3,T*2C\r\n");
        for (line, kind, heading_deg, true_deg) in cases {
            assert!(line.ends_with("\r\n"), "{line:?}");
            let s = decode_sentence(line.trim_end()).unwrap_or_else(|e| panic!("{line}: {e}"));
            assert_eq!(s.kind, kind, "{line}");
            // HDT passes through the f32 of `nmea`: about 1e-5 deg.
            assert!(close(s.heading_deg, heading_deg, 1e-4), "{line}: {s:?}");
            assert!(
                close(true_heading_deg(&s, &NO_CORRECTION), true_deg, 1e-4),
                "{line}"
            );
        }
    }

    #[test]
    fn decode_errors() {
        let long = format!("$HCHDT,{},T*00", "1".repeat(SENTENCE_MAX_LEN));
        let cases: Vec<(String, CompassError)> = vec![
            (
                "$HCHDG,123.4,0.0,E,7.1,W*53".into(),
                CompassError::Checksum {
                    calculated: 0x52,
                    found: 0x53,
                },
            ),
            (
                "$HCHDT,116.3,T*2D".into(),
                CompassError::Checksum {
                    calculated: 0x2C,
                    found: 0x2D,
                },
            ),
            (
                finish("$HCHDG,,,,,".into()),
                CompassError::EmptyHeading {
                    sentence: "HCHDG".into(),
                },
            ),
            (
                finish("$HCHDM,,M".into()),
                CompassError::EmptyHeading {
                    sentence: "HCHDM".into(),
                },
            ),
            (
                finish("$HCHDT,,T".into()),
                CompassError::EmptyHeading {
                    sentence: "HCHDT".into(),
                },
            ),
            (
                encode_hdm("HC", 360.1),
                CompassError::OutOfRange { heading_deg: 360.1 },
            ),
            (
                encode_hdg("HC", -0.5, None, None),
                CompassError::OutOfRange { heading_deg: -0.5 },
            ),
            (
                encode_hdt("HC", 1e6),
                CompassError::OutOfRange { heading_deg: 1e6 },
            ),
            (
                encode_hdm("HC", f64::INFINITY),
                CompassError::OutOfRange {
                    heading_deg: f64::INFINITY,
                },
            ),
            (
                "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47".into(),
                CompassError::Unsupported {
                    sentence: "GPGGA".into(),
                },
            ),
            (
                finish("$PSTIX,1,2".into()),
                CompassError::Unsupported {
                    sentence: "PSTIX".into(),
                },
            ),
            // `P` starts a proprietary address (NMEA 0183 §5.3), whatever follows.
            (
                finish("$PAHDG,0.0,,,,".into()),
                CompassError::Unsupported {
                    sentence: "PAHDG".into(),
                },
            ),
            ("HCHDT,116.3,T*2C".into(), malformed("no '$' at start")),
            ("$HCHDT,116.3,T".into(), malformed("no '*' checksum")),
            (
                "$HCHDT,116.3,T*2C0".into(),
                malformed("checksum \"2C0\" is not two hex digits"),
            ),
            (
                "$HCHDT,116.3,T*+C".into(),
                malformed("checksum \"+C\" is not two hex digits"),
            ),
            (
                "$HCHDT,116.3,T*2C*2C".into(),
                malformed("checksum \"2C*2C\" is not two hex digits"),
            ),
            (
                "$HCHDT,116.3,T\u{b0}*2C".into(),
                malformed("non-ascii bytes in a sentence"),
            ),
            (long.clone(), CompassError::TooLong { len: long.len() }),
        ];
        for (line, want) in cases {
            assert_eq!(decode_sentence(line.trim_end()), Err(want), "{line}");
        }
    }

    /// Heading lines from real instruments: a dual-antenna receiver's THS (a Skytraq
    /// PX1172RH), an OxTS INS's PASHR, and the two compasses of an NMEA multiplexer log
    /// (numeric talkers).
    #[test]
    fn real_heading_lines_are_read() {
        let cases = [
            ("$GNTHS,244.28,A*11", HeadingKind::Ths, 244.28, 244.28),
            (
                "$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0*03",
                HeadingKind::Pashr,
                10.51,
                10.51,
            ),
            (
                "$24HDG,182.1,00.0,E,00.0,E*45",
                HeadingKind::Hdg,
                182.1,
                182.1,
            ),
            ("$04HDM,186.5,M*2C", HeadingKind::Hdm, 186.5, 186.5),
        ];
        for (line, kind, heading_deg, true_deg) in cases {
            let s = decode_sentence(line).unwrap_or_else(|e| panic!("{line}: {e}"));
            assert_eq!(s.kind, kind, "{line}");
            assert!((s.heading_deg - heading_deg).abs() < 1e-9, "{line}: {s:?}");
            let t = true_heading_deg(&s, &NO_CORRECTION);
            assert!(close(t, true_deg, 1e-9), "{line}: {t}");
        }
        // Through a reader: the source and how the declination was found; a sentence over
        // NMEA's 82 characters is read and counted apart.
        let long_hdt = encode(&format!("HEHDT,123.4{},T", "0".repeat(70)));
        let mut reader = CompassReader::new(NO_CORRECTION);
        let mut got = Vec::new();
        let text = format!("$24HDG,182.1,00.0,E,00.0,E*45\r\n$04HDM,186.5,M*2C\r\n{long_hdt}");
        reader.push(text.as_bytes(), |r| got.push(r.unwrap()));
        let seen: Vec<_> = got
            .iter()
            .map(|h| (h.source.as_str(), h.declination))
            .collect();
        assert_eq!(
            seen,
            [
                ("24HDG", DeclinationUse::Sentence),
                ("04HDM", DeclinationUse::Missing),
                ("HEHDT", DeclinationUse::NotNeeded)
            ]
        );
        // HDT goes through the nmea crate's f32.
        assert!((got[2].true_deg - 123.4).abs() < 1e-4);
        assert_eq!(reader.stats().long_sentences, 1);
        reader.set_declination(Some(-7.0));
        reader.push(b"$04HDM,186.5,M*2C\r\n", |r| got.push(r.unwrap()));
        assert_eq!(got[3].declination, DeclinationUse::Given);
        assert!((got[3].true_deg - 179.5).abs() < 1e-9);
        // AIS on a multiplexed port is other traffic.
        assert_eq!(
            decode_sentence("!AIVDM,1,1,,A,15RTgt0PAso;90TKcjM8h6g208CQ,0*4A"),
            Err(CompassError::Unsupported {
                sentence: "AIVDM".into()
            })
        );
        // A configured deviation and declination are not added to a true heading.
        let cfg = CompassCorrection {
            deviation_deg: 2.0,
            declination_deg: Some(-3.0),
        };
        let ths = decode_sentence("$GNTHS,244.28,A*11").unwrap();
        assert!(close(true_heading_deg(&ths, &cfg), 244.28, 1e-9));
        // THS modes: autonomous, estimated, manual and simulator carry a heading; V does not.
        for mode in ["A", "E", "M", "S"] {
            let line = finish(format!("$GNTHS,12.5,{mode}"));
            assert!(decode_sentence(line.trim_end()).is_ok(), "{line}");
        }
        for (line, want) in [
            (
                finish("$GNTHS,12.5,V".into()),
                CompassError::NotValid {
                    sentence: "GNTHS".into(),
                    reason: "mode V (not valid)".into(),
                },
            ),
            (
                finish("$GNTHS,,V".into()),
                CompassError::NotValid {
                    sentence: "GNTHS".into(),
                    reason: "mode V (not valid)".into(),
                },
            ),
            (
                finish(
                    "$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,0,0".into(),
                ),
                CompassError::NotValid {
                    sentence: "PASHR".into(),
                    reason: "GNSS quality 0 (no position)".into(),
                },
            ),
            (
                finish("$PASHR,204132.000,,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0".into()),
                CompassError::EmptyHeading {
                    sentence: "PASHR".into(),
                },
            ),
            (
                finish("$GNTHS,12.5,X".into()),
                malformed("GNTHS: mode \"X\" is not A, E, M, S or V"),
            ),
            (
                finish(
                    "$PASHR,204132.000,010.51,M,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0".into(),
                ),
                malformed("PASHR: heading reference \"M\" is not T"),
            ),
            (
                finish("$PASHR,204132.000,010.51,T,+00.39".into()),
                malformed("PASHR: 4 fields, expected 10 or 11"),
            ),
        ] {
            assert_eq!(decode_sentence(line.trim_end()), Err(want), "{line}");
        }
    }

    #[test]
    fn nan_and_malformed_fields_are_rejected() {
        for line in [
            encode_hdt("HC", f64::NAN),
            finish("$HCHDM,nan,M".into()),
            finish("$HCHDG,NaN,,,,".into()),
            finish("$HCHDG,1.0,nan,E,,".into()),
            finish("$HCHDG,1.0,,,inf,W".into()),
            finish("$HCHDG,1.0,1.0,X,,".into()),
            finish("$HCHDG,1.0,1.0,,,".into()),
            finish("$HCHDG,1.0,,,".into()),
            finish("$HCHDG,abc,,,,".into()),
            finish("$HCHDM,1.0,T".into()),
            finish("$HCHDM,1.0".into()),
            finish("$HCHDT,1.0,M".into()),
        ] {
            let got = decode_sentence(line.trim_end());
            assert!(
                matches!(
                    got,
                    Err(CompassError::OutOfRange { .. } | CompassError::Malformed { .. })
                ),
                "{line}: {got:?}"
            );
        }
    }

    #[test]
    fn error_messages() {
        let cases = [
            (
                CompassError::Checksum {
                    calculated: 0x52,
                    found: 0x0A,
                },
                "bad checksum: calculated 52, found 0A",
            ),
            (
                CompassError::TooLong { len: 300 },
                "sentence too long: 300 bytes, limit 256",
            ),
            (
                CompassError::Unsupported {
                    sentence: "GPGGA".into(),
                },
                "GPGGA: not a heading sentence",
            ),
        ];
        for (err, msg) in cases {
            assert_eq!(err.to_string(), msg);
        }
    }

    fn stream() -> String {
        [
            encode_hdg("HC", 123.4, Some(0.0), Some(-7.1)),
            encode_hdm("HC", 123.4),
            encode_hdt("HC", 116.3),
        ]
        .concat()
    }

    fn assert_three_headings(got: &[Result<Heading, CompassError>], stats: &CompassStats) {
        let kinds: Vec<_> = got.iter().map(|r| r.as_ref().map(|h| h.kind)).collect();
        assert_eq!(
            kinds,
            [
                Ok(HeadingKind::Hdg),
                Ok(HeadingKind::Hdm),
                Ok(HeadingKind::Hdt)
            ]
        );
        let want = [116.3, 123.4, 116.3];
        for (r, want) in got.iter().zip(want) {
            let h = r.as_ref().unwrap();
            assert!(close(h.true_deg, want, 1e-4), "{h:?}");
        }
        assert_eq!(
            *stats,
            CompassStats {
                sentences: 3,
                ..CompassStats::default()
            }
        );
    }

    #[test]
    fn reader_any_chunking() {
        let bytes = stream().into_bytes();
        for chunk in [1, 2, 3, 7, bytes.len()] {
            let (got, stats) = read(NO_CORRECTION, bytes.chunks(chunk));
            assert_three_headings(&got, &stats);
        }
        // CR and LF in different chunks, and a line without CR.
        let text = stream();
        let at = text.find('\n').unwrap();
        let (a, b) = text.as_bytes().split_at(at);
        let (got, stats) = read(NO_CORRECTION, [a, b]);
        assert_three_headings(&got, &stats);
        let bare = text.replace("\r\n", "\n");
        let (got, stats) = read(NO_CORRECTION, [bare.as_bytes()]);
        assert_three_headings(&got, &stats);
    }

    #[test]
    fn reader_counts_each_kind_of_failure() {
        let overlong = format!("$GPTXT,{}*00\r\n", "x".repeat(SENTENCE_MAX_LEN));
        let input = [
            "\r\n",                      // blank: ignored
            "$HCHDT,116.3,T*2D\r\n",     // checksum
            &finish("$HCHDT,,T".into()), // empty heading
            &encode_hdm("HC", 400.0),    // out of range
            "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n",
            "no dollar here\r\n",                   // malformed
            &overlong,                              // too long
            "\u{0}\u{ff}junk$HCHDT,116.3,T*2C\r\n", // garbage before '$': fine
            "$HCHDT,11$HCHDT,116.3,T*2C\r\n",       // restarted sentence: fine
        ]
        .concat();
        let (got, stats) = read(NO_CORRECTION, input.as_bytes().chunks(5));
        assert_eq!(
            stats,
            CompassStats {
                sentences: 2,
                checksum_errors: 1,
                bad_heading: 2,
                other_sentences: 1,
                malformed: 2,
                long_sentences: 0,
            }
        );
        assert_eq!(got.len(), 8);
        assert_eq!(
            got[5],
            Err(CompassError::TooLong {
                len: overlong.len() - 2
            })
        );
        assert!(got[6].is_ok() && got[7].is_ok(), "{got:?}");
    }

    #[test]
    fn reader_overlong_then_good_line() {
        for extra in [0, 1, 2, 500] {
            let overlong = format!("${}\r\n", "A".repeat(SENTENCE_MAX_LEN - 1 + extra));
            let input = format!("{overlong}{}", stream());
            for chunk in [1, 64, input.len()] {
                let (got, stats) = read(NO_CORRECTION, input.as_bytes().chunks(chunk));
                if extra == 0 {
                    // Exactly the limit: decoded (and malformed), not too long.
                    assert!(
                        matches!(got[0], Err(CompassError::Malformed { .. })),
                        "{got:?}"
                    );
                } else {
                    let len = SENTENCE_MAX_LEN + extra;
                    assert_eq!(got[0], Err(CompassError::TooLong { len }));
                }
                assert_eq!(stats.malformed, 1);
                // A line at the limit is read, over NMEA's 82 characters.
                assert_eq!(stats.long_sentences, u64::from(extra == 0));
                assert_three_headings(
                    &got[1..],
                    &CompassStats {
                        malformed: 0,
                        long_sentences: 0,
                        ..stats
                    },
                );
            }
        }
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(
            bytes in prop::collection::vec(
                prop_oneof![any::<u8>(), Just(b'$'), Just(b'\n'), Just(b'*'), Just(b',')],
                0..1000,
            ),
            chunk in 1usize..64,
        ) {
            let (got, stats) = read(NO_CORRECTION, bytes.chunks(chunk));
            let counted = stats.sentences + stats.checksum_errors + stats.bad_heading
                + stats.other_sentences + stats.malformed;
            prop_assert_eq!(counted, got.len() as u64);
            for h in got.iter().flatten() {
                prop_assert!((0.0..360.0).contains(&h.true_deg));
            }
        }

        #[test]
        fn arbitrary_lines_never_panic(line in "\\PC{0,120}") {
            let _ = decode_sentence(&line);
        }

        #[test]
        fn encoded_headings_are_recovered(
            cases in prop::collection::vec(
                (0u8..3, "[A-OQ-Z0-9][A-Z0-9]", 0.0f64..360.0,
                 prop::option::of(-30.0f64..30.0), prop::option::of(-30.0f64..30.0)),
                1..20,
            ),
            chunk in 1usize..50,
        ) {
            let declination_deg = -3.2;
            let cfg = CompassCorrection { deviation_deg: 0.7, declination_deg: Some(declination_deg) };
            let mut text = String::new();
            let mut want = Vec::new();
            for (kind, talker, heading_deg, dev, var) in &cases {
                let (line, kind, true_deg) = match kind {
                    0 => (
                        encode_hdg(talker, *heading_deg, *dev, *var),
                        HeadingKind::Hdg,
                        heading_deg + dev.unwrap_or(cfg.deviation_deg)
                            + var.unwrap_or(declination_deg),
                    ),
                    1 => (
                        encode_hdm(talker, *heading_deg),
                        HeadingKind::Hdm,
                        heading_deg + cfg.deviation_deg + declination_deg,
                    ),
                    _ => (encode_hdt(talker, *heading_deg), HeadingKind::Hdt, *heading_deg),
                };
                let s = decode_sentence(line.trim_end())
                    .map_err(|e| TestCaseError::fail(format!("{line}: {e}")))?;
                prop_assert!(close(s.heading_deg, *heading_deg, 0.05 + 1e-4), "{}: {:?}", line, s);
                text.push_str(&line);
                want.push((kind, true_deg));
            }
            let (got, stats) = read(cfg, text.as_bytes().chunks(chunk));
            prop_assert_eq!(stats.sentences, cases.len() as u64);
            prop_assert_eq!(got.len(), want.len());
            for (r, (kind, true_deg)) in got.iter().zip(want) {
                let h = r.as_ref().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(h.kind, kind);
                // One decimal per field: up to three rounded fields for HDG.
                let tol = if kind == HeadingKind::Hdg { 0.15 + 1e-9 } else { 0.05 + 1e-4 };
                prop_assert!(close(h.true_deg, true_deg, tol), "{:?} vs {}", h, true_deg);
            }
        }
    }
}
