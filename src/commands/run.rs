//! `attituded run`: load the configuration, apply the flags, start logging, run the service
//! until SIGINT/SIGTERM.

use anyhow::Result;

use attituded::daemon;
use attituded::daemon::config::{Config, Source};

use crate::cli::RunArgs;

/// The configuration a `run` would use (exit code 2 on error, decided in main).
pub fn load_config(args: &RunArgs) -> Result<Config> {
    let source = match &args.config {
        Some(p) => Source::File(p),
        None => Source::Installed,
    };
    Ok(Config::resolve(source, &args.overrides.to_overrides())?)
}

pub fn run(args: &RunArgs) -> Result<()> {
    let mut cfg = load_config(args)?;
    // Under systemd (`StateDirectory=`), $STATE_DIRECTORY is the default state directory.
    cfg.state.dir = cfg
        .state
        .resolve_dir(std::env::var_os("STATE_DIRECTORY").as_deref());
    attituded::logging::init(&cfg.log_level);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        tracing::info!(
            "attituded {} starting: imu {} ({:?}, {} Hz), compass {}, gnss {}",
            crate::cli::VERSION,
            cfg.imu.port.display(),
            cfg.imu.format,
            cfg.estimator.imu_rate_hz,
            cfg.compass.port.display(),
            cfg.gnss.serial().port.display()
        );
        daemon::run(cfg, daemon::termination_signal()).await
    })?;
    Ok(())
}
