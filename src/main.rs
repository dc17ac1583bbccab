//! attituded: parse the flags, run the subcommand, map the error to an exit code.

mod cli;
mod commands;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // SAFETY: first thing in main, before any thread exists.
    unsafe { attituded::daemon::bus::publish::default_zenoh_runtime() };
    let cli = cli::Cli::parse();
    // A command that only prints ends quietly when its reader goes (`replay DIR | head -1`),
    // by SIGPIPE's default action, as a Unix filter does. Not `run`, a service, nor
    // `monitor`, which puts the terminal back first: its broken pipe comes back as an error,
    // quiet below.
    if matches!(
        cli.command,
        cli::Command::Demo(_)
            | cli::Command::Simulate(_)
            | cli::Command::Sweep(_)
            | cli::Command::Replay(_)
            | cli::Command::Export(_)
            | cli::Command::Report(_)
    ) {
        // SAFETY: setting a signal's disposition to its default has no preconditions.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    let result = match &cli.command {
        cli::Command::Run(a) => commands::run::run(a),
        cli::Command::Demo(a) => commands::demo::run(a),
        cli::Command::Simulate(a) => commands::simulate::run(a),
        cli::Command::Sweep(a) => commands::sweep::run(a),
        cli::Command::Replay(a) => commands::replay::run(a),
        cli::Command::Export(a) => commands::export::run(a),
        cli::Command::Monitor(a) => commands::monitor::run(a),
        cli::Command::Report(a) => commands::report::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("attituded: {e:#}");
            // A configuration that cannot be used exits with 2 (the unit file's
            // RestartPreventExitStatus), anything else with 1.
            let config_error = e
                .downcast_ref::<attituded::daemon::config::ConfigError>()
                .is_some()
                || e.downcast_ref::<attituded::daemon::DaemonError>()
                    .is_some_and(|d| d.is_config());
            if config_error {
                ExitCode::from(2)
            } else if e.downcast_ref::<commands::monitor::NotCurrent>().is_some() {
                // `monitor --once` showed what it had, and it is not current.
                ExitCode::from(3)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// The reader of stdout went away (`attituded monitor --once | head -1`): nothing to say.
fn broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
