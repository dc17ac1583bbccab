//! IMU time from the 7-bit sequence counter and the nominal rate (SPEC §3.1, §5).
//!
//! Filter time never comes from the host clock: each frame advances the IMU time by the
//! sequence gap. A gap of 128 frames or more is invisible to the counter, so the host arrival
//! time is checked too: the lowest host-minus-IMU offset seen so far (allowed to rise slowly for
//! clock drift) gives the earliest IMU time the frame could have; when that is more than half a
//! counter period past the counter's answer, whole wraps are added. Bytes sent faster than real
//! time compress host time, so they never trigger the check.

/// How much the minimum offset may rise per second of IMU time (clock drift allowance, 1000 ppm).
pub const DRIFT_ALLOWANCE: f64 = 1e-3;

/// The result of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockStep {
    /// Frames since the previous frame (1 normally; 0 for the very first frame).
    pub ticks: u64,
    /// IMU time of this frame, s since the first frame.
    pub imu_time_s: f64,
}

/// Sequence-counter clock.
#[derive(Clone, Debug)]
pub struct ImuClock {
    rate_hz: f64,
    ticks: u64,
    last_seq: Option<u8>,
    offset_min_s: f64,
    last_imu_s: f64,
    /// Gap events (a jump of more than one frame).
    pub gaps: u64,
    /// Frames lost inside those gaps.
    pub lost_frames: u64,
    /// Frames repeating the previous counter value (dropped).
    pub duplicates: u64,
}

impl ImuClock {
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            ticks: 0,
            last_seq: None,
            offset_min_s: f64::INFINITY,
            last_imu_s: 0.0,
            gaps: 0,
            lost_frames: 0,
            duplicates: 0,
        }
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Frames counted since the first one.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Places a frame with counter `seq` that arrived at host time `host_s` (monotonic, s).
    /// Returns None for a duplicate frame.
    pub fn on_frame(&mut self, seq: u8, host_s: f64) -> Option<ClockStep> {
        let seq = seq & 0x7F;
        let Some(last) = self.last_seq else {
            self.last_seq = Some(seq);
            self.offset_min_s = host_s;
            return Some(ClockStep {
                ticks: 0,
                imu_time_s: 0.0,
            });
        };
        let d = u64::from(seq.wrapping_sub(last) & 0x7F);
        let earliest_ticks = (host_s - self.offset_min_s) * self.rate_hz;
        let excess = earliest_ticks - (self.ticks + d) as f64;
        let wraps = if excess.is_finite() && excess > 64.0 {
            ((excess + 64.0) / 128.0).floor() as u64
        } else {
            0
        };
        let step = d + 128 * wraps;
        if step == 0 {
            self.duplicates += 1;
            return None;
        }
        if step > 1 {
            self.gaps += 1;
            self.lost_frames += step - 1;
        }
        self.ticks += step;
        self.last_seq = Some(seq);
        let imu_s = self.ticks as f64 / self.rate_hz;
        let relaxed = self.offset_min_s + DRIFT_ALLOWANCE * (imu_s - self.last_imu_s);
        self.offset_min_s = relaxed.min(host_s - imu_s);
        self.last_imu_s = imu_s;
        Some(ClockStep {
            ticks: step,
            imu_time_s: imu_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(frames: &[(u64, f64)], rate: f64) -> (ImuClock, Vec<ClockStep>) {
        let mut c = ImuClock::new(rate);
        let steps = frames
            .iter()
            .filter_map(|&(k, host)| c.on_frame((k % 128) as u8, host))
            .collect();
        (c, steps)
    }

    #[test]
    fn steady_frames_advance_one_tick() {
        let frames: Vec<_> = (0..1000).map(|k| (k, 5.0 + k as f64 / 100.0)).collect();
        let (c, steps) = run(&frames, 100.0);
        assert_eq!(c.ticks(), 999);
        assert!(steps[1..].iter().all(|s| s.ticks == 1));
        assert_eq!(c.gaps, 0);
        assert!((steps[999].imu_time_s - 9.99).abs() < 1e-12);
    }

    #[test]
    fn gaps_below_and_above_the_counter_period() {
        // Table: frames lost, expected extra ticks found.
        for lost in [1u64, 5, 127, 128, 129, 300, 1000] {
            let mut frames: Vec<_> = (0..200).map(|k| (k, k as f64 / 1000.0)).collect();
            let resume = 200 + lost;
            frames.extend((resume..resume + 50).map(|k| (k, k as f64 / 1000.0 + 0.0004)));
            let (c, _) = run(&frames, 1000.0);
            assert_eq!(c.ticks(), resume + 49, "lost {lost}");
            assert_eq!(c.lost_frames, lost, "lost {lost}");
            assert_eq!(c.gaps, 1);
        }
    }

    #[test]
    fn bursty_arrival_is_not_mistaken_for_loss() {
        // Frames arrive in bursts of 50 (50 ms late at worst) at 1000 Hz.
        let frames: Vec<_> = (0..5000u64)
            .map(|k| (k, ((k / 50) * 50 + 49) as f64 / 1000.0))
            .collect();
        let (c, _) = run(&frames, 1000.0);
        assert_eq!(c.ticks(), 4999);
        assert_eq!(c.gaps, 0);
    }

    #[test]
    fn faster_than_real_time_keeps_counter_time() {
        // 5× real time: host time advances 0.2 ms per 1 ms frame.
        let frames: Vec<_> = (0..10_000u64).map(|k| (k, k as f64 * 0.0002)).collect();
        let (c, steps) = run(&frames, 1000.0);
        assert_eq!(c.ticks(), 9999);
        assert!((steps.last().unwrap().imu_time_s - 9.999).abs() < 1e-9);
    }

    #[test]
    fn duplicate_counter_is_dropped() {
        let frames = [(0, 0.0), (1, 0.001), (1, 0.0011), (2, 0.002)];
        let (c, steps) = run(&frames, 1000.0);
        assert_eq!(steps.len(), 3);
        assert_eq!(c.duplicates, 1);
        assert_eq!(c.ticks(), 2);
    }

    #[test]
    fn slow_clock_drift_is_tolerated() {
        // Host clock 500 ppm fast over an hour at 100 Hz: no false wraps.
        let frames: Vec<_> = (0..360_000u64)
            .map(|k| (k, k as f64 / 100.0 * 1.0005))
            .collect();
        let (c, _) = run(&frames, 100.0);
        assert_eq!(c.gaps, 0);
        let frames: Vec<_> = (0..360_000u64)
            .map(|k| (k, k as f64 / 100.0 * 0.9995))
            .collect();
        let (c, _) = run(&frames, 100.0);
        assert_eq!(c.gaps, 0);
    }
}
