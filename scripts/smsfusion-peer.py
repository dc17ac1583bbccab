#!/usr/bin/env python3
"""The peer on the same bytes: 4Subsea's smsfusion (PyPI `smsfusion`, MIT; a multiplicative
EKF aided INS / AHRS) run on a capture written by `attituded simulate` or `record`, scored
against the capture's truth.csv as `attituded replay` scores attituded.

It reads what the daemon reads: imu.bin (KVH format A or C frames), compass.nmea (HDT, HDG,
HDM, corrected to true as the capture's estimator.toml says) and gnss.log (RMC/VTG speed and
course, GGA position), in the order and at the arrival times of timeline.csv. Modes:

- ahrs: smsfusion.AHRS, the compass as heading aiding and its zero-velocity pseudo-aiding;
- speed: smsfusion.AidedINS with the capture's stated speed along the compass heading as
  velocity aiding (σ 0.5 m/s) and the heading (the peer's "AHRS + stated speed");
- aided: smsfusion.AidedINS with GNSS velocity (σ 0.2 m/s) and position (σ 2 m) at each
  epoch, and the heading.

Prints one JSON line: {"mode", "att_rms_deg": [r, p, y] from 30 s on, "bias_err_end_dps",
"samples", "frames"}. Needs numpy and smsfusion (with numba): scripts/peers.sh makes the
venv and runs it beside `attituded replay`.
"""

import argparse
import csv
import json
import math
import struct
import sys
import tomllib

import numpy as np
import smsfusion

G = 9.80665
RMS_FROM_S = 30.0
SAMPLE_EVERY_S = 0.01


def frames(buf, fmt):
    """Yields (gyro[3], accel_g[3], seq) of each whole frame in buf (header-synchronised)."""
    header = b"\xfe\x81\xff\x55" if fmt == "a" else b"\xfe\x81\xff\x57"
    size = 36 if fmt == "a" else 38
    i = 0
    while True:
        j = buf.find(header, i)
        if j < 0 or j + size > len(buf):
            return j if j >= 0 else len(buf)
        f = buf[j : j + size]
        vals = struct.unpack(">6f", f[4:28])
        yield vals[:3], vals[3:], j + size
        i = j + size


def nmea_fields(line):
    line = line.strip()
    if not line.startswith("$") or "*" not in line:
        return None
    body, _, ck = line[1:].partition("*")
    c = 0
    for ch in body.encode():
        c ^= ch
    try:
        if int(ck[:2], 16) != c:
            return None
    except ValueError:
        return None
    return body.split(",")


def true_heading(f, dev_deg, decl_deg):
    kind = f[0][2:]
    try:
        if kind == "HDT":
            return float(f[1])
        if kind == "HDM":
            return float(f[1]) + dev_deg + decl_deg
        if kind == "HDG":
            h = float(f[1])
            d = float(f[2]) * (1 if f[3] == "E" else -1) if f[2] else dev_deg
            v = float(f[4]) * (1 if f[5] == "E" else -1) if f[4] else decl_deg
            return h + d + v
    except (ValueError, IndexError):
        return None
    return None


