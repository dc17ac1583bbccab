//! The one integration-test binary; a module per area.
//!
//! - `accuracy`: the seed scenario replayed through the estimator, against the seed's target;
//! - `faults`: damaged byte streams and silent sensors;
//! - `cli`: the `simulate` and `replay` subcommands of the built binary;
//! - `report`: the `report` subcommand's figure (SVG/PNG) and its series;
//! - `daemon`: the built daemon on pty sensors with a zenoh subscriber (`fixture` has the rig).

mod accuracy;
mod cli;
mod common;
mod daemon;
mod faults;
mod fixture;
mod report;
