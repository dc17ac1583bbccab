//! Service plumbing: systemd's notify protocol (`notify`), log rate limits (`ratelimit`),
//! SCHED_FIFO and pinning (`realtime`), size-capped file reads (`files`), and the bounded drop-
//! oldest queue the threads hand over through (`queue`).

pub mod files;
pub mod notify;
pub mod queue;
pub mod ratelimit;
pub mod realtime;
