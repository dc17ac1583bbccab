//! IMU time from the 7-bit sequence counter and the nominal rate (SPEC §3.1, §5).
//!
//! Filter time never comes from the host clock: each frame advances the IMU time by the
//! sequence gap. A gap of 128 frames or more is invisible to the counter, so the host arrival
//! time is checked too (SPEC §3.1: take the larger count): when the host time since the
//! previous frame is more than half a counter period longer than the counter's gap, whole
//! wraps are added. The check is local (frame to frame), so clock drift cannot add up, and
//! bytes sent faster than real time only shorten the host gaps. The caller says whether a
//! frame's host time is trustworthy: a frame that came in a large read was queued behind a
//! reader stall, and its host gap says nothing about the sensor.
//!
//! A host gap is only evidence of lost frames if the sensor then carries on at its own pace:
//! after a reader or writer stall the queued frames come in a burst. So a suspected wrap is
//! confirmed only when the next `CONFIRM_FRAMES` frames take about their nominal time
//! (`CONFIRM_PACE`); a burst or a further stall discards it. Until then (64 ms at 1 kHz) those
//! frames carry the unwrapped time. And a stream that has been arriving faster than real time
//! (a replay at 5×, `MAX_REAL_TIME_PACE`) never has wraps inferred at all.

/// Frames watched after a suspected wrap before it is confirmed or discarded.
pub const CONFIRM_FRAMES: u64 = 64;
/// A suspected wrap is confirmed when the watched frames' host time is within this factor of
/// their nominal time (a burst is faster, a stalled reader slower).
pub const CONFIRM_PACE: (f64, f64) = (0.5, 2.0);
/// Window over which the stream's pace (IMU time per host time) is measured, s of host time.
pub const PACE_WINDOW_S: f64 = 2.0;
/// A stream arriving faster than this many times real time is a replay: no wrap inference.
pub const MAX_REAL_TIME_PACE: f64 = 1.5;

/// A wrap count the host clock suggested, awaiting confirmation.
#[derive(Clone, Copy, Debug)]
struct Suspect {
    wraps: u64,
    host_s: f64,
    frames: u64,
    /// The suspect frame's own counter gap was already counted as a gap event.
    counted: bool,
}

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
    last_host_s: f64,
    suspect: Option<Suspect>,
    /// Start of the current pace window: (host s, ticks).
    pace_ref: (f64, u64),
    /// IMU seconds per host second over the last full window (1 until measured).
    pace: f64,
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
            last_host_s: 0.0,
            suspect: None,
            pace_ref: (0.0, 0),
            pace: 1.0,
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

    /// Places a frame with counter `seq` that arrived at host time `host_s` (monotonic, s);
    /// `trust_host` false skips the wrap check for this frame. None for a duplicate frame.
    pub fn on_frame(&mut self, seq: u8, host_s: f64, trust_host: bool) -> Option<ClockStep> {
        let seq = seq & 0x7F;
        let Some(last) = self.last_seq else {
            self.last_seq = Some(seq);
            self.last_host_s = host_s;
            self.pace_ref = (host_s, 0);
            return Some(ClockStep {
                ticks: 0,
                imu_time_s: 0.0,
            });
        };
        let d = u64::from(seq.wrapping_sub(last) & 0x7F);
        let excess = (host_s - self.last_host_s) * self.rate_hz - d as f64;
        self.last_host_s = host_s;
        let mut step = d;
        // Wraps of an earlier suspect, confirmed by this frame.
        let mut confirmed = 0;
        if let Some(s) = self.suspect.as_mut() {
            s.frames += d;
            if s.frames >= CONFIRM_FRAMES {
                let ratio = (host_s - s.host_s) * self.rate_hz / s.frames as f64;
                if (CONFIRM_PACE.0..=CONFIRM_PACE.1).contains(&ratio) {
                    confirmed = 128 * s.wraps;
                    self.lost_frames += confirmed;
                    if !s.counted {
                        self.gaps += 1;
                    }
                }
                self.suspect = None;
            }
        } else if trust_host
            && self.pace <= MAX_REAL_TIME_PACE
            && excess.is_finite()
            && excess > 64.0
        {
            let wraps = ((excess + 64.0) / 128.0).floor() as u64;
            if d == 0 {
                // A repeated counter after a long silence is exactly 128·k frames lost, not a
                // duplicate: nothing to wait for.
                step = 128 * wraps;
            } else {
                self.suspect = Some(Suspect {
                    wraps,
                    host_s,
                    frames: 0,
                    counted: d > 1,
                });
            }
        }
        if step == 0 && confirmed == 0 {
            self.duplicates += 1;
            return None;
        }
        if step > 1 {
            self.gaps += 1;
            self.lost_frames += step - 1;
        }
        self.ticks += step + confirmed;
        self.last_seq = Some(seq);
        let window = host_s - self.pace_ref.0;
        if window >= PACE_WINDOW_S {
            self.pace = (self.ticks - self.pace_ref.1) as f64 / self.rate_hz / window;
            self.pace_ref = (host_s, self.ticks);
        }
        Some(ClockStep {
            ticks: step + confirmed,
            imu_time_s: self.ticks as f64 / self.rate_hz,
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
            .filter_map(|&(k, host)| c.on_frame((k % 128) as u8, host, true))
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
            frames.extend((resume..resume + 100).map(|k| (k, k as f64 / 1000.0 + 0.0004)));
            let (c, _) = run(&frames, 1000.0);
            assert_eq!(c.ticks(), resume + 99, "lost {lost}");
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
    fn a_burst_after_a_silence_is_a_stall_not_a_loss() {
        // 200 ms of silence, then the queued frames in a burst (a writer stall): no wraps.
        let mut frames: Vec<_> = (0..100).map(|k| (k, k as f64 / 1000.0)).collect();
        frames.extend((100..400).map(|k| (k, 0.3 + (k - 100) as f64 * 1e-5)));
        let (c, _) = run(&frames, 1000.0);
        assert_eq!(c.ticks(), 399);
        assert_eq!(c.gaps, 0);
    }

    #[test]
    fn untrusted_host_time_never_adds_wraps() {
        let mut c = ImuClock::new(1000.0);
        c.on_frame(0, 0.0, true);
        // 0.5 s of host silence, but the frame came in a backlog read.
        let s = c.on_frame(1, 0.5, false).unwrap();
        assert_eq!(s.ticks, 1);
        // A trusted frame right after is measured from the untrusted one, not from before.
        let s = c.on_frame(2, 0.501, true).unwrap();
        assert_eq!(s.ticks, 1);
    }

    #[test]
    fn a_fast_replay_never_infers_wraps_even_after_a_long_writer_stall() {
        // 5× real time for 3 s of host time, a 200 ms writer stall, then real-time-looking
        // arrival for a while: still counted frame by frame.
        let mut frames: Vec<_> = (0..15_000u64).map(|k| (k, k as f64 * 0.0002)).collect();
        frames.extend((15_000..15_200u64).map(|k| (k, 3.2 + (k - 15_000) as f64 * 0.001)));
        let (c, _) = run(&frames, 1000.0);
        assert_eq!(c.gaps, 0);
        assert_eq!(c.ticks(), 15_199);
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
