//! The byte-stream outputs' thread: NMEA 0183, TSS1 and Signal K (`crate::outputs`), each
//! written to its sinks (`sinks`). The publishing thread hands it the attitude and status
//! messages through a bounded drop-oldest queue and never waits for it; this thread encodes
//! and writes without blocking, so a reader on the other end of a socket or a serial line
//! can slow nothing but itself. Its counters go out in `status.outputs`, filled in by the
//! publishing thread.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::config::Config;
use super::queue::DropOldestQueue;
use super::sinks::Sink;
use crate::contract::Message;
use crate::contract::messages::OutputStatus;
use crate::outputs::StreamEncoder;
use crate::outputs::config::Sinks;
use crate::outputs::nmea0183::Nmea0183;
use crate::outputs::signalk::SignalK;
use crate::outputs::tss1::Tss1;

/// Messages waiting for the thread: a second of attitude at the default rate.
const CAPACITY: usize = 128;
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
    queue: Arc<DropOldestQueue<Job>>,
    status: Arc<Mutex<Vec<OutputStatus>>>,
    thread: JoinHandle<()>,
}

/// The configured profiles with their sinks (none: no thread is started).
fn outputs(cfg: &Config) -> Vec<Output> {
    let o = &cfg.outputs;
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
        Box::new(Nmea0183::new(&o.nmea0183, cfg.compass.declination_deg)),
        o.nmea0183.sinks(),
    );
    add(Box::new(Tss1::new(&o.tss1)), o.tss1.sinks());
    add(Box::new(SignalK::new(&o.signalk)), o.signalk.sinks());
    all
}

impl StreamOutputs {
    /// Starts the thread when any byte-stream profile has a sink; None otherwise.
    pub fn start(cfg: &Config) -> std::io::Result<Option<Self>> {
        let mut outs = outputs(cfg);
        if outs.is_empty() {
            return Ok(None);
        }
        let now = Instant::now();
        for s in outs.iter_mut().flat_map(|o| o.sinks.iter_mut()) {
            s.service(now);
        }
        let status = Arc::new(Mutex::new(snapshot(&outs)));
        let queue = Arc::new(DropOldestQueue::new(CAPACITY));
        let (q, st) = (queue.clone(), status.clone());
        let thread = std::thread::Builder::new()
            .name("outputs".into())
            .spawn(move || run(outs, &q, &st))?;
        Ok(Some(Self {
            queue,
            status,
            thread,
        }))
    }

    /// Hands a message over when a byte-stream profile can use it (attitude, status);
    /// never waits (the oldest waiting one is dropped when full).
    pub fn feed(&self, msg: &Message) {
        if matches!(msg, Message::Attitude(_) | Message::Status(_)) {
            self.queue.push(Job::Encode(msg.clone()));
        }
    }

    /// Every sink's counters, as of the thread's latest message.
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
        let snap = snapshot(&outs);
        match status.lock() {
            Ok(mut s) => *s = snap,
            Err(poisoned) => *poisoned.into_inner() = snap,
        }
    }
}
