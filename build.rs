//! Generates the Rust types of Keelson's vendored .proto files (`proto/keelson/`) into OUT_DIR
//! with prost-build, compiled by protox (a protobuf compiler in Rust: no `protoc` needed).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto/keelson");
    let files = protox::compile(
        ["Envelope.proto", "Primitives.proto"],
        ["proto/keelson", "proto/keelson/payloads"],
    )?;
    prost_build::Config::new().compile_fds(files)?;
    Ok(())
}
