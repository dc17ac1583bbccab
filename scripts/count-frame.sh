#!/usr/bin/env bash
# Instructions of the daemon's own work per IMU frame, by stage, under callgrind (user space
# only: the kernel's reads and wake-ups are not counted). Each figure is the difference of a
# run over N frames and one over 0, divided by N; benches/frame_count.rs says what each stage
# holds. Needs valgrind (apt-get install valgrind). About 10 minutes here.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(cargo bench --bench frame_count --no-run --message-format=json 2>/dev/null \
    | grep -o '"executable":"[^"]*frame_count[^"]*"' | tail -1 | cut -d'"' -f4)
n=${COUNT_N:-20000}
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
# count STAGE EVERY FRAMES: the instructions collected in the whole process (every thread).
count() {
    local sub="" expect=$(( $3 / $2 ))
    if [ "$1" = put ] && [ "$3" -gt 0 ]; then
        "$bin" subscribe "$port" "$expect" >/tmp/frame_count_sub.$$ &
        sub=$!
        until grep -q listening /tmp/frame_count_sub.$$ 2>/dev/null; do sleep 0.2; done
    fi
    local out
    out=$(COUNT_STAGE=$1 ATTITUDE_EVERY=$2 COUNT_FRAMES=$3 COUNT_SUBSCRIBER_PORT=$port \
        valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" 2>&1)
    if ! grep -q "drops 0 put_failures 0" <<<"$out"; then
        echo "frame_count $1 $2 $3: $(grep -E '^frames|rror' <<<"$out")" >&2
        exit 1
    fi
    if [ -n "$sub" ]; then
        wait "$sub"
        if ! grep -q "received $expect\$" /tmp/frame_count_sub.$$; then
            echo "the subscriber got $(cat /tmp/frame_count_sub.$$), not $expect" >&2
            exit 1
        fi
        rm -f /tmp/frame_count_sub.$$
    fi
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p' <<<"$out"
}
per_frame() { echo $(( ($(count "$1" "$2" "$n") - $(count "$1" "$2" 0)) / n )); }
read_=$(per_frame read 10)
for every in 10 1; do
    msg=$(per_frame message "$every")
    put=$(per_frame put "$every")
    echo "attitude every $every frame(s): read+stamp+queue+estimator $read_, messages +$(( msg - read_ )), publishing thread (JSON, latest, zenoh put and tx) +$(( put - msg )): $put instructions a frame (callgrind, $n frames)"
done
