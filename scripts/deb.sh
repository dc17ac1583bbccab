#!/usr/bin/env bash
# Builds the Debian package with cargo-deb (installed, pinned, if missing):
#   scripts/deb.sh                               -> target/debian/attituded_<version>-1_amd64.deb
#   scripts/deb.sh aarch64-unknown-linux-gnu     -> target/aarch64-unknown-linux-gnu/debian/…_arm64.deb
# The unit is systemd/attituded.service with the package's paths (/usr/bin, /usr/share/doc),
# written to target/deb-unit/ for cargo-deb to pick up ([package.metadata.deb] in Cargo.toml).
# scripts/check-deb.sh checks what the package holds.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${1:-}"
if ! cargo deb --version >/dev/null 2>&1; then
    cargo install --locked cargo-deb --version 3.6.2
fi
mkdir -p target/deb-unit
sed -e 's|/usr/local/bin/attituded|/usr/bin/attituded|g' \
    -e 's|/usr/local/share/doc/attituded|/usr/share/doc/attituded|g' \
    systemd/attituded.service > target/deb-unit/attituded.service
if [ -n "$target" ]; then
    cargo deb --locked --target "$target"
else
    cargo deb --locked
fi
