//! attituded: attitude and gyro-bias estimation for small unmanned marine vehicles.
//!
//! The crate is the whole program; `main.rs` and `commands/` (the command line) are the only
//! parts outside the library. The modules below are listed top to bottom: a module imports
//! only from groups below it (`docs/architecture.md` has the rules, and `tests/layers.rs`
//! checks them on the source).
//!
//! 1. **tools** behind subcommands, [`tools`]: the simulator, the sea-state sweep, the
//!    figures. Nothing below imports them.
//! 2. **the service**, feature `daemon` (default): [`daemon`] (`attituded run`: serial tasks,
//!    the filter thread, zenoh publishing) and [`monitor`] (the live view's state and screen).
//! 3. **the wire contract**: [`contract`] (key names, the typed messages, the output encoders;
//!    no zenoh in it, so the monitor, the demo, the benches and the tests share it),
//!    [`outputs`] (the boat's other languages: NMEA 0183, TSS1, Signal K, Keelson, ROS 2),
//!    [`export`] (the same messages and the raw samples as MCAP, for Foxglove) and
//!    [`to_wire`] (the estimator's values as the contract's messages: the contract itself
//!    imports nothing of the estimator).
//! 4. **the estimate path**, shared by the daemon and the offline replay: [`replay`],
//!    [`settings`] (what a replay needs besides the bytes), [`pipeline`] (bytes in,
//!    estimates out), [`estimator`] (time, gates, status around the filter), [`state`] (the
//!    warm-start file's format: what the estimator believed).
//! 5. **the filter and the framers**: [`filter`] (the EKF, which owns no clock),
//!    [`protocol`] (pure wire-format framers and sentence parsers) and [`geomag`] (the World
//!    Magnetic Model: declination from position and date).
//! 6. **shared vocabulary**: [`stream`] (ports, chunks, captures on disk, the
//!    pseudo-terminal stand-ins for serial ports), [`validate`] (config value checks),
//!    [`logging`].
//!
//! Without the `daemon` feature (the fuzz targets) the library has no zenoh and no async
//! I/O: everything but `daemon` and `monitor`.

// 1. Tools behind subcommands.
pub mod tools;

// 2. The service.
#[cfg(feature = "daemon")]
pub mod daemon;
#[cfg(feature = "daemon")]
pub mod monitor;

// 3. The wire contract.
pub mod contract;
pub mod export;
pub mod outputs;
pub mod to_wire;

// 4. The estimate path.
pub mod estimator;
pub mod pipeline;
pub mod replay;
pub mod settings;
pub mod state;

// 5. The filter and the framers.
pub mod filter;
pub mod geomag;
pub mod protocol;

// 6. Shared vocabulary.
pub mod logging;
pub mod stream;
pub mod validate;
