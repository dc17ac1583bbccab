#!/usr/bin/env bash
# Checks the systemd unit: prints systemd-analyze's exposure level and fails above 2.0, and runs
# `systemd-analyze verify` (a missing /usr/local/bin/attituded is the only complaint allowed).
set -euo pipefail
cd "$(dirname "$0")/.."
unit=systemd/attituded.service
if ! command -v systemd-analyze >/dev/null; then
    echo "systemd-analyze not found (apt-get install systemd)"; exit 1
fi
level=$(systemd-analyze security --offline=true "$unit" 2>&1 | sed -n 's/.*Overall exposure level for attituded.service: \([0-9.]*\).*/\1/p')
echo "exposure: $level"
awk -v l="$level" 'BEGIN { exit !(l != "" && l <= 2.0) }' || { echo "exposure above 2.0"; exit 1; }
complaints=$(systemd-analyze verify "$unit" 2>&1 | grep -v 'attituded is not executable' || true)
if [ -n "$complaints" ]; then echo "verify: $complaints"; exit 1; fi
echo "verify: ok (binary not installed here)"
