//! attituded: attitude and gyro-bias estimation for small unmanned marine vehicles.
//!
//! The crate is the whole program; `main.rs` and `commands/` (the command line) are the only
//! parts outside the library. Its layers, top to bottom (a module imports only from layers
//! below it; `docs/architecture.md` has the rule and what each change touches):
//!
//! - the service, feature `daemon` (default): [`daemon`] (`attituded run`: serial tasks,
//!   the filter thread, zenoh publishing) and [`monitor`] (the live view's state and screen);
//! - the wire contract: [`contract`] (key names, the typed messages, the output encoders;
//!   no zenoh in it, so the monitor, the demo, the benches and the tests share it), and
//!   [`outputs`] (the boat's other languages: NMEA 0183, TSS1, Signal K, Keelson, ROS 2;
//!   pure encoders of the same messages), [`export`] (the same messages and the raw
//!   samples as an MCAP file for Foxglove, from a capture or by the daemon's recorder), and
//!   [`to_wire`] (the estimator's values as the contract's messages: the contract itself
//!   imports nothing of the estimator);
//! - tools behind subcommands: [`sim`] (the sea-trial simulator), [`sweep`] (the sea-state
//!   sweep) and [`warm_sweep`] (its warm-start trials), [`report`] (the bias figure);
//! - the estimate path shared by the daemon and the offline replay: [`replay`],
//!   [`settings`] (what a replay needs besides the bytes), [`pipeline`] (bytes in, estimates
//!   out), [`estimator`] (time, gates, status around the filter), [`filter`] (the EKF);
//! - the input streams: [`stream`] (the vocabulary every layer shares, captures on disk, and
//!   the pseudo-terminal stand-ins for serial ports the demo, the pty replay and the tests
//!   feed), [`protocol`] (pure wire-format framers);
//! - small shared pieces: [`state`] (the warm-start file's format), [`validate`] (config
//!   value checks), [`logging`].
//!
//! Without the `daemon` feature (the fuzz targets) the library has no zenoh and no async
//! I/O: everything but `daemon` and `monitor`.

// The service.
#[cfg(feature = "daemon")]
pub mod daemon;
#[cfg(feature = "daemon")]
pub mod monitor;

// The wire contract.
pub mod contract;
pub mod export;
pub mod outputs;
pub mod to_wire;

// Tools behind subcommands.
pub mod report;
pub mod report_heave;
pub mod sim;
pub mod sweep;
pub mod warm_sweep;

// The estimate path.
pub mod estimator;
pub mod filter;
pub mod pipeline;
pub mod replay;
pub mod settings;

// The input streams.
pub mod protocol;
pub mod stream;

// Shared pieces.
pub mod logging;
pub mod state;
pub mod validate;
