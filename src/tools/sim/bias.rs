//! Gyro bias instability: the true bias's wander about its configured constant, as a rate
//! random walk plus a first-order Gauss-Markov process, drawn on a knot grid from the
//! simulator's own random stream and linearly interpolated, so the IMU samples and the truth
//! rows read the same bias at any instant.

use super::rng::Rng;

/// Spacing of the knots, s (bias instability has correlation times of tens of seconds and
/// more, so a tenth of a second loses nothing).
pub const KNOT_S: f64 = 0.1;

/// The wander of the three gyro biases over a trial, deg/s.
#[derive(Clone, Debug, Default)]
pub struct BiasDrift {
    /// Per knot, the drift of each axis, deg/s; empty when there is no instability.
    knots: Vec<[f64; 3]>,
}

impl BiasDrift {
    /// A drift over `duration_s` with rate random walk `rw_dps_rt_s` (deg/s per √s) and a
    /// Gauss-Markov part of steady-state σ `gm_dps` and correlation time `tau_s`. Both start
    /// at zero. With both zero the drift is exactly zero and `rng` is not touched.
    pub fn new(rng: &mut Rng, duration_s: f64, rw_dps_rt_s: f64, gm_dps: f64, tau_s: f64) -> Self {
        if rw_dps_rt_s <= 0.0 && gm_dps <= 0.0 {
            return Self::default();
        }
        let n = (duration_s.max(0.0) / KNOT_S).ceil() as usize + 2;
        let rw_step = rw_dps_rt_s * KNOT_S.sqrt();
        let phi = if tau_s > 0.0 {
            (-KNOT_S / tau_s).exp()
        } else {
            0.0
        };
        let gm_step = gm_dps * (1.0 - phi * phi).sqrt();
        let (mut rw, mut gm) = ([0.0f64; 3], [0.0f64; 3]);
        let mut knots = Vec::with_capacity(n);
        for _ in 0..n {
            knots.push(std::array::from_fn(|i| rw[i] + gm[i]));
            for i in 0..3 {
                rw[i] += rw_step * rng.normal();
                gm[i] = phi * gm[i] + gm_step * rng.normal();
            }
        }
        Self { knots }
    }

    pub fn is_zero(&self) -> bool {
        self.knots.is_empty()
    }

    /// Drift at `t_s`, deg/s (held at the ends).
    pub fn at(&self, t_s: f64) -> [f64; 3] {
        let Some(last) = self.knots.last() else {
            return [0.0; 3];
        };
        let x = (t_s / KNOT_S).max(0.0);
        let k = x.floor() as usize;
        if k + 1 >= self.knots.len() {
            return *last;
        }
        let u = x - k as f64;
        let (a, b) = (self.knots[k], self.knots[k + 1]);
        std::array::from_fn(|i| a[i] + u * (b[i] - a[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Per-axis spread of the drift at `t` over `seeds` trials.
    fn spread_at(t: f64, seeds: u64, rw: f64, gm: f64, tau: f64) -> [f64; 3] {
        let mut sq = [0.0; 3];
        for seed in 0..seeds {
            let d = BiasDrift::new(&mut Rng::new(seed), t + 1.0, rw, gm, tau);
            let v = d.at(t);
            for i in 0..3 {
                sq[i] += v[i] * v[i];
            }
        }
        sq.map(|s| (s / seeds as f64).sqrt())
    }

    #[test]
    fn random_walk_grows_as_sigma_root_t() {
        let rw = 1e-3;
        for t in [10.0, 100.0] {
            let want = rw * f64::sqrt(t);
            for (axis, got) in spread_at(t, 400, rw, 0.0, 1.0).iter().enumerate() {
                assert!(
                    (got / want - 1.0).abs() < 0.12,
                    "t {t} axis {axis}: {got} vs σ√t {want}"
                );
            }
        }
    }

    #[test]
    fn gauss_markov_settles_at_its_sigma_and_starts_at_zero() {
        let (gm, tau) = (0.01, 20.0);
        // After 10 τ the process is in its steady state: spread σ.
        for got in spread_at(200.0, 400, 0.0, gm, tau) {
            assert!((got / gm - 1.0).abs() < 0.12, "{got} vs {gm}");
        }
        // After τ/2 it has grown to σ √(1 − e^(−1)).
        let want = gm * (1.0 - (-1.0f64).exp()).sqrt();
        for got in spread_at(10.0, 400, 0.0, gm, tau) {
            assert!((got / want - 1.0).abs() < 0.12, "{got} vs {want}");
        }
        let d = BiasDrift::new(&mut Rng::new(1), 10.0, 0.0, gm, tau);
        assert_eq!(d.at(0.0), [0.0; 3]);
    }

    #[test]
    fn zero_instability_is_exactly_zero_and_draws_nothing() {
        let mut rng = Rng::new(5);
        let d = BiasDrift::new(&mut rng, 100.0, 0.0, 0.0, 10.0);
        assert!(d.is_zero());
        assert_eq!(d.at(50.0), [0.0; 3]);
        assert_eq!(rng.next_u64(), Rng::new(5).next_u64());
    }

    #[test]
    fn interpolates_between_knots_and_holds_at_the_end() {
        let d = BiasDrift::new(&mut Rng::new(2), 1.0, 1e-2, 0.0, 1.0);
        let (a, b, m) = (d.at(0.3), d.at(0.4), d.at(0.35));
        for i in 0..3 {
            assert!((m[i] - 0.5 * (a[i] + b[i])).abs() < 1e-15);
        }
        assert_eq!(d.at(50.0), d.at(60.0));
    }
}
