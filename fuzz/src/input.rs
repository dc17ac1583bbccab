//! The `pipeline` fuzz target's input format: one settings byte, then records that each
//! carry a chunk of bytes for one of the two serial ports and how far the host clock moved
//! before it arrived.
//!
//! Random bytes almost never hold a frame whose CRC-32 matches, or a sentence whose XOR
//! checksum does, so the framers alone would keep the estimator from ever seeing a value. Two
//! record kinds therefore carry only the body, and the checksum is computed here: the bytes
//! still go through the framers exactly as they would arrive, but a mutated value stays a
//! valid frame. The other two kinds are raw bytes, checked as sent.
//!
//! Layout (every field one byte unless said):
//!
//! - settings: bit 0 format C (else A); bits 1-2 IMU rate 1000, 100, 200 or 50 Hz; bit 3 a
//!   0.1 s start-up window (else 2 s); bit 4 Earth rate (latitude 34.7°); bit 5 a rotated
//!   mounting; bit 6 lever arm and speed; bit 7 a warm-start bias.
//! - record: a tag, bits 0-1 the kind, bits 2-7 the clock advance code (see
//!   [`advance_s`]), then by kind:
//!   - 0, raw IMU bytes: a length, then that many bytes;
//!   - 1, IMU frames: a count n (0 means 1), then n frame bodies of `frame_len - 8` bytes
//!     each (the frame without its 4-byte header and 4-byte CRC), all in one read;
//!   - 2, raw compass bytes: a length, then that many bytes;
//!   - 3, a compass sentence: a length, then the body between `$` and `*`; `$`, `*hh` and
//!     CR LF are added.
//!
//! A record cut short by the end of the input is dropped. The encoder ([`Encoder`]) is used
//! by `examples/fuzz_corpus.rs` to write seeds from the simulator.

use attituded::estimator::{BiasBelief, EstimatorConfig};
use attituded::protocol::compass::CompassCorrection;
use attituded::protocol::kvh::{ImuFormat, crc32_mpeg2};

/// Which port a chunk arrives on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Port {
    Imu,
    Compass,
}

/// One read of one port.
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    /// Host arrival time, s (non-decreasing through the input).
    pub t_s: f64,
    pub port: Port,
    pub bytes: Vec<u8>,
}

/// What the settings byte selects.
#[derive(Clone, Debug)]
pub struct Settings {
    pub format: ImuFormat,
    pub estimator: EstimatorConfig,
    pub correction: CompassCorrection,
    pub warm: Option<BiasBelief>,
}

/// The IMU rates bits 1-2 of the settings byte select, Hz.
pub const RATES_HZ: [f64; 4] = [1000.0, 100.0, 200.0, 50.0];

/// Bits of the settings byte.
pub mod bits {
    pub const FORMAT_C: u8 = 1;
    pub const RATE_SHIFT: u8 = 1;
    pub const SHORT_INIT: u8 = 1 << 3;
    pub const EARTH_RATE: u8 = 1 << 4;
    pub const ROTATED_MOUNT: u8 = 1 << 5;
    pub const LEVER_ARM: u8 = 1 << 6;
    pub const WARM_START: u8 = 1 << 7;
}

/// The settings a settings byte stands for; each passes `EstimatorConfig::validate`.
pub fn settings(byte: u8) -> Settings {
    let format = if byte & bits::FORMAT_C != 0 {
        ImuFormat::C
    } else {
        ImuFormat::A
    };
    let mut e = EstimatorConfig {
        imu_rate_hz: RATES_HZ[usize::from((byte >> bits::RATE_SHIFT) & 3)],
        ..EstimatorConfig::default()
    };
    if byte & bits::SHORT_INIT != 0 {
        e.init_window_s = 0.1;
    }
    if byte & bits::EARTH_RATE != 0 {
        e.latitude_deg = Some(34.7);
    }
    if byte & bits::ROTATED_MOUNT != 0 {
        e.mount_rpy_deg = [2.0, -1.5, 90.0];
    }
    if byte & bits::LEVER_ARM != 0 {
        e.lever_arm_m = [0.5, -0.2, -1.0];
        e.speed_mps = Some(3.0);
    }
    let warm = (byte & bits::WARM_START != 0).then_some(BiasBelief {
        bias_dps: [0.01, -0.02, 0.005],
        std_dps: [0.01; 3],
    });
    Settings {
        format,
        estimator: e,
        correction: CompassCorrection {
            deviation_deg: 1.5,
            declination_deg: Some(-7.1),
        },
        warm,
    }
}

/// Number of clock advance codes (6 bits).
pub const ADVANCE_CODES: u8 = 64;

/// The host clock advance of code `code` (0..64), s: 0-47 ms in 1 ms steps, then 0.1 s to
/// 1.6 s in 0.1 s steps (an outage, a stalled reader).
pub fn advance_s(code: u8) -> f64 {
    let code = code % ADVANCE_CODES;
    if code < 48 {
        f64::from(code) * 1e-3
    } else {
        f64::from(code - 47) * 0.1
    }
}

/// The largest code whose advance is at most `delta_s` (0 for anything below 1 ms).
pub fn code_at_most(delta_s: f64) -> u8 {
    (0..ADVANCE_CODES)
        .rev()
        .find(|&c| advance_s(c) <= delta_s)
        .unwrap_or(0)
}

/// Appends `$body*hh\r\n`.
fn sentence(body: &[u8], out: &mut Vec<u8>) {
    let checksum = body.iter().fold(0u8, |c, b| c ^ b);
    out.push(b'$');
    out.extend_from_slice(body);
    out.extend_from_slice(format!("*{checksum:02X}\r\n").as_bytes());
}

