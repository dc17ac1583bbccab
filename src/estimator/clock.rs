//! IMU time from the sample counter (7 bits on a KVH unit), the nominal rate and the host clock.
//!
//! Filter time never comes from the host clock: each frame advances the IMU time by the
//! sequence gap. A gap of 128 frames or more is invisible to the counter (it wraps), so the
//! host arrival times are watched too, through the *offset*: host stamp minus IMU time. A
//! frame's stamp is never earlier than the instant it was sampled (plus the link's fixed
//! delay): a late reader, a backlog read behind a host stall, a burst after a writer stall
//! all make stamps later, never earlier. So the least offset over a stretch of frames is the
//! true offset plus the least delay among them, and wraps the counter missed show as the least
//! offset rising by whole wraps (128 frames' time). This holds for every frame, also those of a
//! backlog read, whose stamps say little on their own.
//!
//! - The baseline is the least offset over the last second or so (`BASE_HALF_S`): local, so
//!   clock drift cannot add up, and deaf to late reads.
//! - A frame whose offset is more than half a wrap above the baseline opens an *episode*
//!   (IMU time is unsettled): a host stall and its backlog, a sensor outage, a writer stall
//!   and its burst, or a reader that fell behind. Its frames carry the counter's time; the
//!   least offset over all of them is kept.
//! - The episode is settled by a run of `CONFIRM_FRAMES` frames (and `CONFIRM_S`) from reads
//!   small enough to trust, at about their nominal pace (`CONFIRM_PACE`): the stream is live
//!   again, its stamps close to their frames' instants, so the least offset is the true one.
//!   The wraps added are the least offset's rise over the baseline, rounded to whole wraps. A
//!   burst is caught up before such a run (its offsets fall back to the baseline: nothing is
//!   added); a backlog's old frames only raise offsets, which the least ignores.
//! - When the rise is more than `RESOLVE_TOLERANCE` of a wrap away from whole wraps, or the
//!   stream is not live again within `SETTLE_TIMEOUT_S` while the least offset still says
//!   something was lost, the count is a best guess, wrong by up to a wrap: the step says so
//!   (`ClockStep::unresolved`) and it is counted (`unresolved`).
//! - A repeated counter is a duplicate, unless its stamp is more than half a wrap later than
//!   its predecessor's would make it: then a whole wrap was lost.
//! - A stream arriving faster than real time (a replay at 5×, `MAX_REAL_TIME_PACE`) never
//!   has wraps inferred. Its pace is measured outside episodes only, so a backlog's burst
//!   does not count as one.

use crate::protocol::Counter;

/// Frames of a live run that settle an episode (at least).
pub const CONFIRM_FRAMES: u64 = 64;
/// Host time a live run that settles an episode spans (at least), s.
pub const CONFIRM_S: f64 = 0.05;
/// A run is live when its host time is within this factor of its frames' nominal time (a
/// burst is faster, a stalled reader slower).
pub const CONFIRM_PACE: (f64, f64) = (0.67, 1.5);
/// The least offset's rise over the baseline is taken as whole wraps when it is within this
/// share of a wrap of them; further off, the count is a best guess.
pub const RESOLVE_TOLERANCE: f64 = 0.25;
/// An episode without a live run for this long (host time) is settled with what is known, s.
pub const SETTLE_TIMEOUT_S: f64 = 5.0;
/// The baseline is the least offset over the current and the previous span of this length, s.
pub const BASE_HALF_S: f64 = 0.5;
/// Window over which the stream's pace (IMU time per host time) is measured, s of host time.
pub const PACE_WINDOW_S: f64 = 2.0;
/// A stream arriving faster than this many times real time is a replay: no wrap inference.
pub const MAX_REAL_TIME_PACE: f64 = 1.5;
/// Frames in a counter period.
/// The counter's modulus until a sample says otherwise (the KVH 7-bit counter).
const DEFAULT_WRAP: u64 = 128;

/// The result of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockStep {
    /// Frames since the previous frame (1 normally; 0 for the very first frame).
    pub ticks: u64,
    /// IMU time of this frame, s since the first frame.
    pub imu_time_s: f64,
    /// An episode is open after this frame: IMU time may lack whole wraps, still unknown.
    pub unsettled: bool,
    /// This frame settled an episode on a best guess: IMU time may be off by up to a wrap.
    pub unresolved: bool,
}

