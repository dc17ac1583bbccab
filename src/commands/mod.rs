//! The subcommands behind the command line, each in its own file.

pub mod replay;
pub mod simulate;
