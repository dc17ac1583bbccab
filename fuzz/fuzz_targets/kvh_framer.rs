//! Fuzz target: the KVH framer on arbitrary bytes.
//!
//! The first byte picks the format (bit 0) and the seed of a second chunking (the rest);
//! the other bytes are the serial stream. Checked: every byte is accounted for (frames ×
//! frame length + garbage + held = pushed) after every push; less than a frame is ever held;
//! the chunking changes nothing (frames, errors and counters as with one push, bytes held
//! counted with the garbage); a frame with a NaN or infinite field has that field's valid
//! bit cleared; a frame with all fields finite encodes back to bytes that follow the
//! previous frame in the stream.

#![no_main]

use attituded::protocol::kvh::{FrameError, ImuFormat, ImuFrame, KvhFramer, encode};
use attituded_fuzz::chunks;
use libfuzzer_sys::fuzz_target;

/// A frame as bits, so that frames with NaN fields compare equal to themselves.
fn bits(r: &Result<ImuFrame, FrameError>) -> Result<([u32; 7], u8, u8), FrameError> {
    r.clone().map(|f| {
        let mut v = [0; 7];
        for (slot, x) in v.iter_mut().zip(f.gyro.iter().chain(&f.accel_g)) {
            *slot = x.to_bits();
        }
        v[6] = f.temperature_c.to_bits();
        (v, f.status, f.seq)
    })
}

fn run<'a>(
    format: ImuFormat,
    pieces: impl IntoIterator<Item = &'a [u8]>,
) -> (Vec<Result<ImuFrame, FrameError>>, KvhFramer) {
    let mut framer = KvhFramer::new(format);
    let mut got = Vec::new();
    let mut pushed = 0u64;
    for piece in pieces {
        framer.push(piece, |r| got.push(r));
        pushed += piece.len() as u64;
        let s = framer.stats();
        let held = framer.buffered() as u64;
        assert!(held < format.frame_len() as u64);
        assert_eq!(
            s.frames * format.frame_len() as u64 + s.garbage_bytes + held,
            pushed,
            "{s:?}, {held} held"
        );
    }
    (got, framer)
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, stream)) = data.split_first() else {
        return;
    };
    let format = if first & 1 == 0 {
        ImuFormat::A
    } else {
        ImuFormat::C
    };
    let (whole, framer) = run(format, [stream]);
    let (split, split_framer) = run(format, chunks(stream, first >> 1, format.frame_len()));
    let s = *framer.stats();
    let t = *split_framer.stats();
    assert_eq!(
        (s.frames, s.crc_errors, s.non_finite),
        (t.frames, t.crc_errors, t.non_finite)
    );
    // A held header prefix is judged once a frame length is in, so at the end of a chunking
    // up to a frame length of garbage may still be held: garbage + held is what must agree.
    assert_eq!(
        s.garbage_bytes + framer.buffered() as u64,
        t.garbage_bytes + split_framer.buffered() as u64
    );
    assert_eq!(
        whole.iter().map(bits).collect::<Vec<_>>(),
        split.iter().map(bits).collect::<Vec<_>>()
    );
    let oks: Vec<ImuFrame> = whole.iter().filter_map(|r| r.clone().ok()).collect();
    assert_eq!(oks.len() as u64, s.frames);
    assert_eq!((whole.len() - oks.len()) as u64, s.crc_errors);
    assert!(s.non_finite <= s.frames);
    let mut non_finite = 0;
    // Where the next frame may start: frames come in stream order and never overlap.
    let mut cursor = 0;
    for f in &oks {
        let mut finite = f.temperature_c.is_finite();
        for axis in 0..3 {
            if !f.gyro[axis].is_finite() {
                assert!(!f.gyro_valid(axis), "{f:?}");
                finite = false;
            }
            if !f.accel_g[axis].is_finite() {
                assert!(!f.accel_valid(axis), "{f:?}");
                finite = false;
            }
        }
        if f.gyro.iter().chain(&f.accel_g).any(|v| !v.is_finite()) {
            non_finite += 1;
        }
        if finite {
            let mut bytes = Vec::new();
            encode(f, format, &mut bytes);
            let at = stream[cursor..]
                .windows(bytes.len())
                .position(|w| w == bytes)
                .unwrap_or_else(|| panic!("{f:?} is not in the stream after byte {cursor}"));
            cursor += at + bytes.len();
        }
    }
    assert_eq!(non_finite, s.non_finite);
});
