#!/usr/bin/env bash
# The full sea-state sweep with the release binary; the Markdown table and summary go to
# the file given (default: sweep-table.md), the whole output (with the JSON line) to stdout.
# Usage: scripts/sweep.sh [OUT.md] [extra sweep flags, e.g. --seeds 5 --duration 600]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-sweep-table.md}"
shift || true
cargo build --release --bin attituded
./target/release/attituded sweep --out "$out" "$@"
echo "table written to $out" >&2
