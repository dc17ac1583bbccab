//! Bytes in, estimates out: each stream's framer feeding the estimator, exactly as the
//! daemon's filter thread and the offline replay both run them. No I/O: each call carries the
//! bytes and their host arrival time, and a callback hears about every frame and every bad
//! input. This is where a stream (`crate::stream::Port`) meets its framer: `push` sends each
//! stream's bytes to the framer that reads it.
//!
//! The IMU framer is any [`ImuFramer`]; [`Pipeline::new`] builds the KVH one. [`Grid`] is
//! the schedule, in IMU time, at which estimates are taken from it.

use crate::estimator::declination::{Declination, DeclinationSource};
use crate::estimator::{AntennaHeading, Estimator, EstimatorConfig, HeadingFix, HeadingOrigin};
use crate::protocol::compass::{CompassCorrection, CompassError, CompassReader, DeclinationUse};
use crate::protocol::gnss::{GnssError, GnssReader, GnssSentence};
use crate::protocol::kvh::{FrameError, ImuFormat, KvhFramer};
use crate::protocol::source::{Selection, SourceName, SourceSelector};
use crate::protocol::{ImuFramer, ImuSample};
use crate::stream::Port;

/// A read holding more than this much IMU time of frames was a backlog behind a reader stall
/// (USB-serial adapters batch up to 16 ms; a stall leaves a full buffer): its frames' stamps
/// still bound their instants from above, but cannot show that the stream is live again, which
/// is what settles IMU time after a stall (see `estimator::clock`), s.
pub const BACKLOG_S: f64 = 0.05;

/// Headings held for their IMU frame at most (a silent IMU must not grow the queue).
pub const MAX_PENDING_HEADINGS: usize = 16;

/// How long the heading source in use may be silent before another takes its place, s
/// (`compass.failover_s`): three missed sentences of a 1 Hz HDT.
pub const DEFAULT_FAILOVER_S: f64 = 3.0;

/// What a push produced, one at a time. `E` is the IMU framer's error.
pub enum Event<'a, E = FrameError> {
    /// An IMU frame went through the estimator (which the callback may read).
    Frame(&'a Estimator),
    ImuError(E),
    CompassError(CompassError),
    GnssError(GnssError),
    /// The compass port's headings now come from `selected` (docs/wire-formats.md §2.7): the
    /// first valid source, or a failover from `replaced`, which stopped.
    HeadingSource {
        selected: SourceName,
        replaced: Option<SourceName>,
    },
    /// The GNSS stream's fixes now come from `selected` (a talker or gpsd's device): the
    /// first with a valid fix, or a failover from `replaced`.
    GnssSource {
        selected: SourceName,
        replaced: Option<SourceName>,
    },
    /// The declination for magnetic headings changed (value or source).
    Declination {
        deg: Option<f64>,
        source: DeclinationSource,
    },
}

/// The framers and the estimator.
pub struct Pipeline<F: ImuFramer = KvhFramer> {
    /// The IMU stream's framer.
    pub imu: F,
    pub compass: CompassReader,
    /// Which of the compass port's instruments is used.
    pub heading_sources: SourceSelector,
    /// The declination for magnetic headings: the GNSS receiver's, the model's, the
    /// configured one.
    pub declination: Declination,
    /// How the last heading used found its declination (none before the first).
    pub last_declination_use: Option<DeclinationUse>,
    pub gnss: GnssReader,
    /// Which of the GNSS stream's receivers is used (by talker, or gpsd's device).
    pub gnss_sources: SourceSelector,
    /// Headings on the GNSS stream (a dual-antenna receiver's HDT, THS, PASHR; gpsd's ATT)
    /// are used, with this offset added (the antenna baseline's from the bow), deg, and
    /// weighed by their σ and latency; `None`: counted, not used.
    gnss_headings: Option<(f64, AntennaHeading)>,
    /// UTC of the latest GNSS fix that stated one (RMC, ZDA, gpsd TPV), s since 1970.
    pub gnss_fix_utc_s: Option<f64>,
    pub estimator: Estimator,
    /// Frames of the chunk being processed (reused buffer).
    frames: Vec<Result<ImuSample, F::Error>>,
    /// Headings waiting for the IMU frame they arrived after: (host arrival s, heading).
    pending_headings: std::collections::VecDeque<(f64, HeadingFix)>,
    /// Host stamp of the latest IMU frame processed.
    last_imu_stamp_s: f64,
}

