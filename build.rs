//! Build steps: the Rust types of Keelson's vendored .proto files (`proto/keelson/`) into
//! OUT_DIR with prost-build, compiled by protox (a protobuf compiler in Rust: no `protoc`
//! needed); and the git commit the binary is built from, for `attituded --version`
//! (`ATTITUDED_COMMIT`: the environment's `ATTITUDED_COMMIT` when set, as a packager building
//! from a tarball would, else `git rev-parse`, else "unknown").

use std::path::Path;
use std::process::Command;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto/keelson");
    let files = protox::compile(
        ["Envelope.proto", "Primitives.proto"],
        ["proto/keelson", "proto/keelson/payloads"],
    )?;
    prost_build::Config::new().compile_fds(files)?;
    println!("cargo:rustc-env=ATTITUDED_COMMIT={}", commit());
    Ok(())
}

/// The commit to name, 12 hex digits (or what the environment says, or "unknown").
fn commit() -> String {
    println!("cargo:rerun-if-env-changed=ATTITUDED_COMMIT");
    if let Ok(c) = std::env::var("ATTITUDED_COMMIT") {
        return c;
    }
    // Built again when HEAD moves: HEAD itself (a checkout), the branch it names (a commit),
    // and the packed refs when there are some.
    let git = Path::new(".git");
    if git.join("HEAD").is_file() {
        println!("cargo:rerun-if-changed=.git/HEAD");
        if let Ok(head) = std::fs::read_to_string(git.join("HEAD"))
            && let Some(branch) = head.trim().strip_prefix("ref: ")
            && git.join(branch).is_file()
        {
            println!("cargo:rerun-if-changed=.git/{branch}");
        }
        if git.join("packed-refs").is_file() {
            println!("cargo:rerun-if-changed=.git/packed-refs");
        }
    }
    Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}
