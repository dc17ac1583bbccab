//! Filter benchmarks: `filter_step` is one IMU sample at steady state (predict plus the
//! accelerometer update), `estimator_frame` the whole per-frame path of the estimator
//! (clock, units, Earth rate, compensation, the default filter: the inertial navigator),
//! `estimator_frame_report` the same with the report's EKF and its learnt noise, and `replay` the offline
//! replay of an in-memory 60 s simulated capture (frames/s).

use criterion::{Criterion, Throughput, black_box, criterion_group, criterion_main};
use nalgebra::Vector3;

use attituded::estimator::{Estimator, EstimatorConfig, FilterKind};
use attituded::filter::{Ekf, NoiseParams};
use attituded::pipeline::Pipeline;
use attituded::protocol::compass::CompassCorrection;
use attituded::protocol::kvh::{ImuFormat, ImuFrame, STATUS_ALL_VALID};
use attituded::replay;
use attituded::stream::capture::Capture;
use attituded::tools::sim::{SimConfig, Simulator};

const G: f64 = 9.80665;

fn filter_step(c: &mut Criterion) {
    let noise = NoiseParams::default();
    let mut ekf = Ekf::new(Vector3::new(0.05, -0.02, 1.0), Vector3::zeros(), &noise);
    // Warm up to steady state on a gently rocking input.
    let gyro = Vector3::new(0.1, -0.05, 0.02);
    let accel = Vector3::new(-0.2, 0.5, -9.79);
    let var = noise.accel_variance(0.0, 0.1);
    for _ in 0..10_000 {
        ekf.predict(&gyro, 0.001);
        ekf.update_accel(&accel, [true; 3], var, G, f64::INFINITY);
    }
    let mut k = 0u32;
    c.bench_function("filter_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = if k & 1 == 0 { 1.0 } else { -1.0 };
            let w = Vector3::new(0.1 * s, -0.05, 0.02);
            ekf.predict(black_box(&w), black_box(0.001));
            black_box(ekf.update_accel(black_box(&accel), [true; 3], var, G, noise.accel_gate_chi2))
        })
    });
}

fn estimator_frame(c: &mut Criterion) {
    frame_with(c, "estimator_frame", FilterKind::default());
}

fn estimator_frame_report(c: &mut Criterion) {
    frame_with(c, "estimator_frame_report", FilterKind::Report);
}

/// One estimator frame at steady state with `filter`, benchmarked as `name`.
fn frame_with(c: &mut Criterion, name: &str, filter: FilterKind) {
    let cfg = EstimatorConfig {
        latitude_deg: Some(34.7),
        lever_arm_m: [0.4, 0.0, -0.3],
        speed_mps: Some(1.5),
        filter,
        ..EstimatorConfig::default()
    };
    let mut est = Estimator::new(cfg);
    let mut frame = ImuFrame {
        gyro: [0.01, -0.02, 0.03],
        accel_g: [0.0, 0.0, -1.0],
        status: STATUS_ALL_VALID,
        seq: 0,
        temperature_c: 30.0,
    };
    let mut t = 0.0;
    let mut step = |est: &mut Estimator| {
        frame.seq = (frame.seq + 1) & 0x7F;
        t += 0.001;
        est.on_imu(&frame.sample(), t);
    };
    for k in 0..5_000 {
        step(&mut est);
        if k % 100 == 0 {
            est.on_heading(10.0);
        }
    }
    c.bench_function(name, |b| b.iter(|| step(black_box(&mut est))));
}

fn replay_throughput(c: &mut Criterion) {
    let sim_cfg = SimConfig {
        duration_s: 60.0,
        ..SimConfig::default()
    };
    let capture = Capture::from_events(Simulator::new(sim_cfg.clone()));
    let frames = capture
        .timeline
        .iter()
        .filter(|r| r.port == attituded::stream::Port::Imu)
        .count();
    let cfg = EstimatorConfig {
        latitude_deg: sim_cfg.latitude_deg,
        lever_arm_m: sim_cfg.lever_arm_m,
        speed_mps: Some(sim_cfg.speed_mps),
        ..EstimatorConfig::default()
    };
    let mut g = c.benchmark_group("replay");
    g.throughput(Throughput::Elements(frames as u64));
    g.sample_size(10);
    g.bench_function("sim_60s_1000hz", |b| {
        b.iter(|| {
            let p = Pipeline::new(ImuFormat::A, CompassCorrection::default(), cfg.clone());
            black_box(replay::run(&capture, p, 100.0).frames)
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    filter_step,
    estimator_frame,
    estimator_frame_report,
    replay_throughput
);
criterion_main!(benches);
