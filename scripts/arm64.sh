#!/usr/bin/env bash
# The arm64 (aarch64-unknown-linux-gnu) release build for the ARM boat computers (Raspberry
# Pi, Jetson, i.MX), cross-built here and run under qemu-aarch64 (Debian's qemu-user):
# `--version`, `simulate` + `replay` of the default trial (its replay speed under emulation),
# a 20 s `demo` (the daemon on pseudo-terminals, a zenoh subscriber, the errors against the
# truth), then the arm64 Debian package, checked. Installs what it needs (rustup target,
# gcc-aarch64-linux-gnu, qemu-user) when missing. About 15 minutes on 2 cores from cold.
set -euo pipefail
cd "$(dirname "$0")/.."
t=aarch64-unknown-linux-gnu
rustup target add "$t" >/dev/null
need=()
command -v aarch64-linux-gnu-gcc >/dev/null || need+=(gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
command -v qemu-aarch64 >/dev/null || need+=(qemu-user)
if [ ${#need[@]} -gt 0 ]; then
    apt-get update -qq && apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
cargo build --release --locked --target "$t" --bin attituded
bin="target/$t/release/attituded"
file "$bin" 2>/dev/null || true
echo "binary: $(stat -c %s "$bin") bytes"
run() { qemu-aarch64 -L /usr/aarch64-linux-gnu "$bin" "$@"; }
run --version
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run simulate --duration 300 --seed 1 --out "$work/trial" >/dev/null
echo "replay of the default 300 s trial under qemu-aarch64:"
run replay "$work/trial" | grep -E '^replayed|^\{' | sed 's/"bias_err_dps".*"frames"/… "frames"/'
echo "a 20 s demo under qemu-aarch64 (daemon on ptys, zenoh subscriber):"
# (qemu-user 7.2 does not emulate the TCGETS2 ioctl the serial ports are opened with: there the
# daemon says "failed to open: Function not implemented" and the demo says the feed did not end.)
run demo --duration 20 --link-dir "$work/demo" -l "tcp/127.0.0.1:$(( 20000 + RANDOM % 20000 ))" 2>&1 \
    | grep -v 'failed to open: Function not implemented' | tail -8 || true
scripts/deb.sh "$t"
scripts/check-deb.sh "$(ls -t target/$t/debian/attituded_*_arm64.deb | head -1)"
