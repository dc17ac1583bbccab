//! Delayed heave (docs/model.md §15.4): a fixed-lag Rauch–Tung–Striebel smoother behind the
//! wave-model Kalman filter (`wave_kf.rs`). Each filter step leaves its posterior and the gain
//! of the step after it; every `BATCH_S` of filter time one backward pass runs from the newest
//! posterior over the steps not yet given out, and gives out the heave of every step that has
//! at least `delay_s − BATCH_S` of future behind it. Heave at `t − delay_s` is then always
//! ready at `t`. A heave is given out only where the real-time heave was valid at its step.
//! Pure: no I/O, no clock.

use std::collections::VecDeque;

use nalgebra::{Matrix4, Vector4};

/// How often the backward pass runs, s of filter time: the smoothed heave has at least
/// `delay_s − BATCH_S` of the future in it.
pub const BATCH_S: f64 = 10.0;

/// One filter step as the backward pass needs it: x_s(k) = x(k) + C(k) (x_s(k+1) − x⁻(k+1)).
#[derive(Clone, Debug)]
struct Step {
    t: f64,
    /// The step's posterior state.
    x: Vector4<f64>,
    /// The next step's prediction.
    x_next_prior: Vector4<f64>,
    /// C = P Φᵀ (P⁻ of the next step)⁻¹.
    c: Matrix4<f64>,
    valid: bool,
}

/// The newest posterior, waiting for the next prediction.
#[derive(Clone, Debug)]
struct Head {
    t: f64,
    x: Vector4<f64>,
    p: Matrix4<f64>,
    valid: bool,
}

/// A fixed-lag smoother of the wave model's heave.
#[derive(Clone, Debug)]
pub struct FixedLagSmoother {
    delay_s: f64,
    steps: VecDeque<Step>,
    head: Option<Head>,
    /// Filter time of the last backward pass.
    last_pass_s: Option<f64>,
    /// Smoothed (time, heave, valid), oldest first, not yet passed by the delayed time.
    out: VecDeque<(f64, f64, bool)>,
}

impl FixedLagSmoother {
    /// A smoother whose heave is asked for `delay_s` (> `BATCH_S`) behind the newest step.
    pub fn new(delay_s: f64) -> Self {
        Self {
            delay_s,
            steps: VecDeque::new(),
            head: None,
            last_pass_s: None,
            out: VecDeque::new(),
        }
    }

    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Forgets everything (the filter restarted).
    pub fn clear(&mut self) {
        self.steps.clear();
        self.head = None;
        self.last_pass_s = None;
        self.out.clear();
    }

    /// The filter predicted its next step with `phi` to `x_prior`, `p_prior`.
    pub fn predicted(
        &mut self,
        phi: &Matrix4<f64>,
        x_prior: &Vector4<f64>,
        p_prior: &Matrix4<f64>,
    ) {
        let Some(head) = self.head.take() else {
            return;
        };
        // C = P Φᵀ P⁻⁻¹: P⁻ C ᵀ = Φ P (both symmetric).
        let Some(chol) = p_prior.cholesky() else {
            // A prior that is not positive definite cannot carry the pass across: start over.
            self.clear();
            return;
        };
        let c = chol.solve(&(phi * head.p)).transpose();
        self.steps.push_back(Step {
            t: head.t,
            x: head.x,
            x_next_prior: *x_prior,
            c,
            valid: head.valid,
        });
    }

    /// The filter's posterior at filter time `t`, and whether the real-time heave was valid.
    pub fn updated(&mut self, t: f64, x: &Vector4<f64>, p: &Matrix4<f64>, valid: bool) {
        self.head = Some(Head {
            t,
            x: *x,
            p: *p,
            valid,
        });
        let due = self.last_pass_s.is_none_or(|last| t - last >= BATCH_S);
        if due {
            self.last_pass_s = Some(t);
            self.pass(t, *x);
        }
    }

    /// The backward pass from the newest posterior `x` at `t`: gives out the steps at least
    /// `delay_s − BATCH_S` old, and keeps only those younger.
    fn pass(&mut self, t: f64, x: Vector4<f64>) {
        let ready_until = t - (self.delay_s - BATCH_S);
        let mut xs = x;
        let mut ready = Vec::new();
        for s in self.steps.iter().rev() {
            xs = s.x + s.c * (xs - s.x_next_prior);
            if s.t <= ready_until {
                ready.push((s.t, xs[0], s.valid));
            }
        }
        self.out.extend(ready.into_iter().rev());
        while self.steps.front().is_some_and(|s| s.t <= ready_until) {
            self.steps.pop_front();
        }
    }