impl Pipeline {
    /// A pipeline reading KVH frames of `format` on the IMU stream.
    pub fn new(format: ImuFormat, correction: CompassCorrection, cfg: EstimatorConfig) -> Self {
        Self::with_imu_framer(KvhFramer::new(format), correction, cfg)
    }
}

/// The headings one read brings that the source selection lets through.
#[derive(Default)]
struct HeadingRead {
    /// The last one.
    latest: Option<HeadingFix>,
    /// How many came before it.
    older: u64,
}

impl HeadingRead {
    /// A valid true heading from `source`, of σ `std_deg`: to the selection, kept if used
    /// (and then `true`).
    fn offer<E>(
        &mut self,
        sources: &mut SourceSelector,
        source: SourceName,
        arrival_s: f64,
        (fix, std_deg): (HeadingFix, f64),
        on: &mut impl FnMut(Event<'_, E>),
    ) -> bool {
        match sources.offer(source.as_str(), arrival_s, fix.true_deg, std_deg) {
            Selection::Ignore => false,
            choice => {
                if let Selection::Switched { replaced } = choice {
                    on(Event::HeadingSource {
                        selected: source,
                        replaced,
                    });
                }
                self.older += u64::from(self.latest.is_some());
                self.latest = Some(fix);
                true
            }
        }
    }
}

impl<F: ImuFramer> Pipeline<F> {
    /// A pipeline reading the IMU stream with `imu`.
    pub fn with_imu_framer(imu: F, correction: CompassCorrection, cfg: EstimatorConfig) -> Self {
        Self {
            imu,
            compass: CompassReader::new(correction),
            declination: Declination::new(correction.declination_deg),
            last_declination_use: None,
            heading_sources: SourceSelector::new(None, DEFAULT_FAILOVER_S),
            gnss: GnssReader::new(),
            gnss_sources: SourceSelector::new(None, DEFAULT_FAILOVER_S),
            gnss_headings: None,
            gnss_fix_utc_s: None,
            estimator: Estimator::new(cfg),
            frames: Vec::new(),
            pending_headings: std::collections::VecDeque::new(),
            last_imu_stamp_s: f64::NEG_INFINITY,
        }
    }

    /// Uses only the heading source `fixed` (its address, `compass.source`) if given, and
    /// fails over after `failover_s` of silence of the one in use (`compass.failover_s`).
    pub fn select_heading_source(&mut self, fixed: Option<&str>, failover_s: f64) {
        self.heading_sources = SourceSelector::new(fixed, failover_s);
    }

    /// Uses only the GNSS receiver `fixed` (a talker, `GN`, or the end of gpsd's device
    /// name, `gnss.receiver`) if given; else the first with a valid fix, with a failover.
    pub fn select_gnss_receiver(&mut self, fixed: Option<&str>) {
        self.gnss_sources = SourceSelector::new(fixed, DEFAULT_FAILOVER_S);
    }

    /// Uses the true headings on the GNSS stream, as heading sources beside the compass port's,
    /// adding `offset_deg` (the antenna baseline's angle from the bow, `gnss.heading_offset_deg`),
    /// each weighed by `antenna`'s σ and latency; `None`: not used.
    pub fn use_gnss_headings(&mut self, offset_deg: Option<f64>, antenna: AntennaHeading) {
        self.gnss_headings = offset_deg.map(|o| (o, antenna));
    }

