//! The bounded queues between the daemon's threads. A producer never blocks: when full, the
//! oldest entry is dropped and counted (a late IMU chunk is worth less than a fresh one). A
//! producer wakes the consumer only when the consumer waits for what it brings: with
//! [`DropOldestQueue::push`] whenever it waits; with [`DropOldestQueue::push_at`] only once
//! the consumer's next instant of interest has come ([`DropOldestQueue::take_due`]), so a
//! filter thread that publishes at 100 Hz wakes about 100 times a second, not at every read.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A consumer of [`DropOldestQueue::take_due`] is woken once this many entries wait, whatever
/// their stamps (bounds the batch when nothing is due for long).
pub const MAX_BATCH: usize = 64;

/// What an entry asks of a consumer waiting in [`DropOldestQueue::take_due`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Urgency {
    /// Wake it now.
    Now,
    /// Wake it when `at` (the entry's stamp, in the consumer's clock) reaches the instant it
    /// waits for.
    At(f64),
    /// Let it come at its own time.
    Whenever,
}

impl Urgency {
    fn wakes(self, from: f64) -> bool {
        match self {
            Urgency::Now => true,
            Urgency::At(t) => t >= from,
            Urgency::Whenever => false,
        }
    }
}

struct Inner<T> {
    items: VecDeque<(T, Urgency)>,
    /// The consumer sleeps on `ready`, waiting for an entry that wakes it from `wake_from`.
    waiting: bool,
    /// It waits in `pop_timeout`: any entry wakes it.
    wake_on_any: bool,
    wake_from: f64,
}

impl<T> Inner<T> {
    /// Whether what is queued is worth waking for.
    fn due(&self) -> bool {
        self.items.len() >= MAX_BATCH || self.items.iter().any(|(_, u)| u.wakes(self.wake_from))
    }
}

/// A drop-oldest multi-producer, single-consumer queue.
pub struct DropOldestQueue<T> {
    inner: Mutex<Inner<T>>,
    ready: Condvar,
    capacity: usize,
    dropped: AtomicU64,
    max_depth: AtomicU64,
    /// Returns of `take_due`.
    takes: AtomicU64,
}

