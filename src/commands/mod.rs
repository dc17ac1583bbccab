//! The subcommands behind the command line, each in its own file.

pub mod demo;
pub mod export;
pub mod monitor;
pub mod replay;
pub mod report;
pub mod run;
pub mod simulate;
pub mod sweep;