/// The least offset over the last one to two `BASE_HALF_S`.
#[derive(Clone, Copy, Debug)]
struct Baseline {
    start_s: f64,
    current: f64,
    previous: f64,
}

impl Baseline {
    fn new(host_s: f64, offset: f64) -> Self {
        Self {
            start_s: host_s,
            current: offset,
            previous: f64::INFINITY,
        }
    }

    fn push(&mut self, host_s: f64, offset: f64) {
        if host_s - self.start_s >= BASE_HALF_S {
            self.previous = self.current;
            self.current = offset;
            self.start_s = host_s;
        } else {
            self.current = self.current.min(offset);
        }
    }

    fn value(&self) -> f64 {
        self.current.min(self.previous)
    }
}

/// Frames whose IMU time may lack whole wraps.
#[derive(Clone, Copy, Debug)]
struct Episode {
    /// The baseline when it opened, s.
    base: f64,
    /// The least offset of its frames, s.
    least: f64,
    opened_s: f64,
    /// The current run of trusted frames: host s and ticks at its first frame.
    run: Option<(f64, u64)>,
    /// A counter gap inside it was already counted as a gap event.
    counted: bool,
}

/// Sequence-counter clock.
#[derive(Clone, Debug)]
pub struct ImuClock {
    rate_hz: f64,
    ticks: u64,
    /// The counter's modulus, from the samples: a gap of this many frames is invisible.
    wrap: u64,
    last_seq: Option<u64>,
    /// Offset of the previous frame, s.
    last_offset: f64,
    base: Baseline,
    episode: Option<Episode>,
    /// Start of the current pace window: (host s, ticks).
    pace_ref: (f64, u64),
    /// IMU seconds per host second over the last full window (1 until measured).
    pace: f64,
    /// Gap events (a jump of more than one frame, or wraps found by the host clock).
    pub gaps: u64,
    /// Frames lost inside those gaps.
    pub lost_frames: u64,
    /// Frames repeating the previous counter value (dropped).
    pub duplicates: u64,
    /// Episodes that found whole wraps lost (gaps the counter alone could not see).
    pub wrap_gaps: u64,
    /// Episodes settled on a best guess (`ClockStep::unresolved`).
    pub unresolved: u64,
}

