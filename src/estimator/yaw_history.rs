//! How far the filter's propagation turned the yaw over the last seconds: what a late
//! heading (a dual antenna's, `gnss.heading_latency_s` old) is compared with. The yaw of the
//! heading's instant is the yaw of now less the turning since, the propagation's alone (the
//! updates' corrections are corrections, not motion). Pure logic, IMU time.

use std::collections::VecDeque;

/// The longest latency it answers for, s (the largest `gnss.heading_latency_s`).
pub const SPAN_S: f64 = 2.0;

/// (IMU time, yaw turned since the first step, rad, unwrapped) at each step over `SPAN_S`.
#[derive(Clone, Debug, Default)]
pub struct YawHistory {
    steps: VecDeque<(f64, f64)>,
}

impl YawHistory {
    /// Forgets every step (a restart, a gap: the motion since is not known).
    pub fn clear(&mut self) {
        self.steps.clear();
    }

    /// One propagation step at IMU time `t_s` that turned the yaw by `turned_rad`.
    pub fn push(&mut self, t_s: f64, turned_rad: f64) {
        while self.steps.front().is_some_and(|(t, _)| t_s - t > SPAN_S) {
            self.steps.pop_front();
        }
        let total = self.steps.back().map_or(0.0, |(_, y)| y + turned_rad);
        self.steps.push_back((t_s, total));
    }

    /// How far the yaw turned over the last `latency_s` (rad), linear between the steps;
    /// None where the history does not reach that far back (or the latency is negative).
    pub fn change_over(&self, latency_s: f64) -> Option<f64> {
        let &(now_t, now) = self.steps.back()?;
        let then = now_t - latency_s;
        let k = self.steps.partition_point(|(t, _)| *t < then);
        if k == 0 || k == self.steps.len() {
            return None;
        }
        let ((t0, y0), (t1, y1)) = (self.steps[k - 1], self.steps[k]);
        let u = if t1 > t0 {
            (then - t0) / (t1 - t0)
        } else {
            1.0
        };
        Some(now - (y0 + (y1 - y0) * u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_change_is_the_turning_since_the_instant_and_none_beyond_the_history() {
        let mut h = YawHistory::default();
        assert_eq!(h.change_over(0.1), None);
        // 0.01 rad a step of 10 ms: 1 rad/s.
        for k in 0..300 {
            h.push(f64::from(k) * 0.01, 0.01);
        }
        let c = h.change_over(0.305).unwrap();
        assert!((c - 0.305).abs() < 1e-9, "{c}");
        // Kept over SPAN_S only: 2.99 s back is gone, 1.5 s is there.
        assert_eq!(h.change_over(2.5), None);
        assert!((h.change_over(1.5).unwrap() - 1.5).abs() < 1e-9);
        assert_eq!(h.change_over(0.0), Some(0.0));
        assert_eq!(h.change_over(-0.1), None);
        h.clear();
        assert_eq!(h.change_over(0.1), None);
    }
}
