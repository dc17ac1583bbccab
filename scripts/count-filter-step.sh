#!/usr/bin/env bash
# Instructions per filter_step (predict + accelerometer update) under callgrind: the same
# figure whatever else the machine is doing. Needs valgrind (apt-get install valgrind).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(cargo bench --bench filter_count --no-run --message-format=json 2>/dev/null \
    | grep -o '"executable":"[^"]*filter_count[^"]*"' | tail -1 | cut -d'"' -f4)
count() {
    FILTER_STEPS=$1 valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" 2>&1 \
        | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
n=100000
base=$(count 0)
full=$(count $n)
echo "filter_step: $(( (full - base) / n )) instructions (callgrind, $n steps)"
