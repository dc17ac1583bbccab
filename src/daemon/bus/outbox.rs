//! The hand-over from the filter thread to zenoh. The filter thread pushes each typed message
//! into a bounded drop-oldest queue; it never encodes, never takes a lock held across zenoh
//! I/O and never waits on zenoh. The publishing thread takes the messages off, encodes them
//! (`contract::Encoder`), remembers each key's latest payload for late joiners, and puts it.
//!
//! Late joiners' queries are queued by the queryable's callback and answered by their own
//! thread from a copy of the latest values. A reply, and the final message a query sends when
//! it is dropped, use the querier's congestion control (zenoh's default for `get` is Block),
//! so on a querier's stalled link they wait up to zenoh's block timeout (5 s) while holding
//! that link's transmit lock. Only the answering thread may do that: the callback, which runs
//! on zenoh's receive threads, never replies and never drops a query. Two such waits on one
//! link at once would also stall zenoh's (single) transmit thread, and every other peer with
//! it, when zenoh closes the link.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::query::Query;

use crate::contract::Message;
use crate::contract::messages::PublishStatus;
use crate::daemon::bus::latest::Latest;
use crate::daemon::bus::publish::Publishers;
use crate::daemon::bus::zenoh_links::LinkWatch;
use crate::daemon::outputs::stream_out::StreamOutputs;
use crate::daemon::plumbing::queue::DropOldestQueue;
use crate::daemon::plumbing::ratelimit::RateLimit;

/// Messages waiting for the publishing thread: a second of output at the default rates.
pub const OUTBOX_CAPACITY: usize = 256;
/// Queries waiting for an answer (a few MB at most). Beyond this (a flood while answers are
/// held up) the callback has to drop a query itself, on zenoh's receive thread.
pub const QUERY_CAPACITY: usize = 16384;
/// How long the threads sleep between looks at their queue when idle.
const POLL: Duration = Duration::from_millis(200);

/// What the filter thread hands over.
pub enum Outgoing {
    Put(Message),
    Stop,
}

/// Counters shared by the filter thread (which reports them), the publishing thread and the
/// queryable.
#[derive(Default)]
pub struct Counts {
    put_failures: AtomicU64,
    queries: AtomicU64,
    queries_dropped: AtomicU64,
    queries_waiting: AtomicUsize,
    stop_answers: AtomicBool,
}

/// The filter thread's end: pushes, never blocks.
#[derive(Clone)]
pub struct Outbox {
    queue: Arc<DropOldestQueue<Outgoing>>,
    asked: Sender<Query>,
    counts: Arc<Counts>,
}

/// The answering thread's end of the query queue.
pub struct Questions(Receiver<Query>);

impl Outbox {
    pub fn new() -> (Self, Questions) {
        let (asked, questions) = std::sync::mpsc::channel();
        let outbox = Self {
            queue: Arc::new(DropOldestQueue::new(OUTBOX_CAPACITY)),
            asked,
            counts: Arc::default(),
        };
        (outbox, Questions(questions))
    }

    /// Hands a message over (drops the oldest waiting one when full). The publishing thread
    /// names the session in it (`zid`) and encodes it.
    pub fn push(&self, msg: Message) {
        self.queue.push(Outgoing::Put(msg));
    }

