//! The accelerometer's effective noise, learnt from its own innovations: a noise level that
//! adapts to the sea.
//!
//! The filter treats each accelerometer sample's error as white, but on a boat it is mostly
//! wave-correlated (horizontal orbital acceleration, lever-arm and turn residuals), so what
//! matters to the estimate is the error's power at the low frequencies the filter listens to,
//! not its per-sample variance. That power is measured directly: the horizontal innovation
//! (body x, y) is averaged over blocks of `BLOCK_S`, and `T · Var(block mean)` is the power
//! spectral density near 1/T, the same estimate an Allan variance makes. The white-noise
//! variance per sample with that density is `PSD × rate`. For white noise this gives the
//! per-sample variance back; for a wave it gives the small share that survives averaging.
//!
//! The result is held between a floor (what the sensor and the models can never do better
//! than) and a ceiling; the configured start value is used until the first blocks are in. A calm sea then gets a filter that trusts its accelerometer and says so in σ, a rough
//! one a filter that leans on the gyro and a σ that covers the wave's leakage.

use nalgebra::Vector3;

/// Averaging block, s of IMU time.
pub const BLOCK_S: f64 = 10.0;
/// Weight of the newest block in the running mean of squared block means (memory ≈ 5 blocks).
pub const BLOCK_WEIGHT: f64 = 0.2;
/// Blocks before the estimate replaces the ceiling.
pub const WARM_BLOCKS: u32 = 3;
/// The estimate falls by at most this factor a block (a decay over ≈ 30 s), so that a
/// disturbance that comes and goes (a turn the filter was not told of) is not forgotten
/// between two of its visits.
pub const DECAY_PER_BLOCK: f64 = 0.7;
/// Within a block, a partial mean whose estimate passes this many times the current one
/// raises it at once (fast attack); for white noise that happens with probability e⁻⁹.
pub const ATTACK_RATIO: f64 = 9.0;
/// The partial mean is looked at once this much of the block has passed, and every
/// `ATTACK_CHECK_S` after that, s.
pub const ATTACK_CHECK_S: f64 = 1.0;

/// Running estimate of the effective accelerometer variance per sample, (m/s²)².
#[derive(Clone, Debug)]
pub struct AccelNoise {
    floor_var: f64,
    ceiling_var: f64,
    sum: [f64; 2],
    elapsed_s: f64,
    samples: u64,
    mean_sq: f64,
    blocks: u32,
    var: f64,
    next_check_s: f64,
}

impl AccelNoise {
    /// `floor_std`, `start_std` and `ceiling_std` in m/s² (floor ≤ start ≤ ceiling).
    pub fn new(floor_std: f64, start_std: f64, ceiling_std: f64) -> Self {
        let ceiling_var = ceiling_std * ceiling_std;
        let floor_var = (floor_std * floor_std).min(ceiling_var);
        Self {
            floor_var,
            ceiling_var,
            sum: [0.0; 2],
            elapsed_s: 0.0,
            samples: 0,
            mean_sq: 0.0,
            blocks: 0,
            var: (start_std * start_std).clamp(floor_var, ceiling_var),
            next_check_s: ATTACK_CHECK_S,
        }
    }

    /// The effective variance per sample now, (m/s²)².
    #[inline]
    pub fn variance(&self) -> f64 {
        self.var
    }

