//! `attituded sweep`: the sea-state grid through the offline replay, printed as a Markdown
//! table and a summary line, with `--json` a JSON line of every trial too (exit 0 whatever
//! the results).

use anyhow::{Context, Result};

use attituded::tools::sweep;

use crate::cli::SweepArgs;

pub fn run(a: &SweepArgs) -> Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        anyhow::bail!("sweep: --duration {}: must be finite and > 0", a.duration);
    }
    let seeds = a.seeds.unwrap_or(if a.short { 1 } else { 3 });
    if seeds == 0 {
        anyhow::bail!("sweep: --seeds 0: need at least one");
    }
    let seas = if a.short {
        sweep::short_seas()
    } else {
        sweep::seas()
    };
    let installations: &[(bool, bool)] = if a.gnss {
        &sweep::AIDING_INSTALLATIONS
    } else {
        &sweep::INSTALLATIONS
    };
    let boat = sweep::BoatChanges {
        speed_variation: a.speed_variation,
        compass_deviation_deg: a.compass_deviation,
        compass_lag_s: a.compass_lag,
        gnss_outage: a.gnss_outage,
        gnss_latency_s: a.gnss_latency,
        gnss_antenna_m: a.gnss_antenna,
    };
    let mut trials = sweep::grid_of(&seas, installations, seeds, a.duration);
    for t in &mut trials {
        t.boat = boat;
        t.learn_deviation &= !a.no_learn_deviation;
        t.filter = a.filter;
    }
    if let Some(t) = trials.first() {
        t.sim_config()
            .validate()
            .map_err(|e| anyhow::anyhow!("sweep: {e}"))?;
    }
    // Before anything runs: a bad key in a tuning file is named at once, not after the grid.
    let tuning = tuning(a)?;
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get)
    });
    eprintln!(
        "sweep: {} trials of {:.0} s on {} threads",
        trials.len(),
        a.duration,
        threads
    );
    if let Some(errors) = &a.warm_file {
        return warm(&trials, errors, threads, a.json);
    }
    let started = std::time::Instant::now();
    let results = sweep::run_all_with(&trials, threads, &tuning);
    let table = sweep::markdown(&results);
    let summary = format!(
        "{} ({:.0} s wall)",
        sweep::summary(&results),
        started.elapsed().as_secs_f64()
    );
    let classes = sweep::class_table(&results);
    print!("{table}");
    println!();
    print!("{classes}");
    println!();
    println!("{summary}");
    if a.json {
        println!("{}", sweep::json(&results));
    }
    if let Some(path) = &a.out {
        std::fs::write(path, format!("{table}\n{classes}\n{summary}\n"))
            .with_context(|| format!("sweep: writing {}", path.display()))?;
    }
    Ok(())
}

/// `--warm-file`: the warm-start trials, as a Markdown table (and with `json` a JSON line).
fn warm(trials: &[sweep::Trial], errors: &[f64], threads: usize, json: bool) -> Result<()> {
    if let Some(e) = errors.iter().find(|e| !e.is_finite()) {
        anyhow::bail!("sweep: --warm-file {e}: each error must be finite (deg/s)");
    }
    let started = std::time::Instant::now();
    let results = attituded::tools::warm_sweep::run_all(trials, errors, threads);
    print!("{}", attituded::tools::warm_sweep::summary(&results));
    println!(
        "{} trials, {} runs each ({:.0} s wall)",
        results.len(),
        attituded::tools::warm_sweep::files(errors).len() + 1,
        started.elapsed().as_secs_f64()
    );
    if json {
        println!("{}", serde_json::to_string(&results)?);
    }
    Ok(())
}

/// The `--noise` and `--ins` files over the defaults, each read and checked.
fn tuning(a: &SweepArgs) -> Result<sweep::Tuning> {
    type With = fn(sweep::Tuning, &str) -> Result<sweep::Tuning, String>;
    let files: [(Option<&std::path::PathBuf>, With); 2] = [
        (a.noise.as_ref(), sweep::Tuning::with_noise),
        (a.ins.as_ref(), sweep::Tuning::with_ins),
    ];
    let mut tuning = sweep::Tuning::default();
    for (path, with) in files {
        let Some(path) = path else { continue };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("sweep: reading {}", path.display()))?;
        tuning =
            with(tuning, &text).map_err(|e| anyhow::anyhow!("sweep: {}: {e}", path.display()))?;
    }
    Ok(tuning)
}
