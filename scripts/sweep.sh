#!/usr/bin/env bash
# The full sea-state sweep with the release binary: the per-trial Markdown table and its
# summary go to the file given (default: sweep-table.md), then the per-sea summary table of
# docs/accuracy.md §2 is printed (scripts/sweep-summary.py, python3).
# Usage: scripts/sweep.sh [OUT.md] [extra sweep flags, e.g. --seeds 5 --duration 600]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-sweep-table.md}"
shift || true
cargo build --release --bin attituded
log=$(mktemp)
trap 'rm -f "$log"' EXIT
./target/release/attituded sweep --json --out "$out" "$@" > "$log"
grep -E "trials:" "$log"
python3 scripts/sweep-summary.py < "$log"
echo "per-trial table written to $out" >&2
