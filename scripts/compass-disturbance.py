#!/usr/bin/env python3
"""Magnetic disturbances through both filters on the same bytes (docs/faults.md §5).

For each sea (moderate, rough, calm, the default trial), gyro (FOG, MEMS) and disturbance
(START,LEN,DEG), one 300 s capture at 200 Hz from `attituded simulate --compass-disturbance`,
replayed by `attituded replay` with the report's EKF and with the inertial navigator. Prints,
per filter, the samples from 60 s on that are outside 3σ on an axis while the status is not
`degraded` (trusted and wrong), the worst yaw error (deg) and the end yaw-bias error (deg/s).
About 4 minutes on 2 cores.

    cargo build --release && scripts/compass-disturbance.py [BINARY]
"""
import csv
import itertools
import re
import subprocess
import sys
import tempfile
from pathlib import Path

BIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/attituded"
SEAS = ["moderate", "rough", "calm", "seed"]
GYROS = ["fog", "mems"]
DISTURBANCES = ["150,60,8", "150,60,-15", "150,10,4", "150,150,8", "150,60,30", "150,60,3"]
FILTERS = ["report", "ins"]


def score(truth_csv, est_csv):
    truth = list(csv.DictReader(open(truth_csv)))
    rows = list(csv.DictReader(open(est_csv)))
    ti, wrong, worst, n = 0, 0, 0.0, 0
    for r in rows:
        t = float(r["imu_time_s"])
        if t < 60.0:
            continue
        while ti + 1 < len(truth) and float(truth[ti + 1]["t_s"]) <= t + 1e-6:
            ti += 1
        q = truth[ti]
        err = [
            float(r["roll_deg"]) - float(q["roll_deg"]),
            float(r["pitch_deg"]) - float(q["pitch_deg"]),
            (float(r["yaw_deg"]) - float(q["yaw_deg"]) + 540.0) % 360.0 - 180.0,
        ]
        std = [float(r["std_roll_deg"]), float(r["std_pitch_deg"]), float(r["std_yaw_deg"])]
        worst = max(worst, abs(err[2]))
        n += 1
        if any(abs(err[i]) > 3.0 * std[i] for i in range(3)) and r["status"] != "degraded":
            wrong += 1
    bias = float(rows[-1]["bias_y_dps"]) - float(truth[-1]["bias_y_dps"])
    return wrong, n, worst, bias


def main():
    print("| sea | gyro | disturbance | " + " | ".join(
        f"{f}: trusted and wrong / worst yaw / end yaw-bias error" for f in FILTERS) + " |")
    print("|---|---|---|" + "---|" * len(FILTERS))
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        cap = work / "cap"
        for sea, gyro, d in itertools.product(SEAS, GYROS, DISTURBANCES):
            args = [BIN, "simulate", "--duration", "300", "--rate", "200", "--seed", "1",
                    "--compass-disturbance", d, "--out", str(cap), "--force"]
            if sea != "seed":
                args += ["--sea-state", sea]
            if gyro == "mems":
                args += ["--gyro", "mems"]
            subprocess.run(args, check=True, capture_output=True)
            cfg = (cap / "estimator.toml").read_text()
            cells = []
            for f in FILTERS:
                conf = work / f"{f}.toml"
                # Each filter named, whichever the capture holds (not the heave's `filter`).
                conf.write_text(re.sub(r'(?m)^filter = "(report|ins)"', f'filter = "{f}"', cfg))
                out = work / f"{f}.csv"
                subprocess.run([BIN, "replay", str(cap), "--config", str(conf), "--out", str(out)],
                               check=True, capture_output=True)
                wrong, n, worst, bias = score(cap / "truth.csv", out)
                cells.append(f"{wrong} of {n} / {worst:.2f}° / {bias:+.4f}")
            print(f"| {sea} | {gyro} | {d} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
