//! attituded: parse the flags, run the subcommand, map the error to an exit code.

mod cli;
mod commands;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match &cli.command {
        cli::Command::Simulate(a) => commands::simulate::run(a),
        cli::Command::Replay(a) => commands::replay::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("attituded: {e:#}");
            ExitCode::from(1)
        }
    }
}
