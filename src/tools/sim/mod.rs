//! Sea-trial simulator (pure: no I/O): the default trial (the source report's sea trial, docs/source-report.md §3.7), or another sea, as the byte streams the serial
//! ports would carry, with truth.
//!
//! - `config`: the scenario and fault settings;
//! - `motion`: survey track and wave motion, analytic in time;
//! - `sensors`: FOG/MEMS gyro, accelerometer and compass models;
//! - `bias`: the gyro bias's wander (bias instability);
//! - `scenario`: the time-ordered stream of port chunks and truth rows;
//! - `stall`: a host stall between the ports and their reader (full buffers, a backlog);
//! - `stats`: achieved motion statistics next to the source report's Table 1;
//! - `rng`: the deterministic random number generator.

pub mod bias;
pub mod config;
pub mod gnss;
pub mod motion;
mod replay_settings;
pub mod rng;
pub mod scenario;
pub mod sensors;
pub mod stall;
pub mod stats;

/// What the simulator yields, in the stream vocabulary it shares with the rest.
pub use crate::stream::{Chunk, Port, SimEvent, TruthRow};
pub use config::{CompassSentence, Faults, GyroClass, GyroSpike, Sea, SeaState, SimConfig};
pub use scenario::Simulator;
pub use stall::HostStall;
