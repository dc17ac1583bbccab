//! Writes the seed corpora of the cargo-fuzz targets (`fuzz/`) from the simulator:
//! `cargo run --release --example fuzz_corpus -- fuzz/corpus` (what `scripts/fuzz.sh` runs).
//!
//! Short simulated trials, clean and with the simulator's faults, as the targets read them:
//! `kvh_framer/` and `compass_framer/` get a port's raw bytes behind the target's first byte,
//! `pipeline/` gets both ports in the record format of `fuzz/src/input.rs` with settings that
//! match the trial; `gnss_reader/` gets lines from the GNSS encoders and gpsd-style JSON. The
//! files are rewritten each run (same names, same bytes: the simulator is seeded); libFuzzer's
//! own finds in the same directories are left alone.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use attituded::pipeline::{Event, Pipeline};
use attituded::protocol::kvh::ImuFormat;
use attituded::tools::sim::{
    CompassSentence, GyroClass, GyroSpike, SeaState, SimConfig, SimEvent, Simulator,
};

// Shared with the fuzz targets.
#[path = "../fuzz/src/input.rs"]
mod input;

use input::{Encoder, Port, bits};

/// A trial and the settings byte of the pipeline target that matches it.
struct Trial {
    name: &'static str,
    cfg: SimConfig,
    settings: u8,
}

fn rate_bits(rate_hz: f64) -> u8 {
    let i = input::RATES_HZ
        .iter()
        .position(|r| *r == rate_hz)
        .unwrap_or(0);
    (i as u8) << bits::RATE_SHIFT
}

/// The settings byte for `cfg`: its format, rate, Earth rate, mounting and lever arm.
fn matching_settings(cfg: &SimConfig, extra: u8) -> u8 {
    let mut b = rate_bits(cfg.imu_rate_hz) | extra;
    if cfg.imu_format == ImuFormat::C {
        b |= bits::FORMAT_C;
    }
    if cfg.latitude_deg.is_some() {
        b |= bits::EARTH_RATE;
    }
    if cfg.mount_rpy_deg != [0.0; 3] {
        b |= bits::ROTATED_MOUNT;
    }
    if cfg.lever_arm_m != [0.0; 3] {
        b |= bits::LEVER_ARM;
    }
    b
}

fn trials() -> Vec<Trial> {
    let mut out = Vec::new();
    let mut add = |name, cfg: SimConfig, extra| {
        let settings = matching_settings(&cfg, extra);
        out.push(Trial {
            name,
            cfg,
            settings,
        });
    };
    // The default trial (docs/source-report.md §3.7) at 100 Hz: the filter starts after 0.1 s.
    add(
        "seed-a-100hz-hdg",
        SimConfig {
            duration_s: 2.0,
            imu_rate_hz: 100.0,
            ..SimConfig::default()
        },
        bits::SHORT_INIT,
    );
    // A rough sea in format C with every fault on the links.
    let mut rough = SeaState::Rough.config();
    rough.duration_s = 2.0;
    rough.imu_rate_hz = 100.0;
    rough.imu_format = ImuFormat::C;
    rough.compass_sentence = CompassSentence::Hdt;
    rough.faults.corrupt_prob = 0.05;
    rough.faults.lost_frame_prob = 0.05;
    rough.faults.garbage_every_s = Some(0.4);
    add("rough-c-100hz-hdt-faults", rough, bits::SHORT_INIT);
    // A MEMS gyro at 200 Hz, HDM, an IMU outage and an absurd gyro spike; warm start.
    let mut mems = SimConfig {
        duration_s: 2.5,
        imu_rate_hz: 200.0,
        compass_sentence: CompassSentence::Hdm,
        latitude_deg: None,
        ..SimConfig::default()
    };
    GyroClass::Mems.apply(&mut mems);
    mems.faults.imu_outage = Some((1.2, 60));
    mems.faults.gyro_spike = Some(GyroSpike {
        start_s: 2.0,
        frames: 3,
        axis: 1,
        rate_rps: 1e38,
    });
    add(
        "mems-200hz-hdm-outage-spike",
        mems,
        bits::SHORT_INIT | bits::WARM_START,
    );
    // 50 Hz with the mounting and lever arm the settings byte describes, and a compass
    // dropout.
    let mut lever = SimConfig {
        duration_s: 4.0,
        imu_rate_hz: 50.0,
        mount_rpy_deg: [2.0, -1.5, 90.0],
        lever_arm_m: [0.5, -0.2, -1.0],
        speed_mps: 3.0,
        ..SimConfig::default()
    };
    lever.faults.compass_dropout = Some((1.5, 1.0));
    add("lever-50hz-dropout", lever, bits::SHORT_INIT);
    // The unit's own 1000 Hz and the default 2 s start-up: the clock and the start-up window.
    add(
        "a-1000hz-startup",
        SimConfig {
            duration_s: 0.3,
            ..SimConfig::default()
        },
        0,
    );
    out
}

