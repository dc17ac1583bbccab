#!/usr/bin/env bash
# Instructions heave adds per IMU frame ([estimator.heave] on, the wave model and its 90 s
# delayed heave), under callgrind: the read stage of benches/frame_count.rs (queue, framing,
# stamp, estimator) with heave on minus off, each over 110 000 frames minus 0 (past the
# smoother's 100 s of held steps), in the same 120 s simulation. Needs valgrind. About 3 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(cargo bench --bench frame_count --no-run --message-format=json 2>/dev/null \
    | grep -o '"executable":"[^"]*frame_count[^"]*"' | tail -1 | cut -d'"' -f4)
n=110000
count() {
    local out
    out=$(COUNT_HEAVE=$1 COUNT_STAGE=read COUNT_SIM_S=120 COUNT_FRAMES=$2 \
        valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" 2>&1)
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p' <<<"$out"
}
off=$(( ($(count 0 "$n") - $(count 0 0)) / n ))
on=$(( ($(count 1 "$n") - $(count 1 0)) / n ))
echo "read+stamp+queue+estimator: $off instructions a frame without heave, $on with: heave +$(( on - off )) (callgrind, $n frames)"
