//! Throughput of the wire-format framers (docs/wire-formats.md): KVH frames, NMEA heading lines
//! and GNSS lines pushed as one contiguous buffer through a fresh framer. No I/O.

use std::hint::black_box;

use attituded::protocol::compass::{CompassCorrection, CompassReader, encode_hdg};
use attituded::protocol::gnss::{GnssReader, encode_gga, encode_rmc, encode_vtg};
use attituded::protocol::kvh::{ImuFormat, ImuFrame, KvhFramer, STATUS_ALL_VALID, encode};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// Frames per KVH buffer: 10 s at 1000 Hz.
const KVH_FRAMES: u32 = 10_000;
/// Lines per compass buffer.
const COMPASS_LINES: u32 = 1000;

fn kvh_parse(c: &mut Criterion) {
    let mut bytes = Vec::new();
    for i in 0..KVH_FRAMES {
        let t = i as f32 * 1e-3;
        let frame = ImuFrame {
            gyro: [0.1 * t.sin(), 0.05 * t.cos(), 0.01],
            accel_g: [0.01, -0.02, -1.0],
            status: STATUS_ALL_VALID,
            seq: (i % 128) as u8,
            temperature_c: 30.0,
        };
        encode(&frame, ImuFormat::A, &mut bytes);
    }
    let mut group = c.benchmark_group("kvh_parse");
    group.throughput(Throughput::Elements(u64::from(KVH_FRAMES)));
    group.bench_function("format_a_contiguous", |b| {
        b.iter(|| {
            let mut framer = KvhFramer::new(ImuFormat::A);
            let mut sum = 0.0f32;
            framer.push(black_box(&bytes), |r| {
                if let Ok(f) = r {
                    sum += f.gyro[0];
                }
            });
            assert_eq!(framer.stats().frames, u64::from(KVH_FRAMES));
            black_box(sum)
        })
    });
    group.finish();
}

fn compass_parse(c: &mut Criterion) {
    let text: String = (0..COMPASS_LINES)
        .map(|i| encode_hdg("HC", f64::from(i) * 0.36, Some(0.5), Some(-7.1)))
        .collect();
    let mut group = c.benchmark_group("compass_parse");
    group.throughput(Throughput::Elements(u64::from(COMPASS_LINES)));
    group.bench_function("hdg_lines", |b| {
        b.iter(|| {
            let mut reader = CompassReader::new(CompassCorrection::default());
            let mut sum = 0.0f64;
            reader.push(black_box(text.as_bytes()), |r| {
                if let Ok(h) = r {
                    sum += h.true_deg;
                }
            });
            assert_eq!(reader.stats().sentences, u64::from(COMPASS_LINES));
            black_box(sum)
        })
    });
    group.finish();
}

/// One second of a 5 Hz receiver: RMC, VTG and GGA five times (docs/wire-formats.md §3).
fn gnss_parse(c: &mut Criterion) {
    let text: String = (0..5)
        .flat_map(|i| {
            let (t, speed, track) = (1.8e9 + 0.2 * f64::from(i), 2.5, 10.0 * f64::from(i));
            [
                encode_rmc("GN", t, [43.1, -70.6], speed, track, true),
                encode_vtg("GN", speed, track, true),
                encode_gga("GN", t, [43.1, -70.6], 1, 12, 0.8, 10.0),
            ]
        })
        .collect();
    let mut group = c.benchmark_group("gnss_parse");
    group.throughput(Throughput::Elements(15));
    group.bench_function("rmc_vtg_gga_5hz_1s", |b| {
        b.iter(|| {
            let mut reader = GnssReader::new();
            let mut sum = 0.0f64;
            reader.push(black_box(text.as_bytes()), |r| {
                if let Ok(r) = r {
                    sum += r.speed_mps.unwrap_or(0.0);
                }
            });
            assert_eq!(reader.stats().reports, 15);
            black_box(sum)
        })
    });
    group.finish();
}

criterion_group!(benches, kvh_parse, compass_parse, gnss_parse);
criterion_main!(benches);
