//! The tools behind subcommands: they sit above the service and the estimate path and use
//! them; nothing of the core imports a tool (`tests/layers.rs` checks it).
//!
//! - [`sim`]: the sea-trial simulator (`attituded simulate`, `demo`): analytic motion, sensor
//!   models, fault injection, the bytes a boat's instruments would send;
//! - [`sweep`]: the sea-state grid through the offline replay (`attituded sweep`), and
//!   [`warm_sweep`], its warm-start trials;
//! - [`report`]: the bias figure of a run (`attituded report`), and [`report_heave`], the
//!   heave figure.

pub mod report;
pub mod report_heave;
pub mod sim;
pub mod sweep;
pub mod warm_sweep;
