//! A per-output rate: lets through one message per period of IMU time, whatever rate the
//! messages come at. (The daemon's own publication schedule is `crate::pipeline::Grid`.)

/// Due once per `period_s` of IMU time. A rate of 0 Hz is never due (the output is off).
#[derive(Clone, Debug)]
pub struct Every {
    period_s: f64,
    next_s: Option<f64>,
}

impl Every {
    /// `rate_hz` ≤ 0 or not finite: never due.
    pub fn new(rate_hz: f64) -> Self {
        let period_s = if rate_hz.is_finite() && rate_hz > 0.0 {
            1.0 / rate_hz
        } else {
            f64::INFINITY
        };
        Self {
            period_s,
            next_s: None,
        }
    }

    /// The rate, Hz (0: off).
    pub fn rate_hz(&self) -> f64 {
        if self.is_on() {
            1.0 / self.period_s
        } else {
            0.0
        }
    }

    /// Whether the output is on at all.
    pub fn is_on(&self) -> bool {
        self.period_s.is_finite()
    }

    /// Whether a message at IMU time `t_s` is due. The first one is; then one per period,
    /// on a grid that does not drift with the message times, and never two closer than a
    /// period (less the slack): a message later than its grid time (messages were lost, or
    /// come slower than the grid) moves the grid to itself, so that the output never runs
    /// faster than its rate to catch up. Time that steps back (a re-initialisation, a
    /// replay) or far ahead starts the grid again.
    pub fn due(&mut self, t_s: f64) -> bool {
        if !self.is_on() || !t_s.is_finite() {
            return false;
        }
        // A thousandth of a period of slack, so that a 10 Hz output of 100 Hz messages whose
        // times are a few microseconds early is not pushed to the next message.
        let slack = self.period_s * 1e-3;
        match self.next_s {
            Some(next) if t_s + slack < next && t_s >= next - 2.0 * self.period_s => false,
            Some(next) if t_s + slack >= next && t_s < next + self.period_s => {
                self.next_s = Some(next.max(t_s - slack) + self.period_s);
                true
            }
            _ => {
                self.next_s = Some(t_s + self.period_s);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_hz_of_hundred_hz_messages_is_every_tenth() {
        let mut e = Every::new(10.0);
        let due: Vec<usize> = (0..100)
            .filter(|i| e.due(*i as f64 * 0.01 + 1e-9 * (*i % 3) as f64))
            .collect();
        assert_eq!(due, (0..100).step_by(10).collect::<Vec<_>>());
    }

    #[test]
    fn lost_messages_never_bring_two_outputs_closer_than_a_period() {
        // 10 Hz of 100 Hz messages, those from 0.60 s to 0.65 s lost: the tick due at 0.60 s
        // is taken at 0.66 s, and the next is a period after it, not at 0.70 s.
        let mut e = Every::new(10.0);
        let due: Vec<u32> = (0..120u32)
            .filter(|i| !(60..66).contains(i))
            .filter(|i| e.due(f64::from(*i) * 0.01))
            .collect();
        assert_eq!(due, [0, 10, 20, 30, 40, 50, 66, 76, 86, 96, 106, 116]);
    }

    #[test]
    fn a_rate_that_does_not_divide_the_message_rate_is_never_exceeded() {
        // 30 Hz of 100 Hz messages: never two within 1/30 s; as fast as that allows.
        let mut e = Every::new(30.0);
        let due: Vec<u32> = (0..100u32)
            .filter(|i| e.due(f64::from(*i) * 0.01))
            .collect();
        assert!(due.windows(2).all(|w| w[1] - w[0] == 4), "{due:?}");
    }

    #[test]
    fn a_rate_above_the_message_rate_passes_every_message() {
        let mut e = Every::new(1000.0);
        assert!((0..50).all(|i| e.due(i as f64 * 0.01)));
    }

    #[test]
    fn zero_hz_is_off_and_time_stepping_back_restarts_the_grid() {
        let mut off = Every::new(0.0);
        assert!(!off.is_on());
        assert!(!off.due(0.0));
        let mut e = Every::new(1.0);
        assert!(e.due(100.0));
        assert!(!e.due(100.5));
        assert!(e.due(5.0), "time stepped back: due again at once");
        assert!(!e.due(5.5));
        assert!(e.due(6.0));
        assert!(e.due(1.0e6), "far ahead: due, grid restarted");
        assert!(!e.due(f64::NAN));
    }
}
