//! The filter thread: a dedicated `std::thread` that takes stamped chunks off the queue, runs
//! them through the pipeline (framers, estimator) and publishes. Publication rates are counted
//! in IMU time (docs/interface.md §1.3); status also goes out on the host clock while the IMU is silent, so a
//! dead sensor is still reported.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::config::Config;
use crate::contract::Message;
use crate::contract::messages::{
    AttitudeMsg, FilterStatusMsg, GnssStatus, GyroBiasMsg, Health, MotionMsg, QueueStatus,
    SensorStatus, SourceStatus, StatusMsg, TelemetryMsg, ZenohStatus,
};
use crate::daemon::bus::outbox::Outbox;
use crate::daemon::input::health::{PortHealth, PortState};
use crate::daemon::input::input_watch::{UndecodableWatch, rate_reason};
use crate::daemon::input::serial::{Input, unix_now_s};
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::daemon::plumbing::ratelimit::RateLimit;
use crate::filter::FilterStatus;
use crate::pipeline::{Event, Grid, Pipeline};
use crate::protocol::compass::DeclinationUse;
use crate::protocol::source::SourceSelector;
use crate::stream::{Chunk, PerPort, Port};

/// How long the thread waits for input before doing its housekeeping.
const POLL: Duration = Duration::from_millis(50);

/// When the filter thread must be awake: when the IMU read bringing the next frame due for
/// publication (IMU time `due_s`) arrives, from half a frame before that frame's earliest
/// arrival: its IMU time plus the stream's own host offset (`Estimator::host_offset_s`, the
/// least over the last second or so: reads come late, never early). Until that read, the
/// thread sleeps and the reads queue up; it then takes them all at once (and at least every
/// `POLL`). An offset that grew (frames lost, a host stall) makes it wake early for a while,
/// which costs wake-ups, never a late publication. Any read wakes it while no offset or no due
/// time is known yet.
fn wake_from(due_s: f64, host_offset_s: Option<f64>, period_s: f64) -> f64 {
    let from = host_offset_s.map_or(f64::NEG_INFINITY, |o| due_s + o - 0.5 * period_s);
    if from.is_finite() {
        from
    } else {
        f64::NEG_INFINITY
    }
}

/// Everything the thread needs.
pub struct FilterThread {
    pub cfg: Config,
    pub queue: Arc<DropOldestQueue<Input>>,
    /// Where messages go: the publishing thread takes them from here.
    pub outbox: Outbox,
    /// Each stream's port state, shared with its serial task.
    pub health: PerPort<Arc<PortHealth>>,
    pub epoch: Instant,
    /// Called after each frame with the latest frame time (monotonic s); the watchdog uses it.
    pub on_frame: Option<Box<dyn FnMut(f64) + Send>>,
    /// Every chunk, in the order the filter takes them, is also written here.
    pub recorder: Option<crate::daemon::persist::recorder::Recorder>,
    /// The warm-start state file (None: not kept, and no `state` status beyond defaults).
    pub state: Option<crate::daemon::persist::state_file::Persistence>,
}

struct Counters {
    /// When each stream last gave a sample (monotonic s): for the IMU a frame the estimator
    /// took, for the others a decoded frame (a heading).
    last_sample_mono: PerPort<Option<f64>>,
    imu_frames_at_status: u64,
    headings_at_status: u64,
    gnss_reports_at_status: u64,
    /// Host UTC at arrival minus fix UTC of the latest timed GNSS report, s.
    gnss_fix_delay_s: Option<f64>,
    status_mono: f64,
    /// Re-initialisations already logged.
    reinits_logged: u64,
    /// Warnings about each stream's bad input.
    input_errors: PerPort<RateLimit>,
    undecodable: UndecodableWatch,
    undecodable_warnings: RateLimit,
    /// Whether the compass sources disagreed at the last status (warned once when it starts).
    sources_disagreed: bool,
    /// Whether a magnetic heading without declination was warned of (once).
    undeclined_warned: bool,
}