/// Appends one frame: header, `body`, CRC.
fn frame(format: ImuFormat, body: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(&format.header());
    out.extend_from_slice(body);
    let crc = crc32_mpeg2(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// Length of a frame body: the frame without header and CRC.
pub fn body_len(format: ImuFormat) -> usize {
    format.frame_len() - 8
}

/// The settings byte and the chunks of `data`; None for empty input.
pub fn decode(data: &[u8]) -> Option<(u8, Vec<Chunk>)> {
    let (&settings_byte, mut rest) = data.split_first()?;
    let format = settings(settings_byte).format;
    let body = body_len(format);
    let mut chunks = Vec::new();
    let mut t_s = 0.0;
    while let [tag, len, tail @ ..] = rest {
        t_s += advance_s(tag >> 2);
        let len = usize::from(*len);
        let (port, bytes, used) = match tag & 3 {
            0 | 2 => {
                let Some(raw) = tail.get(..len) else { break };
                let port = if tag & 3 == 0 {
                    Port::Imu
                } else {
                    Port::Compass
                };
                (port, raw.to_vec(), len)
            }
            1 => {
                let n = len.max(1);
                let Some(bodies) = tail.get(..n * body) else {
                    break;
                };
                let mut out = Vec::with_capacity(n * format.frame_len());
                for b in bodies.chunks_exact(body) {
                    frame(format, b, &mut out);
                }
                (Port::Imu, out, n * body)
            }
            _ => {
                let Some(b) = tail.get(..len) else { break };
                let mut out = Vec::with_capacity(len + 6);
                sentence(b, &mut out);
                (Port::Compass, out, len)
            }
        };
        chunks.push(Chunk { t_s, port, bytes });
        rest = &tail[used..];
    }
    Some((settings_byte, chunks))
}

/// Writes an input from chunks in time order (the simulator's), as the records that
/// reproduce them: whole valid frames as frame records, whole valid sentences as sentence
/// records, anything else raw. Times are rounded down to the advance codes, the error
/// carried to the next chunk.
pub struct Encoder {
    format: ImuFormat,
    out: Vec<u8>,
    clock_s: f64,
}

impl Encoder {
    pub fn new(settings_byte: u8) -> Self {
        Self {
            format: settings(settings_byte).format,
            out: vec![settings_byte],
            clock_s: 0.0,
        }
    }

    /// The tag for `kind` with the clock moved to within 1 ms before `t_s`: empty raw IMU
    /// records first while one code cannot get there.
    fn tag(&mut self, kind: u8, t_s: f64) -> u8 {
        loop {
            let code = code_at_most(t_s - self.clock_s + 1e-9);
            self.clock_s += advance_s(code);
            if t_s - self.clock_s < 1e-3 {
                return (code << 2) | kind;
            }
            self.out.extend_from_slice(&[code << 2, 0]);
        }
    }

    /// One read of `port` at `t_s`.
    pub fn chunk(&mut self, t_s: f64, port: Port, bytes: &[u8]) {
        match port {
            Port::Imu => {
                if let Some(bodies) = self.valid_frames(bytes) {
                    for group in bodies.chunks(255) {
                        let tag = self.tag(1, t_s);
                        self.out.push(tag);
                        // `chunks(255)` keeps the count within a byte.
                        self.out.push(group.len() as u8);
                        for b in group {
                            self.out.extend_from_slice(b);
                        }
                    }
                } else {
                    self.raw(0, t_s, bytes);
                }
            }
            Port::Compass => match valid_sentence(bytes) {
                Some(body) if body.len() <= 255 => {
                    let tag = self.tag(3, t_s);
                    self.out.push(tag);
                    self.out.push(body.len() as u8);
                    self.out.extend_from_slice(body);
                }
                _ => self.raw(2, t_s, bytes),
            },
        }
    }

    fn raw(&mut self, kind: u8, t_s: f64, bytes: &[u8]) {
        for (i, part) in bytes.chunks(255).enumerate() {
            let tag = self.tag(kind, if i == 0 { t_s } else { self.clock_s });
            self.out.push(tag);
            self.out.push(part.len() as u8);
            self.out.extend_from_slice(part);
        }
    }

    /// The bodies of `bytes` if it is nothing but whole frames with good CRCs.
    fn valid_frames<'a>(&self, bytes: &'a [u8]) -> Option<Vec<&'a [u8]>> {
        let n = self.format.frame_len();
        if bytes.is_empty() || bytes.len() % n != 0 {
            return None;
        }
        bytes
            .chunks_exact(n)
            .map(|f| {
                let crc = u32::from_be_bytes([f[n - 4], f[n - 3], f[n - 2], f[n - 1]]);
                (f[..4] == self.format.header() && crc32_mpeg2(&f[..n - 4]) == crc)
                    .then(|| &f[4..n - 4])
            })
            .collect()
    }

    pub fn finish(self) -> Vec<u8> {
        self.out
    }
}

/// The body of `bytes` if it is exactly `$body*hh\r\n` with a good checksum.
fn valid_sentence(bytes: &[u8]) -> Option<&[u8]> {
    let inner = bytes.strip_prefix(b"$")?.strip_suffix(b"\r\n")?;
    let (body, star_hex) = inner.split_at(inner.len().checked_sub(3)?);
    let mut expect = Vec::new();
    sentence(body, &mut expect);
    (star_hex[0] == b'*' && expect == bytes).then_some(body)
}