    /// The smoothed heave at filter time `t` (linear between steps) if it is ready and was
    /// valid; what is older than `t` is forgotten.
    pub fn at(&mut self, t: f64) -> Option<f64> {
        while self.out.len() >= 2 && self.out[1].0 <= t {
            self.out.pop_front();
        }
        let &(t0, h0, v0) = self.out.front()?;
        if t < t0 {
            return None;
        }
        if t == t0 {
            return v0.then_some(h0);
        }
        let &(t1, h1, v1) = self.out.get(1)?;
        (v0 && v1).then(|| h0 + (h1 - h0) * (t - t0) / (t1 - t0))
    }

    /// Steps held (for the memory figure), at most about (delay_s + BATCH_S) × the filter rate.
    pub fn held(&self) -> usize {
        self.steps.len() + self.out.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::wave_kf::{RATE_HZ, WaveKf};
    use std::f64::consts::TAU;

    /// A filter and its smoother on a heave of `amp` m at `period` s measured with white
    /// noise of `sigma` m/s² a 50 Hz sample (a fixed pseudo-random sequence); the RMS errors
    /// of the filtered and the delayed heave over the last half.
    fn run(period: f64, amp: f64, sigma: f64, delay_s: f64, secs: f64) -> (f64, f64, usize) {
        let w = TAU / period;
        // The noise density that gives σ per averaged sample: σ² = N² × RATE_HZ / 2.
        let mut kf = WaveKf::new(w, sigma / (RATE_HZ / 2.0).sqrt());
        kf.set_model(w, (amp * w * w).powi(2) / 2.0);
        let mut sm = FixedLagSmoother::new(delay_s);
        let mut seed: u64 = 12345;
        let mut noise = || {
            // Sum of 12 uniforms: about normal, σ 1.
            let mut s = 0.0;
            for _ in 0..12 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                s += (seed >> 11) as f64 / (1u64 << 53) as f64;
            }
            s - 6.0
        };
        let dt = 1.0 / RATE_HZ;
        let (mut se_f, mut se_d, mut n_f, mut n_d) = (0.0, 0.0, 0usize, 0usize);
        let steps = (secs * RATE_HZ) as usize;
        for i in 1..=steps {
            let t = i as f64 * dt;
            let a = -amp * w * w * (w * t).sin() + sigma * noise();
            assert!(kf.push(a, dt));
            let (phi, xp, pp) = kf.prior();
            sm.predicted(phi, xp, pp);
            let (x, p) = kf.posterior();
            sm.updated(t, x, p, true);
            if t < secs / 2.0 {
                continue;
            }
            se_f += (kf.heave().0 - amp * (w * t).sin()).powi(2);
            n_f += 1;
            let then = t - delay_s;
            if let Some(d) = sm.at(then) {
                se_d += (d - amp * (w * then).sin()).powi(2);
                n_d += 1;
            }
        }
        (
            (se_f / n_f as f64).sqrt(),
            (se_d / n_d.max(1) as f64).sqrt(),
            n_d,
        )
    }

    #[test]
    fn the_delayed_heave_is_always_ready_and_truer_than_the_real_time_one() {
        for period in [3.0, 8.0, 15.0] {
            let (filtered, delayed, n) = run(period, 0.5, 0.01, 60.0, 600.0);
            eprintln!("{period} s: filtered {filtered:.4} m, delayed {delayed:.4} m RMS");
            // Every frame of the scored half had its delayed heave.
            assert_eq!(n, 300 * RATE_HZ as usize + 1, "{period} s");
            assert!(
                delayed < 0.7 * filtered,
                "{period} s: {delayed} vs {filtered}"
            );
        }
    }

    #[test]
    fn nothing_before_it_is_ready_nor_where_the_heave_was_not_valid() {
        let mut kf = WaveKf::new(1.0, 1e-4);
        let mut sm = FixedLagSmoother::new(30.0);
        let dt = 1.0 / RATE_HZ;
        for i in 1..=(120 * RATE_HZ as usize) {
            let t = i as f64 * dt;
            kf.push((t).sin(), dt);
            let (phi, xp, pp) = kf.prior();
            sm.predicted(phi, xp, pp);
            let (x, p) = kf.posterior();
            // Valid only from 50 s.
            sm.updated(t, x, p, t >= 50.0);
            let d = sm.at(t - 30.0);
            if t < 30.0 + 1.0 {
                assert_eq!(d, None, "{t}");
            } else if t - 30.0 < 50.0 - dt {
                assert_eq!(d, None, "{t}: was not valid then");
            } else if t - 30.0 > 50.0 + dt {
                assert!(d.is_some_and(f64::is_finite), "{t}");
            }
        }
        // Held: about delay + a batch of steps, not the whole run.
        assert!(
            sm.held() <= ((30.0 + 2.0 * BATCH_S) * RATE_HZ) as usize,
            "{}",
            sm.held()
        );
        sm.clear();
        assert_eq!((sm.held(), sm.at(100.0)), (0, None));
    }
}