impl FilterThread {
    /// Runs until `Input::Shutdown`.
    pub fn run(mut self) {
        let ft = &self.cfg.filter_thread;
        if let Some(p) = ft.realtime_priority {
            match crate::daemon::plumbing::realtime::set_fifo_priority(p) {
                Ok(()) => tracing::info!("filter thread: SCHED_FIFO priority {p}"),
                Err(e) => tracing::warn!(
                    "filter thread: SCHED_FIFO priority {p} not permitted ({e}); running with normal scheduling"
                ),
            }
        }
        if let Some(cpu) = ft.cpu {
            match crate::daemon::plumbing::realtime::pin_to_cpu(cpu) {
                Ok(()) => tracing::info!("filter thread: pinned to CPU {cpu}"),
                Err(e) => tracing::warn!("filter thread: cannot pin to CPU {cpu} ({e})"),
            }
        }
        // What a replay of the recording builds from its estimator.toml.
        let mut pipeline = self.cfg.replay_settings().pipeline();
        let mut keeper = self.state.take();
        if let Some(b) = keeper.as_mut().and_then(|k| k.take_warm()) {
            pipeline.estimator.warm_start(b);
        }
        if let Some(c) = keeper.as_mut().and_then(|k| k.take_warm_deviation()) {
            pipeline.estimator.warm_start_deviation(c);
        }
        if let Some(a) = keeper.as_mut().and_then(|k| k.take_warm_accel()) {
            pipeline.estimator.warm_start_accel(a);
        }
        let p = &self.cfg.publish;
        let slack = 0.5 / self.cfg.estimator.imu_rate_hz;
        let (mut att, mut bias, mut status, mut telem) = (
            Grid::new(p.attitude_rate_hz),
            Grid::new(p.gyro_bias_rate_hz),
            Grid::new(p.status_rate_hz),
            Grid::new(p.telemetry_rate_hz),
        );
        let status_period_s = 1.0 / p.status_rate_hz;
        let compass_silence_s = self.cfg.compass.silence_timeout_s;
        let mut c = Counters {
            last_sample_mono: PerPort::default(),
            imu_frames_at_status: 0,
            headings_at_status: 0,
            gnss_reports_at_status: 0,
            gnss_fix_delay_s: None,
            status_mono: 0.0,
            reinits_logged: 0,
            input_errors: PerPort::default(),
            undecodable: UndecodableWatch::new(self.cfg.imu.format.frame_len()),
            undecodable_warnings: RateLimit::default(),
            sources_disagreed: false,
            undeclined_warned: false,
        };
        let mut batch = std::collections::VecDeque::new();
        let period_s = 1.0 / self.cfg.estimator.imu_rate_hz;
        let batch_reads = self.cfg.filter_thread.batch_reads;
        'run: loop {
            // Asleep until the IMU read that should bring the next frame anything is due at.
            let due = att
                .next()
                .min(bias.next())
                .min(telem.next())
                .min(status.next());
            let wake_from = if batch_reads {
                wake_from(due, pipeline.estimator.host_offset_s(), period_s)
            } else {
                f64::NEG_INFINITY
            };
            self.queue
                .take_due(wake_from, Instant::now() + POLL, &mut batch);
            while let Some(input) = batch.pop_front() {
                let (chunk, utc_s) = match input {
                    Input::Shutdown => break 'run,
                    Input::Bytes { chunk, utc_s } => (chunk, utc_s),
                };
                if let Some(r) = self.recorder.as_mut() {
                    r.chunk(chunk.t_s, utc_s, chunk.port, &chunk.bytes);
                }
                let mut due_status = false;
                self.feed(&mut pipeline, &chunk, &mut c, |est, pubs, counters| {
                    let t = est.imu_time_s();
                    let Some(e) = est.estimate() else {
                        due_status |= status.due(t, slack);
                        return;
                    };
                    if let Some(k) = keeper.as_mut() {
                        k.on_frame(est, &e, utc_s);
                    }
                    if att.due(t, slack) {
                        // Heave first: a byte-stream output (TSS1) carries it with this frame's
                        // attitude.
                        if let Some(m) = est.motion() {
                            let msg = MotionMsg::new(e.imu_time_s, m, utc_s);
                            pubs.push(Message::Motion(Box::new(msg)));
                        }
                        pubs.push(Message::Attitude(AttitudeMsg::new(&e, utc_s)));
                    }
                    if bias.due(t, slack) {
                        pubs.push(Message::GyroBias(GyroBiasMsg::new(&e, utc_s)));
                    }
                    if telem.due(t, slack) {
                        // This frame just arrived, so the IMU is up; the compass is up when a
                        // heading came within its silence timeout.
                        let compass_ok = counters.last_sample_mono[Port::Compass]
                            .is_some_and(|h| chunk.t_s - h <= compass_silence_s);
                        pubs.push(Message::Telemetry(TelemetryMsg::new(
                            &e, utc_s, true, compass_ok,
                        )));
                    }
                    due_status |= status.due(t, slack);
                });
                if chunk.port == Port::Gnss {
                    if let Some(fix) = pipeline.gnss_fix_utc_s.take() {
                        c.gnss_fix_delay_s = Some(utc_s - fix);
                    }
                }
                if due_status {
                    self.publish_status(&pipeline, &mut c, status_period_s, keeper.as_mut());
                }
            }
            // Host-clock status while the IMU is silent.
            let now = self.epoch.elapsed().as_secs_f64();
            let imu_silent =
                c.last_sample_mono[Port::Imu].is_none_or(|t| now - t > status_period_s);
            if imu_silent && now - c.status_mono >= status_period_s {
                self.publish_status(&pipeline, &mut c, status_period_s, keeper.as_mut());
            }
        }
        if let Some(mut r) = self.recorder.take() {
            if let Err(e) = r.close() {
                tracing::error!("recording: {e}");
            }
        }
        if let Some(k) = keeper {
            k.finish(&pipeline.estimator);
        }
        tracing::info!("filter thread: stopped");
    }

    fn feed(
        &mut self,
        pipeline: &mut Pipeline,
        chunk: &Chunk,
        c: &mut Counters,
        mut on_frame: impl FnMut(&crate::estimator::Estimator, &mut Vec<Message>, &mut Counters),
    ) {
        let mut pubs = Vec::new();
        let watchdog = &mut self.on_frame;
        let health = &self.health;
        let t_s = chunk.t_s;
        let pipeline_failover_s = self.cfg.compass.failover_s;
        let frames_before = pipeline.frames(chunk.port);
        // What a user must act on is a warning (rate-limited); normal traffic (sentences and
        // gpsd reports not read here) is debug.
        let warn = |port: Port, e: &dyn std::fmt::Display, normal: bool, c: &mut Counters| {
            if normal {
                tracing::debug!("{port} {}: {e}", health[port].path);
            } else if let Some(held) = c.input_errors[port].allow(Instant::now()) {
                tracing::warn!(
                    "{port} {}: {e} ({held} similar held back)",
                    health[port].path
                );
            }
        };
        pipeline.push(chunk.port, &chunk.bytes, t_s, |ev| match ev {
            Event::Frame(est) => {
                c.last_sample_mono[Port::Imu] = Some(t_s);
                log_reinit(est, c);
                if let Some(w) = watchdog.as_mut() {
                    w(t_s);
                }
                on_frame(est, &mut pubs, c);
            }
            Event::ImuError(e) => warn(Port::Imu, &e, false, c),
            Event::CompassError(e) => warn(Port::Compass, &e, e.is_normal_traffic(), c),
            Event::GnssError(e) => warn(Port::Gnss, &e, e.is_normal_traffic(), c),
            Event::HeadingSource {
                selected,
                replaced: None,
            } => tracing::info!(
                "compass {}: headings from {selected}",
                health[Port::Compass].path
            ),
            Event::HeadingSource {
                selected,
                replaced: Some(old),
            } => tracing::warn!(
                "compass {}: {old} gave no heading for {} s; headings now from {selected}",
                health[Port::Compass].path,
                pipeline_failover_s
            ),
            Event::GnssSource {
                selected,
                replaced: None,
            } => tracing::info!("gnss {}: fixes from {selected}", health[Port::Gnss].path),
            Event::GnssSource {
                selected,
                replaced: Some(old),
            } => tracing::warn!(
                "gnss {}: {old} gave no fix for {} s; fixes now from {selected}",
                health[Port::Gnss].path,
                crate::pipeline::DEFAULT_FAILOVER_S
            ),
            Event::Declination { deg, source } => match deg {
                Some(d) => tracing::info!(
                    "compass {}: magnetic headings corrected by a declination of {d:+.2} deg \
                     ({})",
                    health[Port::Compass].path,
                    source.as_str()
                ),
                None => tracing::info!(
                    "compass {}: no declination known for magnetic headings",
                    health[Port::Compass].path
                ),
            },
        });
        self.publish(pubs);
        let decoded = pipeline.frames(chunk.port) - frames_before;
        if chunk.port != Port::Imu && decoded > 0 {
            c.last_sample_mono[chunk.port] = Some(t_s);
        }
        if chunk.port == Port::Imu {
            let seen = c.undecodable.on_bytes(t_s, chunk.bytes.len(), decoded);
            if let Some(u) = seen {
                if let Some(held) = c.undecodable_warnings.allow(Instant::now()) {
                    tracing::warn!(
                        "imu {}: {} bytes in {:.1} s and no frame decodes: wrong format \
                         (configured {}) or baud (configured {})? ({held} similar held back)",
                        self.health[Port::Imu].path,
                        u.bytes,
                        u.secs,
                        self.cfg.imu.format.as_str(),
                        self.cfg.imu.baud
                    );
                }
            }
        }
    }

    /// `msgs` to the publishing thread, in order; and to the recording's MCAP when it takes
    /// them (after the hand-over: publishing does not wait for the disk).
    fn publish(&mut self, msgs: Vec<Message>) {
        match self.recorder.as_mut().filter(|r| r.takes_messages()) {
            Some(r) => {
                for m in &msgs {
                    self.outbox.push(m.clone());
                }
                r.messages(&msgs);
            }
            None => msgs.into_iter().for_each(|m| self.outbox.push(m)),
        }
    }

    fn publish_status(
        &mut self,
        pipeline: &Pipeline,
        c: &mut Counters,
        period_s: f64,
        keeper: Option<&mut crate::daemon::persist::state_file::Persistence>,
    ) {
        let now = self.epoch.elapsed().as_secs_f64();
        let est = &pipeline.estimator;
        let stats = est.stats();
        let state = keeper.map(|k| {
            k.on_stats(&stats);
            k.status(now)
        });
        let kvh = pipeline.imu.stats();
        let cs = pipeline.compass.stats();
        let gs = *pipeline.gnss.stats();
        let elapsed = (now - c.status_mono).max(period_s * 0.5);
        let imu_silent_s = c.last_sample_mono[Port::Imu].map_or(f64::INFINITY, |t| now - t);
        let mut st = est.status_with_imu_silence(imu_silent_s);
        if self.health[Port::Imu].state() != PortState::Open && est.running() {
            st = FilterStatus::Degraded;
        }
        let mut health = Health::from(st);
        // The frame rate over this period against the configured one, once a period has
        // started with frames flowing (not the start-up period).
        let imu_rate_hz = (kvh.frames - c.imu_frames_at_status) as f64 / elapsed;
        let nominal_hz = self.cfg.estimator.imu_rate_hz;
        let mut health_reasons = Vec::new();
        if c.imu_frames_at_status > 0 {
            if let Some(r) = rate_reason(imu_rate_hz, nominal_hz) {
                health_reasons.push(r);
            }
        }
        let undecodable = c.undecodable.active(now);
        if undecodable {
            health_reasons.push(format!(
                "imu_undecodable: bytes arrive, no frame decodes: wrong format (configured {}) \
                 or baud (configured {})?",
                self.cfg.imu.format.as_str(),
                self.cfg.imu.baud
            ));
        }
        let selector = &pipeline.heading_sources;
        let disagreeing: Vec<String> = selector
            .disagreeing()
            .map(|s| {
                format!(
                    "compass_sources_disagree: {} is {:+.1} deg from {} (beyond their σ, {:.1} deg)",
                    s.name,
                    s.mean_difference_deg.unwrap_or(f64::NAN),
                    selector.selected().map_or("none".into(), |n| n.to_string()),
                    std::f64::consts::SQRT_2 * self.cfg.estimator.noise.compass_noise_std_deg,
                )
            })
            .collect();
        if !disagreeing.is_empty() && !c.sources_disagreed {
            tracing::warn!(
                "compass {}: {}; headings are used from one instrument only \
                 (compass.source picks it)",
                self.health[Port::Compass].path,
                disagreeing.join("; ")
            );
        }
        c.sources_disagreed = !disagreeing.is_empty();
        health_reasons.extend(disagreeing);
        let declination_use = pipeline.last_declination_use;
        if declination_use == Some(DeclinationUse::Missing) {
            let reason = "compass_no_declination: magnetic headings taken as true: no HDG \
                          variation, no GNSS variation or position for WMM2025, no \
                          compass.declination_deg";
            if !c.undeclined_warned {
                c.undeclined_warned = true;
                let (refusals, why) = pipeline.declination.model_refusals();
                match why {
                    Some(w) => tracing::warn!(
                        "compass {}: {reason} (the model refused {refusals} positions; last: {w})",
                        self.health[Port::Compass].path
                    ),
                    None => tracing::warn!("compass {}: {reason}", self.health[Port::Compass].path),
                }
            }
            health_reasons.push(reason.to_owned());
        }
        if !health_reasons.is_empty() {
            health = Health::Degraded;
        }
        let sensor = |h: &PortHealth, last: Option<f64>| SensorStatus {
            port: h.path.clone(),
            state: h.state(),
            last_sample_age_s: last.map(|t| now - t),
            opens: h.opens.load(std::sync::atomic::Ordering::Relaxed),
            losses: h.losses.load(std::sync::atomic::Ordering::Relaxed),
            last_error: h.last_error(),
            ..SensorStatus::default()
        };
        let msg = StatusMsg {
            time_unix_s: unix_now_s(),
            imu_time_s: est.imu_time_s(),
            uptime_s: now,
            health,
            health_reasons,
            imu: SensorStatus {
                frames: kvh.frames,
                rate_hz: imu_rate_hz,
                nominal_rate_hz: Some(nominal_hz),
                undecodable,
                undecodable_s: c.undecodable.total_s(),
                checksum_errors: kvh.crc_errors,
                bad_input: kvh.garbage_bytes,
                seq_gaps: stats.seq_gaps,
                frames_lost: stats.frames_lost,
                wrap_gaps: stats.wrap_gaps,
                time_unresolved: stats.time_unresolved,
                non_finite: kvh.non_finite,
                ..sensor(&self.health[Port::Imu], c.last_sample_mono[Port::Imu])
            },
            compass: SensorStatus {
                frames: cs.sentences,
                rate_hz: (cs.sentences - c.headings_at_status) as f64 / elapsed,
                checksum_errors: cs.checksum_errors,
                bad_input: cs.bad_heading + cs.malformed,
                other: cs.other_sentences,
                long_sentences: cs.long_sentences,
                sources: source_list(selector),
                source_switches: selector.switches(),
                declination_deg: pipeline.compass.correction().declination_deg,
                declination_source: declination_use.map(|u| {
                    match u {
                        DeclinationUse::NotNeeded => "not_needed",
                        DeclinationUse::Sentence => "sentence",
                        DeclinationUse::Missing => "none",
                        DeclinationUse::Given => pipeline.declination.current().1.as_str(),
                    }
                    .to_owned()
                }),
                ..sensor(
                    &self.health[Port::Compass],
                    c.last_sample_mono[Port::Compass],
                )
            },
            gnss: SensorStatus {
                frames: gs.reports,
                rate_hz: (gs.reports - c.gnss_reports_at_status) as f64 / elapsed,
                checksum_errors: gs.checksum_errors,
                bad_input: gs.bad_fields + gs.malformed,
                other: gs.other,
                long_sentences: gs.long_sentences,
                sources: source_list(&pipeline.gnss_sources),
                source_switches: pipeline.gnss_sources.switches(),
                ..sensor(&self.health[Port::Gnss], c.last_sample_mono[Port::Gnss])
            },
            aiding: {
                let g = est.gnss();
                GnssStatus {
                    source: self.cfg.gnss.source.as_str().into(),
                    aiding: est.aiding().as_str().into(),
                    fix: g.fix.map(|f| f.as_str().into()),
                    speed_mps: g.speed_mps,
                    track_deg: g.track_deg,
                    speeds_used: g.stats.gnss_speeds,
                    no_fix: g.stats.gnss_no_fix,
                    lapses: g.stats.gnss_lapses,
                    speeds_refused: g.stats.gnss_speeds_refused,
                    fix_delay_s: c.gnss_fix_delay_s,
                    satellites: g.satellites,
                    hdop: g.hdop,
                    climb_mps: g.climb_mps,
                    speed_err_mps: g.speed_err_mps,
                }
            },
            filter: FilterStatusMsg::of(est, st),
            queue: QueueStatus {
                capacity: self.queue.capacity(),
                drops: self.queue.dropped(),
                max_depth: self.queue.max_depth(),
                wakeups: self.queue.takes(),
            },
            publish: self.outbox.status(),
            // The publishing thread fills in the zenoh connections, the outputs, and names
            // the session.
            zenoh: ZenohStatus::default(),
            state: state.unwrap_or_default(),
            record: self
                .recorder
                .as_ref()
                .map(|r| r.status())
                .unwrap_or_default(),
            outputs: Vec::new(),
            zid: None,
        };
        c.imu_frames_at_status = kvh.frames;
        c.headings_at_status = cs.sentences;
        c.gnss_reports_at_status = gs.reports;
        c.status_mono = now;
        self.publish(vec![Message::Status(Box::new(msg))]);
    }
}