impl ImuClock {
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            ticks: 0,
            wrap: DEFAULT_WRAP,
            last_seq: None,
            last_offset: 0.0,
            base: Baseline::new(0.0, 0.0),
            episode: None,
            pace_ref: (0.0, 0),
            pace: 1.0,
            gaps: 0,
            lost_frames: 0,
            duplicates: 0,
            wrap_gaps: 0,
            unresolved: 0,
        }
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// The sample counter's modulus: frames per wrap.
    pub fn wrap(&self) -> u64 {
        self.wrap
    }

    /// `on_counter` for a 7-bit counter (the tests' frames).
    #[cfg(test)]
    fn on_frame(&mut self, seq: u8, host_s: f64, trust_host: bool) -> Option<ClockStep> {
        let counter = Counter {
            value: u32::from(seq),
            modulus: 128,
        };
        self.on_counter(counter, host_s, trust_host)
    }

    /// Frames counted since the first one.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Whether an episode is open (IMU time may lack whole wraps).
    pub fn unsettled(&self) -> bool {
        self.episode.is_some()
    }

    fn offset(&self, host_s: f64, ticks: u64) -> f64 {
        host_s - ticks as f64 / self.rate_hz
    }

    /// The stream's own offset, host stamp minus IMU time: the least over the last second or
    /// so of trusted frames (None before the first frame). A frame is due at its IMU time
    /// plus this, at the earliest.
    pub fn baseline_offset_s(&self) -> Option<f64> {
        self.last_seq.map(|_| self.base.value())
    }

    /// Places a frame with sample counter `counter` stamped at host time `host_s` (monotonic,
    /// s; for a frame of a multi-frame read, the read's time less the frames after it at the
    /// nominal rate). `trust_host` false: the frame came in a read too large to be live (a
    /// backlog), so it cannot take part in a run that settles an episode. None for a duplicate
    /// frame. The counter's modulus is taken from the sample (a modulus of 0 counts as 1).
    pub fn on_counter(
        &mut self,
        counter: Counter,
        host_s: f64,
        trust_host: bool,
    ) -> Option<ClockStep> {
        self.wrap = u64::from(counter.modulus.max(1));
        let seq = u64::from(counter.value) % self.wrap;
        let Some(last) = self.last_seq else {
            self.last_seq = Some(seq);
            self.last_offset = host_s;
            self.base = Baseline::new(host_s, host_s);
            self.pace_ref = (host_s, 0);
            return Some(ClockStep {
                ticks: 0,
                imu_time_s: 0.0,
                unsettled: false,
                unresolved: false,
            });
        };
        let half_wrap_s = self.wrap as f64 / self.rate_hz / 2.0;
        let real_time = self.pace <= MAX_REAL_TIME_PACE;
        let d = (seq + self.wrap - last) % self.wrap;
        let mut step = d;
        if d == 0 {
            // A repeat right after its original is a duplicate; after more than half a wrap
            // of host time, a whole wrap was lost.
            let later = self.offset(host_s, self.ticks) - self.last_offset;
            if real_time && later.is_finite() && later > half_wrap_s {
                step = self.wrap;
            } else {
                self.duplicates += 1;
                return None;
            }
        }
        if step > 1 {
            self.gaps += 1;
            self.lost_frames += step - 1;
        }
        let mut ticks = self.ticks + step;
        let offset = self.offset(host_s, ticks);
        let mut unresolved = false;
        match self.episode.as_mut() {
            None => {
                let rise = offset - self.base.value();
                if real_time && rise.is_finite() && rise > half_wrap_s {
                    self.episode = Some(Episode {
                        base: self.base.value(),
                        least: offset,
                        opened_s: host_s,
                        run: trust_host.then_some((host_s, ticks)),
                        counted: step > 1,
                    });
                } else {
                    self.base.push(host_s, offset);
                }
            }
            Some(e) => {
                e.least = e.least.min(offset);
                e.counted |= step > 1;
                let mut live = false;
                if !trust_host {
                    e.run = None;
                } else if let Some((h0, k0)) = e.run {
                    let frames = ticks - k0;
                    let span = host_s - h0;
                    if frames >= CONFIRM_FRAMES && span >= CONFIRM_S {
                        let ratio = span * self.rate_hz / frames as f64;
                        live = (CONFIRM_PACE.0..=CONFIRM_PACE.1).contains(&ratio);
                        if !live {
                            e.run = Some((host_s, ticks));
                        }
                    }
                } else {
                    e.run = Some((host_s, ticks));
                }
                let timed_out = host_s - e.opened_s > SETTLE_TIMEOUT_S;
                if live || timed_out {
                    let e = *e;
                    let rise = (e.least - e.base) * self.rate_hz / self.wrap as f64;
                    let wraps = rise.round().max(0.0);
                    // Nothing lost (the least offset back at the baseline) is never in doubt;
                    // a loss is, when it is not whole wraps or the stream never came back live.
                    unresolved = rise > RESOLVE_TOLERANCE
                        && ((rise - wraps).abs() > RESOLVE_TOLERANCE || timed_out);
                    let added = self.wrap * wraps as u64;
                    if added > 0 {
                        self.lost_frames += added;
                        self.wrap_gaps += 1;
                        if !e.counted {
                            self.gaps += 1;
                        }
                    }
                    self.unresolved += u64::from(unresolved);
                    step += added;
                    ticks += added;
                    self.episode = None;
                    let settled = e.least - added as f64 / self.rate_hz;
                    self.base = Baseline::new(host_s, settled);
                    self.pace_ref = (host_s, ticks);
                }
            }
        }
        self.ticks = ticks;
        self.last_seq = Some(seq);
        self.last_offset = self.offset(host_s, ticks);
        if self.episode.is_none() {
            let window = host_s - self.pace_ref.0;
            if window >= PACE_WINDOW_S {
                self.pace = (self.ticks - self.pace_ref.1) as f64 / self.rate_hz / window;
                self.pace_ref = (host_s, self.ticks);
            }
        } else {
            // The pace is measured from after the episode.
            self.pace_ref = (host_s, ticks);
        }
        Some(ClockStep {
            ticks: step,
            imu_time_s: self.ticks as f64 / self.rate_hz,
            unsettled: self.episode.is_some(),
            unresolved,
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
    fn a_backlog_frame_opens_an_episode_but_never_settles_it() {
        let mut c = ImuClock::new(1000.0);
        c.on_frame(0, 0.0, true);
        // 0.5 s of host silence, then the frame in a backlog read: unsettled, counter time.
        let s = c.on_frame(1, 0.5, false).unwrap();
        assert_eq!((s.ticks, s.unsettled), (1, true));
        for k in 2..200u64 {
            let s = c
                .on_frame(k as u8 & 0x7F, 0.5 + k as f64 * 1e-5, false)
                .unwrap();
            assert_eq!((s.ticks, s.unsettled), (1, true), "frame {k}");
        }
        assert_eq!(c.ticks(), 199);
    }

    /// What the pipeline hands the clock around a host stall: frames sampled at `rate` from
    /// t = 0 on, read live (one frame a read) until `stall_at`; the reader then stops for
    /// `stall_s` while the kernel keeps `buffer` frames and loses the rest; on resuming it
    /// reads the buffer in reads of `per_read` frames (stamped as the pipeline does: the read's
    /// time less the frames after it), then live frames again, with `delay(k)` of reader
    /// latency, until `tail_s` after the stall. (counter, stamp, trusted, true index).
    fn stalled_stream(
        rate: f64,
        stall_at: f64,
        stall_s: f64,
        buffer: u64,
        per_read: u64,
        tail_s: f64,
        delay: impl Fn(u64) -> f64,
    ) -> (Vec<(u8, f64, bool)>, Vec<u64>, u64) {
        let period = 1.0 / rate;
        let first_stalled = (stall_at * rate).ceil() as u64;
        let resume = stall_at + stall_s;
        let first_live = (resume * rate).ceil() as u64;
        let end = ((resume + tail_s) * rate) as u64;
        let mut out = Vec::new();
        let mut index = Vec::new();
        let mut push = |k: u64, stamp: f64, trusted: bool| {
            out.push(((k % 128) as u8, stamp, trusted));
            index.push(k);
        };
        for k in 0..first_stalled {
            push(k, k as f64 * period + delay(k), true);
        }
        let kept = buffer.min(first_live - first_stalled);
        let backlog: Vec<u64> = (first_stalled..first_stalled + kept).collect();
        for (r, read) in backlog.chunks(per_read as usize).enumerate() {
            let arrival = resume + r as f64 * 1e-5;
            let trusted = read.len() as f64 * period <= 0.05;
            for (i, &k) in read.iter().enumerate() {
                let after = (read.len() - 1 - i) as f64;
                push(k, arrival - after * period, trusted);
            }
        }
        for k in first_live..end {
            push(k, k as f64 * period + delay(k), true);
        }
        let lost = first_live - first_stalled - kept;
        (out, index, lost)
    }

    fn clock_over(rate: f64, frames: &[(u8, f64, bool)]) -> (ImuClock, Vec<ClockStep>) {
        let mut c = ImuClock::new(rate);
        let steps = frames
            .iter()
            .filter_map(|&(seq, host, trust)| c.on_frame(seq, host, trust))
            .collect();
        (c, steps)
    }

    #[test]
    fn a_host_stall_with_an_overflowed_buffer_keeps_imu_time() {
        // A 20 KiB pty buffer holds 569 frames of 36 bytes; 4 KiB reads hold 113.
        for rate in [100.0, 1000.0] {
            for stall_s in [1.0, 3.0, 5.0, 10.0, 30.0] {
                let (frames, index, lost) =
                    stalled_stream(rate, 20.0, stall_s, 569, 113, 2.0, |_| 0.0);
                let (c, steps) = clock_over(rate, &frames);
                let what = format!("{rate} Hz, {stall_s} s stall, {lost} lost");
                assert_eq!(c.ticks(), *index.last().unwrap(), "{what}");
                // When the first live frame repeats the backlog's last counter value it cannot
                // be told from a duplicate: it is dropped, and counted lost.
                let repeat = (lost + 1) % 128 == 0;
                assert_eq!(c.lost_frames, lost + u64::from(repeat), "{what}");
                assert_eq!(c.duplicates, u64::from(repeat), "{what}");
                assert_eq!(c.unresolved, 0, "{what}");
                assert_eq!(c.wrap_gaps, u64::from(lost >= 128), "{what}");
                assert_eq!(c.gaps, u64::from(lost > 0), "{what}");
                assert!(!c.unsettled(), "{what}");
                // Settled within two live runs; every frame before the stall and in the backlog has its right time.
                let settled = index.len()
                    - steps
                        .iter()
                        .rev()
                        .position(|s| s.unsettled)
                        .unwrap_or(index.len());
                let settled_s = index[settled.min(index.len() - 1)] as f64 / rate;
                let by = 20.0 + stall_s + 2.0 * CONFIRM_FRAMES as f64 / rate;
                assert!(settled_s < by, "{what}: settled at {settled_s}");
                for (s, k) in steps.iter().zip(&index) {
                    if !s.unsettled && (*k as f64) < 20.0 * rate + 569.0 {
                        assert!((s.imu_time_s - *k as f64 / rate).abs() < 1e-9, "{what}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_stall_the_buffer_covers_adds_nothing() {
        // At 100 Hz the buffer holds 5.7 s: a 5 s stall loses nothing, and the backlog's burst
        // is neither a loss nor a reason to take the stream for a replay afterwards.
        let (mut frames, _, lost) = stalled_stream(100.0, 20.0, 5.0, 569, 113, 5.0, |_| 0.0);
        assert_eq!(lost, 0);
        let (c, _) = clock_over(100.0, &frames);
        assert_eq!((c.gaps, c.lost_frames, c.wrap_gaps), (0, 0, 0));
        assert_eq!(c.ticks(), 2999);
        // A second stall 5 s later that does lose frames is still seen.
        let (second, index, lost2) = stalled_stream(100.0, 30.0, 10.0, 569, 113, 2.0, |_| 0.0);
        frames.extend(second.into_iter().skip(3000));
        let (c, _) = clock_over(100.0, &frames);
        assert!(lost2 > 128);
        assert_eq!(c.lost_frames, lost2);
        assert_eq!(c.ticks(), *index.last().unwrap());
    }

    #[test]
    fn late_live_reads_after_a_stall_still_give_whole_wraps() {
        // Live reads after the stall up to 40 ms late at 1 kHz (a loaded host), a third of a
        // wrap: the least offset is what counts.
        let jitter = |k: u64| ((k * 7919) % 41) as f64 * 1e-3;
        let (frames, index, lost) = stalled_stream(1000.0, 20.0, 5.0, 569, 113, 3.0, jitter);
        let (c, _) = clock_over(1000.0, &frames);
        assert_eq!(c.ticks(), *index.last().unwrap());
        assert_eq!((c.lost_frames, c.unresolved), (lost, 0));
    }

    #[test]
    fn a_backlog_that_never_goes_live_is_settled_as_unresolved() {
        // After the stall every read is a backlog of 113 frames, read as they fill (1 kHz):
        // no live run ever comes. The timeout settles on the least offset, flagged.
        let rate = 1000.0;
        let mut frames: Vec<(u8, f64, bool)> = (0..20_000u64)
            .map(|k| ((k % 128) as u8, k as f64 / rate, true))
            .collect();
        let lost = 4431u64;
        for k in 20_000 + lost..31_000u64 {
            // Read in 113-frame reads as they fill, each some 0-99 ms late.
            let read = (k - 20_000 - lost) / 113;
            let read_end = (read + 1) * 113 + 20_000 + lost - 1;
            let late = ((read * 37) % 100) as f64 * 1e-3;
            let stamp = (read_end as f64 - (read_end - k) as f64) / rate + late;
            frames.push(((k % 128) as u8, stamp, false));
        }
        let (c, steps) = clock_over(rate, &frames);
        assert_eq!(c.unresolved, 1, "{c:?}");
        assert!(steps.iter().any(|s| s.unresolved));
        // The best guess, here right: some reads came with little delay.
        assert_eq!(c.ticks(), 30_999);
        assert_eq!(c.lost_frames, lost);
    }

    #[test]
    fn a_rise_between_whole_wraps_is_unresolved() {
        // The sensor stops for 192 frames' time and resumes with its counter where it was (no
        // frame is lost to the counter): 1.5 wraps of host time that no whole number of wraps
        // explains. A best guess, flagged.
        let mut frames: Vec<_> = (0..2000u64).map(|k| (k, k as f64 / 1000.0)).collect();
        frames.extend((2000..3000u64).map(|k| (k, k as f64 / 1000.0 + 0.192)));
        let (c, steps) = run(&frames, 1000.0);
        assert_eq!(c.unresolved, 1);
        assert_eq!(steps.iter().filter(|s| s.unresolved).count(), 1);
        assert!(
            [2999, 2999 + 128, 2999 + 256].contains(&c.ticks()),
            "{}",
            c.ticks()
        );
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