impl<T> DropOldestQueue<T> {
    pub fn new(capacity: usize) -> Self {
        Self {
            inner: Mutex::new(Inner {
                items: VecDeque::with_capacity(capacity.min(4096)),
                waiting: false,
                wake_on_any: true,
                wake_from: f64::NEG_INFINITY,
            }),
            ready: Condvar::new(),
            capacity: capacity.max(1),
            dropped: AtomicU64::new(0),
            max_depth: AtomicU64::new(0),
            takes: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner<T>> {
        match self.inner.lock() {
            Ok(q) => q,
            Err(poisoned) => poisoned.into_inner(),
        }
    }

    /// Appends, waking a waiting consumer; drops (and counts) the oldest entry when full.
    pub fn push(&self, item: T) {
        self.push_at(item, Urgency::Now);
    }

    /// Appends an entry that wakes a consumer in [`Self::take_due`] as `urgency` says (one in
    /// [`Self::pop_timeout`] is woken by any entry); drops (and counts) the oldest when full.
    pub fn push_at(&self, item: T, urgency: Urgency) {
        let mut q = self.lock();
        if q.items.len() >= self.capacity {
            q.items.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        q.items.push_back((item, urgency));
        self.max_depth
            .fetch_max(q.items.len() as u64, Ordering::Relaxed);
        let wake = q.waiting
            && (q.wake_on_any || q.items.len() >= MAX_BATCH || urgency.wakes(q.wake_from));
        if wake {
            q.waiting = false;
        }
        drop(q);
        if wake {
            self.ready.notify_one();
        }
    }

    /// Takes the oldest entry, waiting up to `timeout`.
    pub fn pop_timeout(&self, timeout: Duration) -> Option<T> {
        let mut q = self.lock();
        if q.items.is_empty() && !timeout.is_zero() {
            q.wake_on_any = true;
            q = self.wait(q, Instant::now() + timeout, |q| !q.items.is_empty());
        }
        q.items.pop_front().map(|(item, _)| item)
    }

    /// Moves every queued entry to `out` once one of them wakes a consumer waiting from
    /// `wake_from` (see [`Urgency`]), or [`MAX_BATCH`] wait, or at `deadline`, whichever comes
    /// first. Entries keep their order.
    pub fn take_due(&self, wake_from: f64, deadline: Instant, out: &mut VecDeque<T>) {
        let mut q = self.lock();
        q.wake_on_any = false;
        q.wake_from = wake_from;
        if !q.due() {
            q = self.wait(q, deadline, Inner::due);
        }
        out.extend(q.items.drain(..).map(|(item, _)| item));
        self.takes.fetch_add(1, Ordering::Relaxed);
    }

    /// Sleeps until `done` holds or `deadline` passes; spurious wake-ups wait again.
    fn wait<'a>(
        &self,
        mut q: MutexGuard<'a, Inner<T>>,
        deadline: Instant,
        done: impl Fn(&Inner<T>) -> bool,
    ) -> MutexGuard<'a, Inner<T>> {
        loop {
            let now = Instant::now();
            if done(&q) || now >= deadline {
                q.waiting = false;
                return q;
            }
            q.waiting = true;
            q = match self.ready.wait_timeout(q, deadline - now) {
                Ok((q, _)) => q,
                Err(poisoned) => poisoned.into_inner().0,
            };
        }
    }

    /// The host stamp from which an entry wakes the consumer of [`Self::take_due`], as it last
    /// asked (None before it asked, or while no instant of interest is known).
    pub fn wake_from(&self) -> Option<f64> {
        let q = self.lock();
        (!q.wake_on_any && q.wake_from.is_finite()).then_some(q.wake_from)
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// How many times [`Self::take_due`] returned (the consumer's wake-ups).
    pub fn takes(&self) -> u64 {
        self.takes.load(Ordering::Relaxed)
    }

    pub fn max_depth(&self) -> u64 {
        self.max_depth.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_queue_drops_oldest_and_counts() {
        let q = DropOldestQueue::new(3);
        for i in 0..5 {
            q.push(i);
        }
        assert_eq!(q.dropped(), 2);
        assert_eq!(q.max_depth(), 3);
        let got: Vec<_> = std::iter::from_fn(|| q.pop_timeout(Duration::ZERO)).collect();
        assert_eq!(got, vec![2, 3, 4]);
    }

    #[test]
    fn pop_waits_for_a_producer() {
        let q = std::sync::Arc::new(DropOldestQueue::new(4));
        let q2 = q.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            q2.push(7);
        });
        assert_eq!(q.pop_timeout(Duration::from_secs(5)), Some(7));
        t.join().unwrap();
        assert_eq!(q.pop_timeout(Duration::from_millis(1)), None);
    }

    /// Runs `take_due(from, 5 s)` on a thread while `produce` pushes; what it took and when.
    fn take_while(from: f64, produce: impl FnOnce(&DropOldestQueue<u32>)) -> (Vec<u32>, Duration) {
        let q = std::sync::Arc::new(DropOldestQueue::new(1024));
        let q2 = q.clone();
        let t0 = Instant::now();
        let consumer = std::thread::spawn(move || {
            let mut out = VecDeque::new();
            q2.take_due(from, Instant::now() + Duration::from_secs(5), &mut out);
            (out.into_iter().collect::<Vec<_>>(), t0.elapsed())
        });
        std::thread::sleep(Duration::from_millis(20));
        produce(&q);
        consumer.join().unwrap()
    }

    #[test]
    fn take_due_sleeps_through_entries_before_its_instant_and_takes_all_at_the_first_after() {
        let (got, took) = take_while(2.0, |q| {
            q.push_at(1, Urgency::At(1.0));
            q.push_at(2, Urgency::Whenever);
            q.push_at(3, Urgency::At(1.9));
            std::thread::sleep(Duration::from_millis(200));
            q.push_at(4, Urgency::At(2.0));
        });
        assert_eq!(got, vec![1, 2, 3, 4]);
        assert!(took >= Duration::from_millis(200), "woke after {took:?}");
        assert!(took < Duration::from_secs(4), "woke after {took:?}");
    }

    #[test]
    fn take_due_wakes_for_an_urgent_entry_or_a_full_batch_and_otherwise_at_its_deadline() {
        let (got, took) = take_while(10.0, |q| q.push_at(9, Urgency::Now));
        assert_eq!((got, took < Duration::from_secs(4)), (vec![9], true));
        let (got, took) = take_while(10.0, |q| {
            for i in 0..MAX_BATCH as u32 {
                q.push_at(i, Urgency::Whenever);
            }
        });
        assert_eq!(got.len(), MAX_BATCH);
        assert!(took < Duration::from_secs(4), "woke after {took:?}");
        let q = DropOldestQueue::new(8);
        q.push_at(5, Urgency::At(1.0));
        let mut out = VecDeque::new();
        let t = Instant::now();
        q.take_due(10.0, t + Duration::from_millis(50), &mut out);
        assert_eq!(out, [5]);
        assert!(t.elapsed() >= Duration::from_millis(50));
        // Already due when asked: no wait at all.
        q.push_at(6, Urgency::At(11.0));
        out.clear();
        q.take_due(10.0, Instant::now() + Duration::from_secs(5), &mut out);
        assert_eq!(out, [6]);
    }

    #[test]
    fn pop_timeout_is_woken_by_an_entry_that_take_due_would_sleep_through() {
        let q = std::sync::Arc::new(DropOldestQueue::new(4));
        let q2 = q.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            q2.push_at(7, Urgency::Whenever);
        });
        let t0 = Instant::now();
        assert_eq!(q.pop_timeout(Duration::from_secs(5)), Some(7));
        assert!(t0.elapsed() < Duration::from_secs(4));
        t.join().unwrap();
    }
}
