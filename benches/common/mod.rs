//! Helpers shared by the daemon benches (`latency`, `soak`): /proc readings of the daemon
//! process (CPU ticks, RSS), a free loopback port, the daemon's config for two ptys and a
//! loopback zenoh listener, and its log; the run length from the environment and the built
//! daemon binary.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{Context, Result, anyhow, bail};

/// utime + stime of a process, clock ticks (/proc/<pid>/stat fields 14 and 15).
pub fn cpu_ticks(pid: u32) -> Result<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // The command name (field 2) is in parentheses and may hold spaces: split after it.
    let rest = &stat[stat.rfind(')').ok_or_else(|| anyhow!("bad /proc stat"))? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // rest starts at field 3, so field 14 is f[11] and field 15 is f[12].
    Ok(f[11].parse::<u64>()? + f[12].parse::<u64>()?)
}

/// A `VmXXX:` line of /proc/<pid>/status, kB.
pub fn status_kb(pid: u32, key: &str) -> Result<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status"))?;
    let line = s
        .lines()
        .find(|l| l.starts_with(key))
        .ok_or_else(|| anyhow!("{key} not in /proc/{pid}/status"))?;
    Ok(line
        .split_whitespace()
        .nth(1)
        .ok_or_else(|| anyhow!("bad {key} line"))?
        .parse()?)
}

/// Clock ticks per second (/proc CPU times are in these).
pub fn clk_tck() -> f64 {
    // SAFETY: sysconf has no preconditions.
    (unsafe { libc::sysconf(libc::_SC_CLK_TCK) }) as f64
}

/// A loopback TCP port nobody listens on (at the time of asking).
pub fn free_port() -> Result<u16> {
    let l = TcpListener::bind("127.0.0.1:0")?;
    Ok(l.local_addr()?.port())
}

/// True once the process holds every path open (its /proc/<pid>/fd links point at them).
pub fn holds_open(pid: u32, paths: &[&Path]) -> bool {
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    let open: Vec<PathBuf> = dir
        .flatten()
        .filter_map(|e| std::fs::read_link(e.path()).ok())
        .collect();
    paths.iter().all(|p| open.iter().any(|o| o == p))
}

/// The repository's config/attituded.toml with the two ptys, a loopback-only zenoh listener
/// on `port`, `warn` logging and, when given, `attitude_rate_hz`.
pub fn write_config(
    dir: &Path,
    imu: &Path,
    compass: &Path,
    port: u16,
    attitude_rate_hz: Option<f64>,
) -> Result<PathBuf> {
    let manifest = env!("CARGO_MANIFEST_DIR");
    let base = std::fs::read_to_string(format!("{manifest}/config/attituded.toml"))
        .context("reading config/attituded.toml")?;
    let mut t: toml::Table = base.parse().context("parsing config/attituded.toml")?;
    t.insert("log_level".into(), "warn".into());
    // The simulated installation (the shipped file says the defaults).
    let est = attituded::settings::ReplaySettings::for_simulation(&Default::default()).estimator;
    t.insert("estimator".into(), toml::Value::try_from(est)?);
    let sect = |t: &mut toml::Table, name: &str| -> Result<toml::Table> {
        t.remove(name)
            .and_then(|v| v.as_table().cloned())
            .ok_or_else(|| anyhow!("config has no [{name}]"))
    };
    let mut imu_t = sect(&mut t, "imu")?;
    imu_t.insert("port".into(), imu.display().to_string().into());
    t.insert("imu".into(), imu_t.into());
    let mut compass_t = sect(&mut t, "compass")?;
    compass_t.insert("port".into(), compass.display().to_string().into());
    t.insert("compass".into(), compass_t.into());
    // The simulated trial has no GNSS receiver.
    let mut gnss_t = sect(&mut t, "gnss")?;
    gnss_t.insert("source".into(), "none".into());
    t.insert("gnss".into(), gnss_t.into());
    let mut z = sect(&mut t, "zenoh")?;
    z.insert(
        "listen".into(),
        toml::Value::Array(vec![format!("tcp/127.0.0.1:{port}").into()]),
    );
    z.insert("connect".into(), toml::Value::Array(vec![]));
    z.insert("multicast_scouting".into(), false.into());
    t.insert("zenoh".into(), z.into());
    if let Some(rate) = attitude_rate_hz {
        let mut p = sect(&mut t, "publish")?;
        p.insert("attitude_rate_hz".into(), rate.into());
        t.insert("publish".into(), p.into());
    }
    let path = dir.join("attituded.toml");
    std::fs::write(&path, toml::to_string(&t)?)?;
    Ok(path)
}

/// The daemon's log file so far (empty if unreadable).
pub fn daemon_log(path: &Path) -> String {
    let mut s = String::new();
    if let Ok(mut f) = std::fs::File::open(path) {
        let _ = f.read_to_string(&mut s);
    }
    s
}

/// An error carrying the daemon's log if it has exited.
pub fn fail_if_exited(child: &mut Child, log: &Path) -> Result<()> {
    if let Some(st) = child.try_wait()? {
        bail!("daemon exited early ({st}); its log:\n{}", daemon_log(log));
    }
    Ok(())
}

/// A number from the environment variable `var` (`default` when unset); must be > 0.
pub fn positive_from_env(var: &str, default: f64) -> Result<f64> {
    let s: f64 = match std::env::var(var) {
        Ok(v) => v
            .parse()
            .with_context(|| format!("{var}={v:?} is not a number"))?,
        Err(_) => default,
    };
    if s.is_nan() || s <= 0.0 {
        bail!("{var} must be > 0");
    }
    Ok(s)
}

/// The built daemon under test, `target/release/attituded`.
pub fn daemon_binary() -> Result<PathBuf> {
    // ATTITUDED_BIN: another build, for an A/B pair in one session.
    let daemon = std::env::var_os("ATTITUDED_BIN").map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/target/release/attituded"
            ))
        },
        PathBuf::from,
    );
    if !daemon.is_file() {
        bail!(
            "daemon binary {} is missing: run `cargo build --release` first",
            daemon.display()
        );
    }
    Ok(daemon)
}

/// Starts `daemon run --config cfg` with stdout and stderr in the file `log` (created anew)
/// and no RUST_LOG from the caller, so its log level is the config's.
pub fn spawn_daemon(daemon: &Path, cfg: &Path, log: &Path) -> Result<Child> {
    let log_file = std::fs::File::create(log)?;
    Command::new(daemon)
        .args(["run", "--config"])
        .arg(cfg)
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(log_file.try_clone()?)
        .stderr(log_file)
        .spawn()
        .with_context(|| format!("spawning {}", daemon.display()))
}