    /// The queryable's callback: queue the query for the answering thread, never waiting.
    pub fn ask(&self, query: Query) {
        let c = &self.counts;
        c.queries.fetch_add(1, Ordering::Relaxed);
        let sent = c.queries_waiting.fetch_add(1, Ordering::Relaxed) < QUERY_CAPACITY
            && self.asked.send(query).is_ok();
        if !sent {
            // The query is dropped here, unanswered: the last resort under a flood.
            c.queries_waiting.fetch_sub(1, Ordering::Relaxed);
            c.queries_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Tells both threads to stop (the publishing thread after what is queued).
    pub fn stop(&self) {
        self.queue.push(Outgoing::Stop);
        self.counts.stop_answers.store(true, Ordering::Relaxed);
    }

    pub fn status(&self) -> PublishStatus {
        PublishStatus {
            capacity: self.queue.capacity(),
            drops: self.queue.dropped(),
            max_depth: self.queue.max_depth(),
            put_failures: self.counts.put_failures.load(Ordering::Relaxed),
            queries: self.counts.queries.load(Ordering::Relaxed),
            queries_dropped: self.counts.queries_dropped.load(Ordering::Relaxed),
        }
    }
}

/// The publishing thread's loop: puts until `Outgoing::Stop`, handing the byte-stream
/// outputs (if any) their copy of each message first and their counters to each status, with
/// the session's connections as `links` last saw them.
pub fn run_publisher(
    outbox: Outbox,
    mut publishers: Publishers,
    latest: Arc<Mutex<Latest>>,
    mut streams: Option<StreamOutputs>,
    links: Arc<LinkWatch>,
) {
    let mut warnings = RateLimit::default();
    // Puts one message; a failure is counted, and logged at a limited rate.
    let mut put = |publishers: &mut Publishers, msg: Message| {
        if let Err(e) = publishers.put(msg, &latest) {
            outbox.counts.put_failures.fetch_add(1, Ordering::Relaxed);
            if let Some(held) = warnings.allow(Instant::now()) {
                tracing::warn!("{e} ({held} similar held back)");
            }
        }
    };
    // The shore router's returns seen so far, and the last telemetry sample: when the router
    // comes back, that sample goes out at once, so the shore is current without waiting up to
    // a telemetry period for the next one (docs/telemetry-link.md §6).
    let mut connects = links.router_connects();
    let mut last_telemetry: Option<Message> = None;
    loop {
        let now = links.router_connects();
        if now != connects {
            connects = now;
            if let Some(msg) = last_telemetry.clone() {
                put(&mut publishers, msg);
            }
        }
        match outbox.queue.pop_timeout(POLL) {
            Some(Outgoing::Put(mut msg)) => {
                if matches!(msg, Message::Telemetry(_)) {
                    last_telemetry = Some(msg.clone());
                }
                if let Message::Status(st) = &mut msg {
                    st.zenoh = links.status();
                    if let Some(s) = &streams {
                        st.outputs = s.status();
                    }
                }
                if let Some(s) = &mut streams {
                    s.feed(&msg);
                }
                put(&mut publishers, msg);
            }
            Some(Outgoing::Stop) => break,
            None => {}
        }
    }
    if let Some(s) = streams {
        s.stop();
    }
}

/// The answering thread's loop: replies to queued queries until told to stop. A reply may
/// wait (its congestion control is the querier's); only this thread waits, and each query is
/// dropped here, after its replies.
pub fn run_answers(outbox: Outbox, questions: Questions, latest: Arc<Mutex<Latest>>) {
    while !outbox.counts.stop_answers.load(Ordering::Relaxed) {
        let query = match questions.0.recv_timeout(POLL) {
            Ok(q) => q,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        outbox
            .counts
            .queries_waiting
            .fetch_sub(1, Ordering::Relaxed);
        let answers = match latest.lock() {
            Ok(l) => l.matching(query.key_expr()),
            Err(poisoned) => poisoned.into_inner().matching(query.key_expr()),
        };
        for (key, payload, encoding) in answers {
            let _ = query.reply(key, payload).encoding(encoding).wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::messages::GyroBiasMsg;

    #[test]
    fn a_full_outbox_drops_the_oldest_and_counts_without_blocking() {
        let (o, _questions) = Outbox::new();
        let msg = GyroBiasMsg {
            imu_time_s: 0.0,
            time_unix_s: 0.0,
            bias_dps: [0.0; 3],
            std_dps: [0.0; 3],
            converged: false,
            zid: None,
        };
        for _ in 0..(OUTBOX_CAPACITY + 10) {
            o.push(Message::GyroBias(msg.clone()));
        }
        let s = o.status();
        assert_eq!(s.drops, 10);
        assert_eq!(s.max_depth, OUTBOX_CAPACITY as u64);
    }
}
