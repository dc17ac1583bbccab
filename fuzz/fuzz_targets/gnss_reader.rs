//! Fuzz target: the GNSS reader (NMEA sentences and gpsd JSON) on arbitrary bytes.
//!
//! The first byte: bit 0 set makes the target rewrite the two characters after each `*` that
//! follows a `$` on the same line into the right checksum, so that mutated sentences reach the
//! field decoders instead of stopping at the checksum; the other bits seed a second chunking.
//! The other bytes are the stream. Checked: every result lands in exactly one counter and the
//! counters add up; the chunking changes nothing; the reader never holds more than one line;
//! a report's speed and track come only with a valid fix, finite, speed >= 0, track in
//! [0, 360); a too-long line is longer than its limit; and `decode_line` on the stream as one
//! line does not panic either.

#![no_main]

use attituded::protocol::gnss::{
    FixMode, GnssError, GnssReader, GnssReport, LINE_MAX_LEN, decode_line,
};
use attituded_fuzz::chunks;
use libfuzzer_sys::fuzz_target;

fn run<'a>(
    pieces: impl IntoIterator<Item = &'a [u8]>,
) -> (Vec<Result<GnssReport, GnssError>>, GnssReader) {
    let mut reader = GnssReader::new();
    let mut got = Vec::new();
    for piece in pieces {
        reader.push(piece, |r| got.push(r));
        assert!(reader.buffered() <= LINE_MAX_LEN + 1);
    }
    (got, reader)
}

/// Writes the XOR checksum of the bytes between the last `$` and the next `*` over the two
/// bytes after that `*`, on every line.
fn fix_checksums(stream: &mut [u8]) {
    let mut start = None;
    let mut i = 0;
    while i < stream.len() {
        match stream[i] {
            b'\n' => start = None,
            b'$' => start = Some(i + 1),
            b'*' => {
                if let Some(s) = start.take() {
                    let sum = stream[s..i].iter().fold(0u8, |c, b| c ^ b);
                    let hex = format!("{sum:02X}");
                    for (k, h) in hex.bytes().enumerate() {
                        if let Some(b) = stream.get_mut(i + 1 + k) {
                            *b = h;
                        }
                    }
                    i += 2;
                }
            }
            _ => {}
        }
        i += 1;
    }
}

/// The promises of a report.
fn check(r: &GnssReport) {
    let valid = matches!(r.mode, Some(FixMode::Fix2d | FixMode::Fix3d));
    if let Some(v) = r.speed_mps {
        assert!(valid && v.is_finite() && v >= 0.0, "{r:?}");
    }
    if let Some(v) = r.track_deg {
        assert!(valid && (0.0..360.0).contains(&v), "{r:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, stream)) = data.split_first() else {
        return;
    };
    let mut stream = stream.to_vec();
    if first & 1 == 1 {
        fix_checksums(&mut stream);
    }
    let (whole, reader) = run([stream.as_slice()]);
    let (split, split_reader) = run(chunks(&stream, first >> 1, 32));
    let s = *reader.stats();
    assert_eq!(s, *split_reader.stats());
    assert_eq!(whole, split);
    assert_eq!(s.lines(), whole.len() as u64, "{s:?}");
    assert_eq!(s.reports, whole.iter().filter(|r| r.is_ok()).count() as u64);
    for r in &whole {
        match r {
            Ok(r) => check(r),
            Err(GnssError::TooLong { len, limit }) => assert!(len > limit, "{r:?}"),
            Err(_) => {}
        }
    }
    if let Ok(r) = decode_line(&stream) {
        check(&r);
    }
});
