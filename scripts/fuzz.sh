#!/usr/bin/env bash
# Fuzzing: writes the seed corpora of the cargo-fuzz targets in fuzz/ (kvh_framer,
# compass_framer, pipeline from the simulator; gnss_reader from the GNSS encoders), builds the
# targets, and runs each for SECONDS (default 60). Fails on the first crash, leaving the input
# in fuzz/artifacts/TARGET/. CI runs `scripts/fuzz.sh 60`; docs/developing.md §2 has the longer run.
#
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
#
# cargo fuzz passes nightly-only rustc flags (-Z sanitizer=address); RUSTC_BOOTSTRAP=1 lets the
# stable toolchain take them, so no nightly is needed. Installs cargo-fuzz if missing; building
# libFuzzer needs a C++ compiler.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(kvh_framer compass_framer pipeline gnss_reader)
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}
if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --version 0.13.2 --locked
fi
# Before RUSTC_BOOTSTRAP is set: the example shares the root build.
cargo run --release --quiet --example fuzz_corpus -- fuzz/corpus >/dev/null
export RUSTC_BOOTSTRAP=1
cd fuzz
start=$(date +%s)
cargo fuzz build
echo "fuzz build: $(( $(date +%s) - start )) s"
for t in "${targets[@]}"; do
    echo "== $t: ${seconds} s"
    # -timeout: an input that takes 10 s is a hang, reported as a crash. The progress lines
    # (NEW, REDUCE, pulse) and the recommended dictionary are left out of the log.
    set +e +o pipefail
    cargo fuzz run "$t" -- -max_total_time="$seconds" -timeout=10 -print_final_stats=1 2>&1 \
        | grep -v -e '^#[0-9]*[[:space:]]*\(NEW\|REDUCE\|pulse\)' -e '# Uses: [0-9]*$'
    status=${PIPESTATUS[0]}
    set -e -o pipefail
    if [ "$status" -ne 0 ]; then
        echo "fuzz: $t failed; the input is in fuzz/artifacts/$t/"
        exit 1
    fi
done
