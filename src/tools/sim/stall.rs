//! A host stall between the serial ports and their reader (`Faults::host_stall`): the reader
//! is stopped (SIGSTOP, a loaded host, swap) while the sensors go on sending. Each port's
//! kernel buffer keeps what fits, in order, and loses the rest (a UART's overrun); when the
//! reader resumes it reads each buffer in reads of `READ_BYTES`, all at the resume instant,
//! then live chunks again. The chunks out are reads as the daemon's port tasks would make
//! them; truth rows pass unchanged.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::stream::{Chunk, Port, SimEvent};

/// What a Linux pty holds for a reader that does not read (measured: 20,672 bytes).
pub const PTY_BUFFER_BYTES: usize = 20_672;
/// The daemon's largest single read.
pub const READ_BYTES: usize = 4096;
/// Spacing of the reads that drain a buffer, s.
const DRAIN_STEP_S: f64 = 1e-5;

/// The reader stopped from `start_s` for `length_s` (sim time); each port buffers
/// `buffer_bytes`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostStall {
    pub start_s: f64,
    pub length_s: f64,
    #[serde(default = "default_buffer")]
    pub buffer_bytes: usize,
}

fn default_buffer() -> usize {
    PTY_BUFFER_BYTES
}

impl HostStall {
    pub fn new(start_s: f64, length_s: f64) -> Self {
        Self {
            start_s,
            length_s,
            buffer_bytes: PTY_BUFFER_BYTES,
        }
    }

    fn end_s(&self) -> f64 {
        self.start_s + self.length_s
    }
}

/// Turns the simulator's chunks into the reads a stalled reader makes.
#[derive(Clone, Debug)]
pub struct StallStage {
    stall: HostStall,
    /// Buffered bytes, by `Port::index`.
    buffers: [Vec<u8>; Port::COUNT],
    drained: bool,
    out: VecDeque<SimEvent>,
    /// Bytes lost to full buffers, by `Port::index`.
    pub lost_bytes: [u64; Port::COUNT],
}

impl StallStage {
    pub fn new(stall: HostStall) -> Self {
        Self {
            stall,
            buffers: std::array::from_fn(|_| Vec::new()),
            drained: false,
            out: VecDeque::new(),
            lost_bytes: [0; Port::COUNT],
        }
    }

    /// The next event out, if one is ready.
    pub fn pop(&mut self) -> Option<SimEvent> {
        self.out.pop_front()
    }

    /// Takes the simulator's next event (None at its end).
    pub fn push(&mut self, ev: Option<SimEvent>) {
        match ev {
            None => self.drain(),
            Some(SimEvent::Chunk(c)) => {
                let end = self.stall.end_s();
                if !self.drained && c.t_s >= end {
                    self.drain();
                }
                if !self.drained && c.t_s >= self.stall.start_s {
                    let i = c.port.index();
                    let room = self
                        .stall
                        .buffer_bytes
                        .saturating_sub(self.buffers[i].len());
                    let kept = room.min(c.bytes.len());
                    self.buffers[i].extend_from_slice(&c.bytes[..kept]);
                    self.lost_bytes[i] += (c.bytes.len() - kept) as u64;
                } else {
                    self.out.push_back(SimEvent::Chunk(c));
                }
            }
            Some(truth) => self.out.push_back(truth),
        }
    }

    /// The reader resumes: the streams' buffers in the reverse of `Port::ALL`, so the compass
    /// buffer before the IMU's (the order that tests the most: headings that arrive before
    /// the frames of their time).
    fn drain(&mut self) {
        if self.drained {
            return;
        }
        self.drained = true;
        let mut t = self.stall.end_s();
        for port in Port::ALL.into_iter().rev() {
            let bytes = std::mem::take(&mut self.buffers[port.index()]);
            for read in bytes.chunks(READ_BYTES) {
                self.out.push_back(SimEvent::Chunk(Chunk {
                    t_s: t,
                    port,
                    bytes: read.to_vec(),
                }));
                t += DRAIN_STEP_S;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(t_s: f64, port: Port, n: usize) -> Option<SimEvent> {
        Some(SimEvent::Chunk(Chunk {
            t_s,
            port,
            bytes: vec![7; n],
        }))
    }

    #[test]
    fn the_buffer_keeps_the_oldest_and_drains_in_reads() {
        let mut s = StallStage::new(HostStall {
            start_s: 1.0,
            length_s: 2.0,
            buffer_bytes: 10_000,
        });
        let mut out = Vec::new();
        // 36-byte frames every ms from 0 to 4 s.
        for k in 0..4000 {
            s.push(chunk(k as f64 * 1e-3, Port::Imu, 36));
            while let Some(e) = s.pop() {
                out.push(e);
            }
        }
        s.push(None);
        while let Some(e) = s.pop() {
            out.push(e);
        }
        let reads: Vec<_> = out
            .iter()
            .filter_map(|e| match e {
                SimEvent::Chunk(c) => Some((c.t_s, c.bytes.len())),
                _ => None,
            })
            .collect();
        // 1000 live, then 10,000 bytes in reads of 4096, 4096 and 1808 at 3 s, then live.
        assert_eq!(reads[..1000].iter().map(|r| r.1).sum::<usize>(), 36_000);
        assert_eq!(
            reads[1000..1003].iter().map(|r| r.1).collect::<Vec<_>>(),
            [4096, 4096, 1808]
        );
        assert!(reads[1000..1003].iter().all(|r| (r.0 - 3.0).abs() < 1e-3));
        assert_eq!(reads.len(), 1000 + 3 + 1000);
        assert_eq!(s.lost_bytes[0], 2000 * 36 - 10_000);
    }
}
