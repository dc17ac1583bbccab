//! The byte-stream outputs' thread: NMEA 0183, TSS1 and Signal K (`crate::outputs`), each
//! written to its sinks (`sinks`). The publishing thread hands it the attitude and status
//! messages through a bounded drop-oldest queue and never waits for it; this thread encodes
//! and writes without blocking, so a reader on the other end of a socket or a serial line
//! can slow nothing but itself. Its counters go out in `status.outputs`, filled in by the
//! publishing thread.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::contract::Message;
use crate::contract::messages::OutputStatus;
use crate::daemon::outputs::sinks::Sink;
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::outputs::StreamEncoder;
use crate::outputs::config::{OutputsConfig, Sinks};
use crate::outputs::nmea0183::Nmea0183;
use crate::outputs::rate::Every;
use crate::outputs::signalk::SignalK;
use crate::outputs::tss1::Tss1;

/// Messages waiting for the thread: a second of attitude at the default rate (100 Hz) with
/// its frames' motion (heave is on by default: a motion message precedes each attitude).
const CAPACITY: usize = 256;
/// How often sinks that are not open are retried and TCP clients accepted, at most.
const SERVICE: Duration = Duration::from_millis(100);

enum Job {
    Encode(Message),
    Stop,
}

/// One profile and where it goes.
struct Output {
    encoder: Box<dyn StreamEncoder>,
    sinks: Vec<Sink>,
}

/// The running thread.
pub struct StreamOutputs {
    /// Attitudes go to the thread at the fastest profile's rate, no faster: at 1 kHz
    /// attitude and 10 Hz NMEA the thread would otherwise wake a thousand times a second
    /// for nothing.
    gate: Every,
    queue: Arc<DropOldestQueue<Job>>,
    status: Arc<Mutex<Vec<OutputStatus>>>,
    thread: JoinHandle<()>,
}

/// The configured profiles with their sinks (none: no thread is started); NMEA 0183 makes
/// magnetic headings with the compass's `declination_deg`.
fn outputs(o: &OutputsConfig, declination_deg: f64) -> Vec<Output> {
    let mut all = Vec::new();
    let mut add = |encoder: Box<dyn StreamEncoder>, sinks: Sinks| {
        let name = encoder.name();
        let mut list = Vec::new();
        if let Some(a) = &sinks.udp {
            list.push(Sink::udp(name, a));
        }
        if let Some(a) = &sinks.tcp_listen {
            list.push(Sink::tcp(name, a));
        }
        if let Some(p) = &sinks.serial {
            list.push(Sink::serial(name, p.clone(), sinks.baud));
        }
        if !list.is_empty() {
            all.push(Output {
                encoder,
                sinks: list,
            });
        }
    };
    add(
        Box::new(Nmea0183::new(&o.nmea0183, declination_deg)),
        o.nmea0183.sinks(),
    );
    add(Box::new(Tss1::new(&o.tss1)), o.tss1.sinks());
    add(Box::new(SignalK::new(&o.signalk)), o.signalk.sinks());
    all
}

impl StreamOutputs {
    /// Starts the thread when any byte-stream profile has a sink; None otherwise.
    pub fn start(o: &OutputsConfig, declination_deg: f64) -> std::io::Result<Option<Self>> {
        let mut outs = outputs(o, declination_deg);
        if outs.is_empty() {
            return Ok(None);
        }
        let now = Instant::now();
        for s in outs.iter_mut().flat_map(|o| o.sinks.iter_mut()) {
            s.service(now);
        }
        let fastest = outs.iter().map(|o| o.encoder.rate_hz()).fold(0.0, f64::max);
        let status = Arc::new(Mutex::new(snapshot(&outs)));
        let queue = Arc::new(DropOldestQueue::new(CAPACITY));
        let (q, st) = (queue.clone(), status.clone());
        let thread = std::thread::Builder::new()
            .name("outputs".into())
            .spawn(move || run(outs, &q, &st))?;
        Ok(Some(Self {
            gate: Every::new(fastest),
            queue,
            status,
            thread,
        }))
    }

    /// Hands a message over when a byte-stream profile can use it (a status; an attitude, and
    /// the motion of its frame, due at the fastest profile's rate); never waits (the oldest
    /// waiting one is dropped when full).
    pub fn feed(&mut self, msg: &Message) {
        let wanted = match msg {
            Message::Attitude(a) => self.gate.due(a.imu_time_s),
            // A frame's motion comes just before its attitude: handed over when that attitude
            // will be (the gate asked without moving it on).
            Message::Motion(m) => self.gate.clone().due(m.imu_time_s),
            Message::Status(_) => true,
            _ => false,
        };
        if wanted {
            self.queue.push(Job::Encode(msg.clone()));
        }
    }

    /// Every sink's counters, at most 0.1 s old.
    pub fn status(&self) -> Vec<OutputStatus> {
        let mut s = match self.status.lock() {
            Ok(s) => s.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        };
        // Messages this side dropped before the thread saw them count against every sink.
        let lost = self.queue.dropped();
        for o in &mut s {
            o.dropped += lost;
        }
        s
    }