/// The chunks of the trial `cfg`: (arrival s, port, bytes).
fn simulate(cfg: SimConfig) -> Vec<(f64, Port, Vec<u8>)> {
    Simulator::new(cfg)
        .filter_map(|ev| match ev {
            SimEvent::Chunk(c) => {
                // The pipeline fuzz input has no GNSS port (its own fuzz target reads it).
                let port = match c.port {
                    attituded::tools::sim::Port::Imu => Port::Imu,
                    attituded::tools::sim::Port::Compass => Port::Compass,
                    attituded::tools::sim::Port::Gnss => return None,
                };
                Some((c.t_s, port, c.bytes))
            }
            SimEvent::Truth(_) => None,
        })
        .collect()
}

/// A port's raw bytes behind `first`: the last whole chunks that fit in `max` bytes (the
/// simulator's faults start after the first second).
fn raw(first: u8, chunks: &[(f64, Port, Vec<u8>)], port: Port, max: usize) -> Vec<u8> {
    let mut tail: Vec<&[u8]> = Vec::new();
    let mut len = 0;
    for (_, _, bytes) in chunks.iter().rev().filter(|c| c.1 == port) {
        if len + bytes.len() > max {
            break;
        }
        len += bytes.len();
        tail.push(bytes);
    }
    let mut out = vec![first];
    for bytes in tail.iter().rev() {
        out.extend_from_slice(bytes);
    }
    out
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(name);
    std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    println!("{:>6} bytes  {}", bytes.len(), path.display());
    Ok(())
}

fn main() -> Result<()> {
    let root = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("fuzz/corpus"), PathBuf::from);
    for trial in trials() {
        trial
            .cfg
            .validate()
            .map_err(|e| anyhow::anyhow!("{}: {e}", trial.name))?;
        let chunks = simulate(trial.cfg.clone());
        let mut enc = Encoder::new(trial.settings);
        for (t_s, port, bytes) in &chunks {
            enc.chunk(*t_s, *port, bytes);
        }
        let seed = enc.finish();
        check_round_trip(trial.name, &seed, &chunks)?;
        write(&root.join("pipeline"), trial.name, &seed)?;
        let (frames, estimates) = run_pipeline(&seed);
        println!("        {frames} frames, {estimates} with an estimate");
        anyhow::ensure!(
            trial.settings & bits::SHORT_INIT == 0 || estimates > frames / 2,
            "{}: the filter did not start",
            trial.name
        );
        // Format in bit 0, a chunking seed in the rest.
        let format_bit = u8::from(trial.cfg.imu_format == ImuFormat::C);
        let kvh = raw(0x2A | format_bit, &chunks, Port::Imu, 4096);
        write(&root.join("kvh_framer"), trial.name, &kvh)?;
        // 10 lines a second: a longer trial for 1 KiB of them (longer seeds only slow the
        // reader's target down).
        let long = simulate(SimConfig {
            duration_s: 10.0,
            ..trial.cfg.clone()
        });
        let compass = raw(0x15, &long, Port::Compass, 1024);
        write(&root.join("compass_framer"), trial.name, &compass)?;
    }
    gnss_seeds(&root.join("gnss_reader"))
}

