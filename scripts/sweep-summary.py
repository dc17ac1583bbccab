#!/usr/bin/env python3
"""Per-sea summary of `attituded sweep`'s JSON line (stdin): one row per sea and installation."""
import json
import sys

lines = [l for l in sys.stdin.read().splitlines() if l.startswith("{")]
d = json.loads(lines[-1])
groups = {}
for r in d["results"]:
    t = r["trial"]
    groups.setdefault((t["sea"]["label"], t["told"]), []).append(r)
print("| sea | installation told | trials | PASS | worst end \\|bias err\\| r/p/y, deg/s | worst attitude RMS r/p/y, deg | least share within 3σ (att / bias) | RMS error / σ, attitude r, p | RMS error / σ, bias r, p, y |")
print("|---|:-:|---:|---:|---|---|---|---|---|")
for (sea, told), rs in groups.items():
    a = [r["accuracy"] for r in rs]
    be = [max(abs(x["bias_err_end_dps"][i]) for x in a) for i in range(3)]
    ar = [max(x["att_rms_deg"][i] for x in a) for i in range(3)]
    att = [v for x in a for v in x["att_err_over_sigma"][:2]]
    bia = [v for x in a for v in x["bias_err_over_sigma"]]
    print(
        "| %s | %s | %d | %d | %s | %s | %.3f / %.3f | %.2f-%.2f | %.2f-%.2f |"
        % (
            sea,
            "y" if told else "n",
            len(rs),
            sum(r["pass"] for r in rs),
            " / ".join("%.4f" % v for v in be),
            " / ".join("%.3f" % v for v in ar),
            min(x["att_within_3sigma"] for x in a),
            min(x["bias_within_3sigma"] for x in a),
            min(att),
            max(att),
            min(bia),
            max(bia),
        )
    )
