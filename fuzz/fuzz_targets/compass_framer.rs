//! Fuzz target: the NMEA compass reader on arbitrary bytes.
//!
//! The first byte picks the configured correction (bits 0-1) and the seed of a second
//! chunking (the rest); the other bytes are the serial stream. Checked: every line that
//! yields a result lands in exactly one counter; the chunking changes nothing; every heading
//! is a true heading in [0, 360); a too-long line is longer than the limit; and
//! `decode_sentence` on the stream as one line (when it is UTF-8) does not panic either.

#![no_main]

use attituded::protocol::compass::{
    CompassCorrection, CompassError, CompassReader, Heading, SENTENCE_MAX_LEN, decode_sentence,
};
use attituded_fuzz::chunks;
use libfuzzer_sys::fuzz_target;

/// Corrections from none to the extremes a configuration may hold.
/// (deviation, declination): none known, and the extremes.
const CORRECTIONS: [(f64, Option<f64>); 4] = [
    (0.0, None),
    (1.5, Some(-7.1)),
    (-180.0, Some(180.0)),
    (180.0, Some(180.0)),
];

fn run<'a>(
    cfg: CompassCorrection,
    pieces: impl IntoIterator<Item = &'a [u8]>,
) -> (Vec<Result<Heading, CompassError>>, CompassReader) {
    let mut reader = CompassReader::new(cfg);
    let mut got = Vec::new();
    for piece in pieces {
        reader.push(piece, |r| got.push(r));
    }
    (got, reader)
}

/// Equal results, a NaN heading equal to itself.
fn same(a: &Result<Heading, CompassError>, b: &Result<Heading, CompassError>) -> bool {
    match (a, b) {
        (Ok(x), Ok(y)) => x.kind == y.kind && x.true_deg.to_bits() == y.true_deg.to_bits(),
        (
            Err(CompassError::OutOfRange { heading_deg: x }),
            Err(CompassError::OutOfRange { heading_deg: y }),
        ) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, stream)) = data.split_first() else {
        return;
    };
    let (deviation_deg, declination_deg) = CORRECTIONS[usize::from(first & 3)];
    let cfg = CompassCorrection {
        deviation_deg,
        declination_deg,
    };
    let (whole, reader) = run(cfg, [stream]);
    let (split, split_reader) = run(cfg, chunks(stream, first >> 2, 16));
    let s = *reader.stats();
    assert_eq!(s, *split_reader.stats());
    assert_eq!(whole.len(), split.len());
    for (a, b) in whole.iter().zip(&split) {
        assert!(same(a, b), "{a:?} vs {b:?}");
    }
    let counted = s.sentences + s.checksum_errors + s.bad_heading + s.other_sentences + s.malformed;
    assert_eq!(counted, whole.len() as u64, "{s:?}");
    assert_eq!(
        s.sentences,
        whole.iter().filter(|r| r.is_ok()).count() as u64
    );
    for r in &whole {
        match r {
            Ok(h) => assert!((0.0..360.0).contains(&h.true_deg), "{h:?}"),
            Err(CompassError::TooLong { len }) => assert!(*len > SENTENCE_MAX_LEN),
            Err(_) => {}
        }
    }
    if let Ok(line) = std::str::from_utf8(stream) {
        if let Ok(s) = decode_sentence(line) {
            assert!((0.0..360.0).contains(&s.heading_deg), "{s:?}");
        }
    }
});