    /// Feeds one innovation (specific force minus the predicted gravity, body axes) of a
    /// sample `dt_s` long.
    #[inline]
    pub fn push(&mut self, innovation: &Vector3<f64>, dt_s: f64) {
        if !(innovation.x.is_finite() && innovation.y.is_finite()) {
            return;
        }
        self.sum[0] += innovation.x;
        self.sum[1] += innovation.y;
        self.samples += 1;
        self.elapsed_s += dt_s;
        if self.elapsed_s < BLOCK_S {
            if self.elapsed_s >= self.next_check_s {
                self.next_check_s += ATTACK_CHECK_S;
                let n = self.samples as f64;
                let (mx, my) = (self.sum[0] / n, self.sum[1] / n);
                let partial = n * 0.5 * (mx * mx + my * my);
                if self.blocks >= WARM_BLOCKS && partial > ATTACK_RATIO * self.var {
                    self.var = partial.min(self.ceiling_var);
                }
            }
            return;
        }
        let n = self.samples as f64;
        let (mx, my) = (self.sum[0] / n, self.sum[1] / n);
        let sq = 0.5 * (mx * mx + my * my);
        self.mean_sq = if self.blocks == 0 {
            sq
        } else {
            self.mean_sq + BLOCK_WEIGHT * (sq - self.mean_sq)
        };
        self.blocks = self.blocks.saturating_add(1);
        if self.blocks >= WARM_BLOCKS {
            // PSD ≈ T · Var(mean over T); per sample at rate n / T: PSD · n / T = n · Var.
            let psd_var = (n * self.mean_sq).clamp(self.floor_var, self.ceiling_var);
            let slowest = (self.var * DECAY_PER_BLOCK).min(self.ceiling_var);
            self.var = if self.blocks == WARM_BLOCKS {
                psd_var
            } else {
                psd_var.max(slowest)
            };
        }
        self.next_check_s = ATTACK_CHECK_S;
        self.sum = [0.0; 2];
        self.samples = 0;
        self.elapsed_s = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::sim::rng::Rng;

    fn feed(noise: &mut AccelNoise, seconds: f64, mut f: impl FnMut(f64) -> Vector3<f64>) {
        let dt = 0.001;
        let n = (seconds / dt) as usize;
        for k in 0..n {
            noise.push(&f(k as f64 * dt), dt);
        }
    }

    #[test]
    fn white_noise_gives_its_own_variance_back() {
        let mut rng = Rng::new(5);
        let mut a = AccelNoise::new(0.01, 10.0, 10.0);
        assert_eq!(a.variance(), 100.0);
        feed(&mut a, 300.0, |_| {
            Vector3::new(0.3 * rng.normal(), 0.3 * rng.normal(), 0.0)
        });
        let v = a.variance();
        assert!((v.sqrt() - 0.3).abs() < 0.08, "σ {}", v.sqrt());
    }

    #[test]
    fn a_wave_counts_by_what_survives_averaging_less_the_shorter_it_is() {
        // 1.5 m/s² waves: what a 10 s mean keeps of them falls with the period (as the
        // filter's own leakage does), and stays far below a constant offset of that size.
        let sigma = |period_s: f64| {
            let mut a = AccelNoise::new(0.001, 10.0, 1000.0);
            let w = std::f64::consts::TAU / period_s;
            feed(&mut a, 300.0, |t| {
                Vector3::new(1.5 * (w * t).sin(), 1.5 * (w * t + 1.0).cos(), 0.0)
            });
            a.variance().sqrt()
        };
        let (short, long) = (sigma(1.1), sigma(3.3));
        assert!(short < 0.5 * long, "{short} vs {long}");
        let mut offset = AccelNoise::new(0.001, 10.0, 1000.0);
        feed(&mut offset, 300.0, |_| Vector3::new(1.5, 1.5, 0.0));
        assert!(long < 0.2 * offset.variance().sqrt(), "{long}");
    }

    #[test]
    fn held_between_floor_and_ceiling_and_deaf_to_nan() {
        let mut a = AccelNoise::new(0.5, 2.0, 2.0);
        feed(&mut a, 60.0, |_| Vector3::zeros());
        assert_eq!(a.variance(), 0.25);
        feed(&mut a, 60.0, |_| Vector3::new(f64::NAN, 0.0, 0.0));
        assert_eq!(a.variance(), 0.25);
        feed(&mut a, 120.0, |_| Vector3::new(50.0, -50.0, 0.0));
        assert_eq!(a.variance(), 4.0);
    }
}
