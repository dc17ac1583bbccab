#!/usr/bin/env bash
# The filters beside the peer on the same bytes: for each class of trial (FOG unless said,
# 300 s at 200 Hz, seed 1 unless SEED is set), one capture from `attituded simulate`, replayed
# by `attituded replay` with the report's EKF (filter = "report") and with the inertial
# navigator (filter = "ins"), and run through 4Subsea's smsfusion 1.9.1
# (scripts/smsfusion-peer.py, in a venv under target/peers-venv) in the mode that fits what
# the class tells: AHRS with the compass; where the installation is described, also the aided
# INS with the stated speed along the compass heading (the better of the two is shown); the
# aided INS with GNSS velocity and position where there is a receiver.
# Prints a Markdown table of roll/pitch/yaw RMS (deg, from 30 s on) and the largest end
# |bias error| (deg/s). About 8 minutes on 2 cores once the venv exists (14 classes).
#
#     scripts/peers.sh [OUT.md]
set -euo pipefail
cd "$(dirname "$0")/.."
seed=${SEED:-1}
cargo build --release -q
bin=target/release/attituded
venv=target/peers-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q 'smsfusion==1.9.1'
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
swell="$work/swell.toml"
cat >"$swell" <<'EOF'
roll_rate_rms_dps = 6.27
pitch_rate_rms_dps = 3.76
roll_period_s = [6.0, 10.0]
pitch_period_s = [5.25, 8.75]
yaw_rate_rms_dps = 0.5
yaw_period_s = [6.0, 10.0]
heave_accel_rms_mps2 = 0.5
heave_period_s = [6.0, 10.0]
wave_following = 0.7
EOF

# class | simulate flags | described (y/n) | smsfusion mode
classes=(
    "report-like sea|--sea-state seed|y|speed"
    "rough sea|--sea-state rough|y|speed"
    "long swell, hull following 70 % of the slope|--sea $swell|y|speed"
    "calm|--sea-state calm|y|speed"
    "MEMS gyro|--gyro mems|y|speed"
    "magnetic compass ±3.6°, 0.5 s lag, 1° noise (HDT)|--compass-deviation 1,3,-2 --compass-lag-s 0.5 --compass-noise-deg 1 --compass-sentence hdt|y|speed"
    "nothing described|--sea-state seed|n|ahrs"
    "GNSS 5 Hz, nothing described|--gnss-rate 5|n|aided"
    "long swell + GNSS 5 Hz, described|--sea $swell --gnss-rate 5|y|aided"
    "speed ±1 m/s over 2 min, described|--speed-variation 1.0,120|y|speed"
    "MEMS gyro + GNSS 5 Hz, nothing described|--gyro mems --gnss-rate 5|n|aided"
    "GNSS 5 Hz silent 120-180 s, nothing described|--gnss-rate 5 --gnss-outage 120,60|n|aided"
    "GNSS 5 Hz on a 2.5 m mast, nothing described|--gnss-rate 5 --gnss-antenna-m 0.5,0,-2.5|n|aided"
    "magnetic compass ±3.6°, 0.5 s lag + GNSS 5 Hz, nothing described|--compass-deviation 1,3,-2 --compass-lag-s 0.5 --compass-noise-deg 1 --compass-sentence hdt --gnss-rate 5|n|aided"
)

row() { # capture config -> "r / p / y | bias"
    "$bin" replay "$1" --config "$2" 2>/dev/null | tail -1 | python3 -c '
import json, sys
d = json.loads(sys.stdin.read())
r = d["att_rms_deg"]; b = max(abs(v) for v in d["bias_err_dps"]["300"])
print("%.3f / %.3f / %.3f | %.4f" % (r[0], r[1], r[2], b))'
}

{
echo "| class | report EKF r / p / y | bias | navigator r / p / y | bias | smsfusion r / p / y | bias | smsfusion mode |"
echo "|---|---|---:|---|---:|---|---:|---|"
for c in "${classes[@]}"; do
    IFS='|' read -r name flags told mode <<<"$c"
    cap="$work/cap"
    # shellcheck disable=SC2086
    "$bin" simulate --duration 300 --rate 200 --seed "$seed" $flags --out "$cap" --force >/dev/null
    cfg="$cap/estimator.toml"
    if [ "$told" = n ]; then
        # Ports only: no lever arm, no antenna, no speed, no latitude.
        sed -i -e 's/^lever_arm_m = .*/lever_arm_m = [0.0, 0.0, 0.0]/' \
            -e 's/^gnss_antenna_m = .*/gnss_antenna_m = [0.0, 0.0, 0.0]/' \
            -e '/^speed_mps = /d' -e '/^latitude_deg = /d' "$cfg"
    fi
    # Each filter named, whichever the capture's estimator.toml holds (the heave's own
    # `filter` key is neither).
    sed -E 's/^filter = "(report|ins)"/filter = "report"/' "$cfg" >"$work/report.toml"
    sed -E 's/^filter = "(report|ins)"/filter = "ins"/' "$cfg" >"$work/ins.toml"
    rep=$(row "$cap" "$work/report.toml")
    ins=$(row "$cap" "$work/ins.toml")
    # The peer's best: where the class has a stated speed, its AHRS mode too (the better
    # roll/pitch of the two is shown).
    modes=$mode
    [ "$mode" = speed ] && modes="speed ahrs"
    peer=$(for m in $modes; do "$venv/bin/python" scripts/smsfusion-peer.py "$cap" --mode "$m"; done \
        | python3 -c '
import json, sys
runs = [json.loads(l) for l in sys.stdin if l.strip()]
d = min(runs, key=lambda d: max(d["att_rms_deg"][:2]))
r = d["att_rms_deg"]; b = max(abs(v) for v in d["bias_err_end_dps"])
print("%.3f / %.3f / %.3f | %.4f | %s" % (r[0], r[1], r[2], b, d["mode"]))')
    echo "| $name | $rep | $ins | $peer |"
done
} | tee "${1:-/dev/null}"
