//! The real clients the output tests drive, installed on first use so that `cargo test` needs
//! nothing but the Rust toolchain, Python 3 and Node.js (and the registries): the PyPI
//! packages of `tests/clients/requirements.txt` into the test build's own directory, the npm
//! packages of `tests/clients/package-lock.json` into `tests/clients/node_modules`. Each is
//! installed once per test run, and not again while its list is unchanged.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// `tests/clients`: the client scripts and the package lists.
pub fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/clients")
}

/// Where the PyPI packages go (inside the test build's directory).
fn python_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("clients-python")
}

/// Runs `cmd` (an installer); panics with what it said when it fails.
fn install(what: &str, mut cmd: Command) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run the installer: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Installs `list` with `run` unless the stamp at `stamp` says this very list is installed.
fn once(lock: &Mutex<bool>, list: &Path, stamp: &Path, run: impl FnOnce()) {
    let mut done = lock.lock().unwrap_or_else(|p| p.into_inner());
    if *done {
        return;
    }
    let want = std::fs::read(list).unwrap();
    if std::fs::read(stamp).ok().as_ref() != Some(&want) {
        run();
        std::fs::write(stamp, &want).unwrap();
    }
    *done = true;
}

/// `python3` with the requirements importable.
pub fn python() -> Command {
    static DONE: Mutex<bool> = Mutex::new(false);
    let target = python_dir();
    let list = dir().join("requirements.txt");
    once(&DONE, &list, &target.join(".installed"), || {
        std::fs::create_dir_all(&target).unwrap();
        let mut pip = Command::new("python3");
        pip.args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(["--upgrade", "--target"])
        .arg(&target)
        .arg("-r")
        .arg(&list);
        install("pip install -r tests/clients/requirements.txt", pip);
    });
    let mut c = Command::new("python3");
    c.env("PYTHONPATH", &target);
    c
}

/// `node` with the npm packages installed beside the scripts.
pub fn node() -> Command {
    static DONE: Mutex<bool> = Mutex::new(false);
    let modules = dir().join("node_modules");
    once(
        &DONE,
        &dir().join("package-lock.json"),
        &modules.join(".installed"),
        || {
            let mut npm = Command::new("npm");
            npm.args(["ci", "--no-audit", "--no-fund", "--prefix"])
                .arg(dir());
            install("npm ci --prefix tests/clients", npm);
        },
    );
    Command::new("node")
}
