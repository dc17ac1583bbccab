//! The bounded queue from the serial tasks to the filter thread. It never blocks a producer:
//! when full, the oldest entry is dropped and counted (a late IMU chunk is worth less than a
//! fresh one).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// A drop-oldest multi-producer, single-consumer queue.
pub struct DropOldestQueue<T> {
    items: Mutex<VecDeque<T>>,
    ready: Condvar,
    capacity: usize,
    dropped: AtomicU64,
    max_depth: AtomicU64,
}

impl<T> DropOldestQueue<T> {
    pub fn new(capacity: usize) -> Self {
        Self {
            items: Mutex::new(VecDeque::with_capacity(capacity)),
            ready: Condvar::new(),
            capacity: capacity.max(1),
            dropped: AtomicU64::new(0),
            max_depth: AtomicU64::new(0),
        }
    }

    /// Appends; drops (and counts) the oldest entry when full.
    pub fn push(&self, item: T) {
        let mut q = match self.items.lock() {
            Ok(q) => q,
            Err(poisoned) => poisoned.into_inner(),
        };
        if q.len() >= self.capacity {
            q.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        q.push_back(item);
        self.max_depth.fetch_max(q.len() as u64, Ordering::Relaxed);
        drop(q);
        self.ready.notify_one();
    }

    /// Takes the oldest entry, waiting up to `timeout`.
    pub fn pop_timeout(&self, timeout: Duration) -> Option<T> {
        let q = match self.items.lock() {
            Ok(q) => q,
            Err(poisoned) => poisoned.into_inner(),
        };
        let (mut q, _) = match self.ready.wait_timeout_while(q, timeout, |q| q.is_empty()) {
            Ok(r) => r,
            Err(poisoned) => poisoned.into_inner(),
        };
        q.pop_front()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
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
}
