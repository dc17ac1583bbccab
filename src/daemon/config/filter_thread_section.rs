//! `[filter_thread]`: the queue to the filter thread, its real-time priority and CPU, and how
//! it wakes, with their checks.

use serde::{Deserialize, Serialize};

use super::Refusal;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterThreadSection {
    /// Capacity of the queue from the serial tasks to the filter thread (oldest dropped when full).
    pub queue_capacity: usize,
    /// SCHED_FIFO priority for the filter thread alone (1-99); None: normal scheduling.
    pub realtime_priority: Option<i32>,
    /// Pin the filter thread to this CPU.
    pub cpu: Option<usize>,
    /// true: the filter thread and the IMU reader sleep between the frames due for
    /// publication and take the reads meanwhile at once (docs/architecture.md, "The daemon's
    /// threads and their wake-ups"); false: both wake at every IMU read.
    pub batch_reads: bool,
}

impl Default for FilterThreadSection {
    fn default() -> Self {
        Self {
            queue_capacity: 4096,
            realtime_priority: None,
            cpu: None,
            batch_reads: true,
        }
    }
}

impl FilterThreadSection {
    /// A queue of 16-1000000 chunks, a CPU below 1024, a SCHED_FIFO priority of 1-99.
    pub(super) fn check(&self) -> Result<(), Refusal> {
        let bad = |key: &str, reason: String| (key.to_string(), reason);
        let ft = self;
        if !(16..=1_000_000).contains(&ft.queue_capacity) {
            return Err(bad(
                "filter_thread.queue_capacity",
                format!("{}: must be 16-1000000", ft.queue_capacity),
            ));
        }
        if let Some(cpu) = ft.cpu {
            if cpu >= 1024 {
                return Err(bad(
                    "filter_thread.cpu",
                    format!("{cpu}: must be 0-1023 (the kernel's CPU set size)"),
                ));
            }
        }
        if let Some(p) = ft.realtime_priority {
            if !(1..=99).contains(&p) {
                return Err(bad(
                    "filter_thread.realtime_priority",
                    format!("{p}: SCHED_FIFO priorities are 1-99"),
                ));
            }
        }
        Ok(())
    }
}