    /// Stops the thread after what is queued.
    pub fn stop(self) {
        self.queue.push(Job::Stop);
        if self.thread.join().is_err() {
            tracing::error!("outputs thread panicked");
        }
    }
}

fn snapshot(outs: &[Output]) -> Vec<OutputStatus> {
    outs.iter()
        .flat_map(|o| o.sinks.iter().map(|s| s.status().clone()))
        .collect()
}

fn run(mut outs: Vec<Output>, queue: &DropOldestQueue<Job>, status: &Mutex<Vec<OutputStatus>>) {
    let mut frames = Vec::new();
    let mut serviced = Instant::now();
    loop {
        let job = queue.pop_timeout(SERVICE);
        let now = Instant::now();
        if now.duration_since(serviced) >= SERVICE {
            serviced = now;
            for s in outs.iter_mut().flat_map(|o| o.sinks.iter_mut()) {
                s.service(now);
            }
            // The counters for `status.outputs` (1 Hz): ten times a second is fresh enough,
            // and spares a copy of every sink's strings per message.
            publish(&outs, status);
        }
        match job {
            Some(Job::Encode(msg)) => {
                for o in &mut outs {
                    frames.clear();
                    o.encoder.encode(&msg, &mut frames);
                    for s in &mut o.sinks {
                        s.write(&frames, now);
                    }
                }
            }
            Some(Job::Stop) => break,
            None => {}
        }
    }
    publish(&outs, status);
}

fn publish(outs: &[Output], status: &Mutex<Vec<OutputStatus>>) {
    let snap = snapshot(outs);
    match status.lock() {
        Ok(mut s) => *s = snap,
        Err(poisoned) => *poisoned.into_inner() = snap,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::messages::{AttitudeMsg, FilterState};
    use crate::outputs::config::OutputsConfig;

    fn attitude(t: f64) -> Message {
        Message::Attitude(AttitudeMsg {
            imu_time_s: t,
            time_unix_s: 1.8e9 + t,
            roll_deg: 3.0 * (t * 0.7).sin(),
            pitch_deg: 1.0,
            yaw_deg: (10.0 * t) % 360.0,
            rate_dps: [1.0, 2.0, 10.0],
            std_deg: [0.05, 0.05, 0.5],
            status: FilterState::Converged,
            zid: None,
        })
    }

    /// What each profile sends from 10 s of 1 kHz attitudes, fed every message or only those
    /// a gate at its fastest rate lets through, as `feed` does: the same frames.
    #[test]
    fn the_gate_at_the_fastest_rate_loses_no_frame_of_any_profile() {
        let mut cfg = OutputsConfig::default();
        cfg.nmea0183.phtro_hz = 5.0;
        // (At 1 Hz or less an output's grid has a millisecond of slack or more, so fed every
        // 1 kHz message it may send a millisecond early; gated, it sends on the grid.)
        cfg.nmea0183.hdg_hz = 2.0;
        let make = || -> Vec<Box<dyn StreamEncoder>> {
            vec![
                Box::new(Nmea0183::new(&cfg.nmea0183, 3.0)),
                Box::new(Tss1::new(&cfg.tss1)),
                Box::new(SignalK::new(&cfg.signalk)),
            ]
        };
        let (mut all, mut gated) = (make(), make());
        let fastest = gated.iter().map(|e| e.rate_hz()).fold(0.0, f64::max);
        assert_eq!(fastest, 100.0, "TSS1's default");
        let mut gate = Every::new(fastest);
        let (mut a, mut g) = (vec![Vec::new(); 3], vec![Vec::new(); 3]);
        let mut passed = 0;
        for k in 0..10_000 {
            let msg = attitude(k as f64 * 0.001);
            for (e, out) in all.iter_mut().zip(&mut a) {
                e.encode(&msg, out);
            }
            let Message::Attitude(m) = &msg else {
                unreachable!()
            };
            if gate.due(m.imu_time_s) {
                passed += 1;
                for (e, out) in gated.iter_mut().zip(&mut g) {
                    e.encode(&msg, out);
                }
            }
        }
        assert_eq!(passed, 1000, "a tenth of the messages reach the thread");
        for (i, (a, g)) in a.iter().zip(&g).enumerate() {
            assert!(!a.is_empty(), "profile {i} sent nothing");
            let text = |v: &[Vec<u8>]| -> Vec<String> {
                v.iter()
                    .map(|f| String::from_utf8_lossy(f).into_owned())
                    .collect()
            };
            let first = a.iter().zip(g).position(|(x, y)| x != y);
            assert!(
                a.len() == g.len() && first.is_none(),
                "profile {i}: {} frames against {} gated, first difference at {first:?}: {:?}",
                a.len(),
                g.len(),
                first.map(|k| (
                    text(&a[k..(k + 3).min(a.len())]),
                    text(&g[k..(k + 3).min(g.len())])
                ))
            );
        }
        // NMEA at 10 Hz × 3 sentences + 5 Hz + 2 Hz, TSS1 at 100 Hz, Signal K at 10 Hz.
        assert_eq!([a[0].len(), a[1].len(), a[2].len()], [370, 1000, 100]);
    }
}