/// Seeds of `gnss_reader` from the GNSS encoders: 2 s of RMC, VTG and GGA at 5 Hz with a
/// ZDA a second and a no-fix stretch, and gpsd's JSON reports. The first byte (0x01) has the
/// target recompute checksums after mutation.
fn gnss_seeds(dir: &Path) -> Result<()> {
    use attituded::protocol::gnss::{encode_gga, encode_rmc, encode_vtg, encode_zda};
    let t0 = 1_797_490_800.0; // 2026-12-17T07:00:00Z
    let pos = [43.123456, -70.654321];
    let mut nmea = String::from("\u{1}");
    for i in 0..10 {
        let t = t0 + f64::from(i) * 0.2;
        let valid = !(5..8).contains(&i);
        let (speed, track) = (2.5 + 0.1 * f64::from(i), 10.0 * f64::from(i));
        nmea += &encode_rmc("GP", t, pos, speed, track, valid);
        nmea += &encode_vtg("GP", speed, track, valid);
        nmea += &encode_gga("GN", t, pos, u8::from(valid), 8, 0.9, 12.3);
        if i % 5 == 0 {
            nmea += &encode_zda("GP", t);
        }
    }
    write(dir, "nmea-5hz", nmea.as_bytes())?;
    let json = concat!(
        "\u{1}",
        r#"{"class":"VERSION","release":"3.22","rev":"3.22","proto_major":3,"proto_minor":14}"#,
        "\n",
        r#"{"class":"TPV","mode":3,"time":"2026-12-17T07:00:02.200Z","track":50.0,"speed":2.6,"climb":0.0,"eps":102.85}"#,
        "\n",
        r#"{"class":"TPV","mode":1,"time":"2026-12-17T07:00:03.000Z"}"#,
        "\n",
        r#"{"class":"SKY","hdop":0.9,"uSat":2,"satellites":[{"PRN":4,"used":true},{"PRN":5,"used":false}]}"#,
        "\n",
        r#"{"class":"ERROR","message":"Unrecognized request"}"#,
        "\n",
    );
    write(dir, "gpsd-json", json.as_bytes())
}

/// Frames through the pipeline and how many had an estimate, for the seed `seed`.
fn run_pipeline(seed: &[u8]) -> (u64, u64) {
    let Some((settings, chunks)) = input::decode(seed) else {
        return (0, 0);
    };
    let s = input::settings(settings);
    let mut p = Pipeline::new(s.format, s.correction, s.estimator);
    if let Some(b) = s.warm {
        p.estimator.warm_start(b);
    }
    let (mut frames, mut estimates) = (0, 0);
    let mut on = |e: Event<'_>| {
        if let Event::Frame(est) = e {
            frames += 1;
            estimates += u64::from(est.estimate().is_some());
        }
    };
    for c in &chunks {
        match c.port {
            Port::Imu => p.imu_bytes(&c.bytes, c.t_s, &mut on),
            Port::Compass => p.compass_bytes(&c.bytes, c.t_s, &mut on),
        }
    }
    (frames, estimates)
}

/// The seed decodes to the trial's bytes, each chunk within 1 ms of its time.
fn check_round_trip(name: &str, seed: &[u8], chunks: &[(f64, Port, Vec<u8>)]) -> Result<()> {
    let (settings, decoded) = input::decode(seed).context("empty seed")?;
    let (mut imu, mut compass) = (Vec::new(), Vec::new());
    for c in &decoded {
        match c.port {
            Port::Imu => imu.extend_from_slice(&c.bytes),
            Port::Compass => compass.extend_from_slice(&c.bytes),
        }
    }
    let want = |port| {
        chunks
            .iter()
            .filter(|c| c.1 == port)
            .flat_map(|c| c.2.iter().copied())
            .collect::<Vec<u8>>()
    };
    // Empty records only move the clock.
    let decoded: Vec<_> = decoded.iter().filter(|d| !d.bytes.is_empty()).collect();
    let sent: Vec<_> = chunks.iter().filter(|c| !c.2.is_empty()).collect();
    let late = decoded
        .iter()
        .zip(&sent)
        .map(|(d, c)| (c.0 - d.t_s).abs())
        .fold(0.0, f64::max);
    let ok = settings == seed[0]
        && decoded.len() == sent.len()
        && imu == want(Port::Imu)
        && compass == want(Port::Compass)
        && late < 1e-3 + 1e-9;
    anyhow::ensure!(
        ok,
        "{name}: the seed does not decode to the trial ({late} s)"
    );
    Ok(())
}
