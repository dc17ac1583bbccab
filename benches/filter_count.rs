//! Instruction count of `filter_step` (predict + accelerometer update), repeatable whatever
//! else the machine does: run under callgrind twice, with `FILTER_STEPS` = 0 and = N, and
//! divide the difference by N (`scripts/count-filter-step.sh` does that).

use std::hint::black_box;

use attituded::filter::{Ekf, NoiseParams};
use nalgebra::Vector3;

const G: f64 = 9.80665;

fn main() {
    let steps: u32 = std::env::var("FILTER_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    let noise = NoiseParams::default();
    let mut ekf = Ekf::new(Vector3::new(0.05, -0.02, 1.0), Vector3::zeros(), &noise);
    let accel = Vector3::new(-0.2, 0.5, -9.79);
    let var = noise.accel_variance(0.0, 0.1);
    for k in 0..10_000u32 + steps {
        let s = if k & 1 == 0 { 1.0 } else { -1.0 };
        let w = Vector3::new(0.1 * s, -0.05, 0.02);
        ekf.predict(black_box(&w), black_box(0.001));
        black_box(ekf.update_accel(black_box(&accel), [true; 3], var, G, noise.accel_gate_chi2));
    }
    black_box(ekf.attitude());
}