    /// Bytes of stream `port` that arrived at `arrival_s` (host monotonic seconds), to the
    /// stream's framer.
    pub fn push(
        &mut self,
        port: Port,
        bytes: &[u8],
        arrival_s: f64,
        on: impl FnMut(Event<'_, F::Error>),
    ) {
        match port {
            Port::Imu => self.imu_bytes(bytes, arrival_s, on),
            Port::Compass => self.compass_bytes(bytes, arrival_s, on),
            Port::Gnss => self.gnss_bytes(bytes, arrival_s, on),
        }
    }

    /// Frames stream `port`'s framer has decoded so far (IMU frames, compass sentences, GNSS
    /// reports).
    pub fn frames(&self, port: Port) -> u64 {
        match port {
            Port::Imu => self.imu.stats().frames,
            Port::Compass => self.compass.stats().sentences,
            Port::Gnss => self.gnss.stats().reports,
        }
    }

    /// IMU port bytes that arrived at `arrival_s` (host monotonic seconds).
    ///
    /// A read that returns several frames was a backlog: a frame followed by m more frames in
    /// the same read was received at least m / rate before the read returned (the unit makes
    /// frames no faster than its rate). Each frame is stamped so, never earlier than it was
    /// sampled, and a read of more than `BACKLOG_S` of frames is not trusted to be live.
    pub fn imu_bytes(
        &mut self,
        bytes: &[u8],
        arrival_s: f64,
        mut on: impl FnMut(Event<'_, F::Error>),
    ) {
        let frames = &mut self.frames;
        frames.clear();
        self.imu.push(bytes, |r| frames.push(r));
        let period = 1.0 / self.estimator.config().imu_rate_hz;
        let mut after = self.frames.iter().filter(|r| r.is_ok()).count();
        let trust = after as f64 * period <= BACKLOG_S;
        for r in self.frames.drain(..) {
            match r {
                Ok(frame) => {
                    after -= 1;
                    let stamp = arrival_s - after as f64 * period;
                    // Headings that arrived before this frame belong to the frame before it.
                    while let Some(&(h_arrival, heading)) = self.pending_headings.front() {
                        if h_arrival >= stamp {
                            break;
                        }
                        self.pending_headings.pop_front();
                        self.estimator.on_heading_fix(heading);
                    }
                    self.last_imu_stamp_s = stamp;
                    if self
                        .estimator
                        .on_imu_stamped(&frame, stamp, trust)
                        .is_some()
                    {
                        on(Event::Frame(&self.estimator));
                    }
                }
                Err(e) => on(Event::ImuError(e)),
            }
        }
    }

    /// Compass port bytes that arrived at `arrival_s` (host monotonic seconds). Each heading is
    /// tied to the IMU time at which it arrived (docs/wire-formats.md §2.6): it is applied just after the last IMU
    /// frame stamped before it, so an IMU read that is still queued behind the compass line does
    /// not move it, whatever the interleaving of the two ports' reads. A read holding several
    /// headings was queued behind a stalled reader: only its last one is recent, the others'
    /// times are unknown (a 5 s stall leaves 50 of them, spanning a turn), and they are dropped
    /// (`compass_untimed`).
    pub fn compass_bytes(
        &mut self,
        bytes: &[u8],
        arrival_s: f64,
        mut on: impl FnMut(Event<'_, F::Error>),
    ) {
        let mut read = HeadingRead::default();
        let sources = &mut self.heading_sources;
        let last_use = &mut self.last_declination_use;
        let std_deg = self.estimator.config().noise.compass_noise_std_deg;
        self.compass.push(bytes, |r| match r {
            Ok(h) => {
                let fix = HeadingFix::compass(h.true_deg);
                if read.offer(sources, h.source, arrival_s, (fix, std_deg), &mut on) {
                    *last_use = Some(h.declination);
                }
            }
            Err(e) => on(Event::CompassError(e)),
        });
        self.apply_headings(read, arrival_s);
    }

    /// The headings of one read that are used: the last tied to its arrival, the others
    /// untimed (see [`Self::compass_bytes`]).
    fn apply_headings(&mut self, read: HeadingRead, arrival_s: f64) {
        let HeadingRead { latest, older } = read;
        for _ in 0..older {
            self.estimator.on_untimed_heading();
        }
        let Some(heading) = latest else {
            return;
        };
        if arrival_s < self.last_imu_stamp_s && self.pending_headings.is_empty() {
            // The IMU is already past this line's arrival: this is its frame.
            self.estimator.on_heading_fix(heading);
            return;
        }
        if self.pending_headings.len() >= MAX_PENDING_HEADINGS {
            if let Some((_, old)) = self.pending_headings.pop_front() {
                self.estimator.on_heading_fix(old);
            }
        }
        self.pending_headings.push_back((arrival_s, heading));
    }

    /// GNSS stream bytes (NMEA sentences or gpsd reports). A report is applied at the IMU
    /// frame it arrives after: a speed that changes over seconds does not need the compass's
    /// alignment, and the receiver's own latency (0.1-0.5 s) dwarfs that of the read.
    ///
    /// Where the stream carries several receivers, a report that states a fix (or a speed) is
    /// used only from the one selected (docs/wire-formats.md §3.7); the others (ZDA, SKY) are
    /// used from any.
    pub fn gnss_bytes(
        &mut self,
        bytes: &[u8],
        arrival_s: f64,
        mut on: impl FnMut(Event<'_, F::Error>),
    ) {
        let estimator = &mut self.estimator;
        let sources = &mut self.gnss_sources;
        let (antenna, heading_sources) = (self.gnss_headings, &mut self.heading_sources);
        let last_use = &mut self.last_declination_use;
        let mut read = HeadingRead::default();
        let utc = &mut self.gnss_fix_utc_s;
        let (declination, compass) = (&mut self.declination, &mut self.compass);
        self.gnss.push(bytes, |r| match r {
            Ok(report) if matches!(report.sentence, GnssSentence::Heading | GnssSentence::Att) => {
                if let (Some(h), Some((off, a))) = (report.heading_deg, antenna) {
                    let fix = HeadingFix {
                        true_deg: crate::protocol::compass::wrap_deg(h + off),
                        origin: HeadingOrigin::Antenna(a),
                    };
                    let offered = (fix, a.std_deg);
                    if read.offer(heading_sources, report.source, arrival_s, offered, &mut on) {
                        *last_use = Some(DeclinationUse::NotNeeded);
                    }
                }
            }
            Ok(report) => {
                if report.speed_mps.is_some() {
                    match sources.offer(report.source.as_str(), arrival_s, f64::NAN, f64::NAN) {
                        Selection::Ignore => return,
                        Selection::Switched { replaced } => on(Event::GnssSource {
                            selected: report.source,
                            replaced,
                        }),
                        Selection::Use => {}
                    }
                } else if report.mode.is_some()
                    && sources.selected().is_some_and(|s| s != report.source)
                {
                    return;
                }
                if report.time_unix_s.is_some() {
                    *utc = report.time_unix_s;
                }
                if declination.on_gnss(&report, *utc) {
                    let (deg, source) = declination.current();
                    compass.set_declination(deg);
                    on(Event::Declination { deg, source });
                }
                estimator.on_gnss(&report);
            }
            Err(e) => on(Event::GnssError(e)),
        });
        self.apply_headings(read, arrival_s);
    }
}

/// Due at the first time on or after each multiple of the period (with `slack`): when an
/// estimate is taken from the pipeline, in IMU time. The daemon's publications, the offline
/// replay's samples and `attituded export`'s messages all keep this one schedule, so that a
/// replay of a recording samples the instants the daemon published.
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    period: f64,
    next: f64,
}

impl Grid {
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period: 1.0 / rate_hz,
            next: f64::NEG_INFINITY,
        }
    }

    /// The next due time (−∞ before the first).
    pub fn next(&self) -> f64 {
        self.next
    }

    /// True when `t` reached the next due time; the one after is the next multiple of the period.
    pub fn due(&mut self, t: f64, slack: f64) -> bool {
        if t + slack < self.next {
            return false;
        }
        self.next = ((t + slack) / self.period).floor() * self.period + self.period;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_counts_in_the_given_clock() {
        let mut e = Grid::new(100.0);
        let due: Vec<_> = (0..1000)
            .filter(|k| e.due(*k as f64 * 0.001, 0.0005))
            .collect();
        assert_eq!(due.len(), 100);
        assert_eq!(&due[..3], &[0, 10, 20]);
    }
}
