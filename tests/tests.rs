//! The one integration-test binary; a module per area.
//!
//! - `accuracy`: the seed scenario replayed through the estimator, against the seed's target;
//! - `faults`: damaged byte streams and silent sensors;
//! - `cli`: the `simulate` and `replay` subcommands of the built binary.

mod accuracy;
mod cli;
mod common;
mod faults;