/// Logs a re-initialisation once, with the state that caused it (at most one a frame).
fn log_reinit(est: &crate::estimator::Estimator, c: &mut Counters) {
    let n = est.reinitializations();
    if n == c.reinits_logged {
        return;
    }
    c.reinits_logged = n;
    if let Some(r) = est.last_reinit() {
        let what = match r.cause {
            crate::estimator::ReinitCause::PitchGuard => "pitch past the guard",
            crate::estimator::ReinitCause::Numerical => "numerical fault (a defect: please report)",
            crate::estimator::ReinitCause::GyroFault => {
                "a gyro fault turned the attitude beyond what the aiding brings back"
            }
        };
        tracing::warn!(
            "filter re-initialised at imu_time {:.3} s: {what}; attitude {:.3?} deg, bias {:.4?} deg/s, P diagonal [{}]",
            r.imu_time_s,
            r.attitude_deg,
            r.bias_dps,
            r.covariance_diagonal
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

/// The instruments a selector has seen, as `status` lists them.
fn source_list(selector: &SourceSelector) -> Vec<SourceStatus> {
    selector
        .sources()
        .iter()
        .map(|s| SourceStatus {
            name: s.name.to_string(),
            selected: selector.selected() == Some(s.name),
            used: s.used,
            ignored: s.ignored,
            mean_difference_deg: s.mean_difference_deg,
            disagrees: s.disagrees,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::wake_from;

    #[test]
    fn the_filter_waits_for_the_read_half_a_frame_before_the_due_frame_from_the_lowest_offset() {
        // No frame yet, or nothing due yet: any read wakes it.
        assert_eq!(wake_from(1.0, None, 0.001), f64::NEG_INFINITY);
        assert_eq!(
            wake_from(f64::NEG_INFINITY, Some(10.0), 0.001),
            f64::NEG_INFINITY
        );
        // The stream's own offset (host − IMU time), less half a frame.
        assert!(
            (wake_from(0.010, Some(10.0001), 0.001) - (10.0001 + 0.010 - 0.0005)).abs() < 1e-12
        );
    }
}