def gnss_report(f):
    """(kind, value) from RMC/VTG (speed m/s, course deg) or GGA (lat, lon, alt)."""
    kind = f[0][2:]
    try:
        if kind == "RMC" and f[2] == "A" and f[7] and f[8]:
            return "vel", (float(f[7]) * 0.514444, float(f[8]))
        if kind == "GGA" and f[6] not in ("", "0") and f[2] and f[4]:
            lat = int(f[2][:2]) + float(f[2][2:]) / 60.0
            lat *= 1 if f[3] == "N" else -1
            lon = int(f[4][:3]) + float(f[4][3:]) / 60.0
            lon *= 1 if f[5] == "E" else -1
            return "pos", (lat, lon, float(f[9] or 0.0))
    except (ValueError, IndexError):
        return None
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("capture")
    ap.add_argument("--mode", choices=["ahrs", "speed", "aided"], default="ahrs")
    a = ap.parse_args()
    d = a.capture
    cfg = tomllib.load(open(f"{d}/estimator.toml", "rb"))
    est = cfg["estimator"]
    fmt = cfg.get("imu_format", "a")
    rate = est["imu_rate_hz"]
    if any(abs(x) > 0 for x in est.get("mount_rpy_deg", [0, 0, 0])):
        sys.exit("smsfusion-peer: a rotated mounting is not handled")
    gscale = math.pi / 180 if est.get("gyro_unit") == "deg" else 1.0
    if est.get("gyro_output") == "delta_angle":
        gscale *= rate
    dev = cfg.get("compass_deviation_deg", 0.0)
    decl = cfg.get("compass_declination_deg", 0.0)
    noise = est.get("noise", {})
    head_var = noise.get("compass_noise_std_deg", 3.0) ** 2
    arw = math.radians(noise.get("gyro_arw_deg_rt_h", 0.05) / 60.0)
    # The bias as a Gauss-Markov process of 1 deg/s (the prior the estimator's
    # init_bias_std_dps gives), slow enough to be a constant over a trial.
    b_std = math.radians(noise.get("init_bias_std_dps", 1.0))
    err_gyro = {"N": arw, "B": b_std, "tau_cb": 1e7}
    p0 = np.diag([1.0] * 3 + [1.0] * 3 + [math.radians(5.0) ** 2] * 3 + [b_std**2] * 3)
    speed = est.get("speed_mps")

    if a.mode == "ahrs":
        f = smsfusion.AHRS(rate, err_gyro=err_gyro, P0_prior=p0)
    else:
        f = smsfusion.AidedINS(rate, err_gyro=err_gyro, P0_prior=p0)

    streams = {p: open(f"{d}/{n}", "rb").read() for p, n in
               [("imu", "imu.bin"), ("compass", "compass.nmea"), ("gnss", "gnss.log")]}
    pos = {p: 0 for p in streams}
    pending = {"imu": b"", "compass": b"", "gnss": b""}
    head = None
    vel = None
    fix = None
    ned = None
    t_imu = 0.0
    n_frames = 0
    out = []
    next_sample = 0.0
    for row in csv.DictReader(open(f"{d}/timeline.csv")):
        p, n = row["port"], int(row["len"])
        chunk = streams[p][pos[p] : pos[p] + n]
        pos[p] += n
        pending[p] += chunk
        if p in ("compass", "gnss"):
            *lines, pending[p] = pending[p].split(b"\n")
            for line in lines:
                fl = nmea_fields(line.decode("ascii", "replace"))
                if not fl:
                    continue
                if p == "compass":
                    h = true_heading(fl, dev, decl)
                    if h is not None:
                        head = h
                else:
                    r = gnss_report(fl)
                    if r and r[0] == "vel":
                        s, c = r[1]
                        vel = np.array([s * math.cos(math.radians(c)), s * math.sin(math.radians(c)), 0.0])
                    elif r and r[0] == "pos":
                        if ned is None:
                            ned = smsfusion.FixedNED(*r[1])
                        fix = np.asarray(ned.to_xyz(*r[1]))
            continue
        buf = pending["imu"]
        gen = frames(buf, fmt)
        consumed = 0
        while True:
            try:
                gyro, acc, consumed = next(gen)
            except StopIteration as e:
                consumed = e.value if e.value is not None else consumed
                break
            n_frames += 1
            t_imu = (n_frames - 1) / rate
            w = np.asarray(gyro) * gscale
            fi = np.asarray(acc) * G
            kw = {}
            if head is not None:
                kw.update(head=head, head_var=head_var, head_degrees=True)
                hv = head
                head = None
            else:
                hv = None
            if a.mode == "ahrs":
                f.update(fi, w, **kw)
            else:
                if a.mode == "speed" and speed is not None and hv is not None:
                    psi = math.radians(hv)
                    kw.update(vel=np.array([speed * math.cos(psi), speed * math.sin(psi), 0.0]),
                              vel_var=np.array([0.25, 0.25, 0.25]))
                if a.mode == "aided":
                    if vel is not None:
                        kw.update(vel=vel, vel_var=np.array([0.04, 0.04, 0.04]))
                        vel = None
                    if fix is not None:
                        kw.update(pos=fix, pos_var=np.array([4.0, 4.0, 4.0]))
                        fix = None
                f.update(fi, w, **kw)
            if t_imu + 0.5 / rate >= next_sample:
                e = f.euler(degrees=True)
                out.append((t_imu, e[0], e[1], e[2], *f.bias_gyro(degrees=True)))
                next_sample += SAMPLE_EVERY_S
        pending["imu"] = buf[consumed:]

    truth = []
    for r in csv.DictReader(open(f"{d}/truth.csv")):
        truth.append((float(r["t_s"]), float(r["roll_deg"]), float(r["pitch_deg"]),
                      float(r["yaw_deg"]), float(r["bias_r_dps"]), float(r["bias_p_dps"]),
                      float(r["bias_y_dps"])))
    ti = 0
    sq = [0.0, 0.0, 0.0]
    k = 0
    for t, r, p, y, *_ in out:
        while ti + 1 < len(truth) and truth[ti + 1][0] <= t + 1e-6:
            ti += 1
        if t < RMS_FROM_S:
            continue
        tr = truth[ti]
        err = [r - tr[1], p - tr[2], (y - tr[3] + 540.0) % 360.0 - 180.0]
        for i in range(3):
            sq[i] += err[i] ** 2
        k += 1
    last = out[-1]
    print(json.dumps({
        "mode": a.mode,
        "att_rms_deg": [math.sqrt(s / max(k, 1)) for s in sq],
        "bias_err_end_dps": [last[4 + i] - truth[ti][4 + i] for i in range(3)],
        "samples": k,
        "frames": n_frames,
    }))


if __name__ == "__main__":
    main()
