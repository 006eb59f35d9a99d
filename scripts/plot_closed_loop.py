#!/usr/bin/env python3
"""Plots the closed-loop runs written by `fmu/model/examples/closed_loop.rs`, like the paper's
figures: attitude vs time with the governor's reference Gamma, the joint-rate command (and the
joint's actual rate), the eigen-axis error angle with the firing instant marked, and the
governor's alpha. One PNG per case CSV.

Usage: plot_closed_loop.py [DIR]   (default out/closed-loop)
"""
import csv
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TITLES = {
    "pitch120": "Pitch 120 deg (revolute joint)",
    "pitch180": "Pitch 180 deg, perching flip (revolute joint)",
    "roll20_pitch60": "Roll -20 deg / pitch 60 deg (spherical joint)",
}


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def unwrap_deg(xs):
    out, prev, off = [], None, 0.0
    for x in xs:
        if prev is not None:
            d = x - prev
            if d > math.pi:
                off -= 2 * math.pi
            elif d < -math.pi:
                off += 2 * math.pi
        prev = x
        out.append(math.degrees(x + off))
    return out


def plot_case(path):
    d = load(path)
    t = d["time"]
    name = path.stem
    three_d = name.startswith("roll")
    fire_t = next((ti for ti, f in zip(t, d["fire"]) if f > 0.5), None)

    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    ax = axes[0]
    if three_d:
        for key, ref, lab, c in [
            ("roll", "ref_roll", "roll", "tab:blue"),
            ("pitch", "ref_pitch", "pitch", "tab:orange"),
            ("yaw", "ref_yaw", "yaw", "tab:green"),
        ]:
            ax.plot(t, [math.degrees(x) for x in d[key]], color=c, label=f"body {lab}")
            ax.plot(t, [math.degrees(x) for x in d[ref]], "--", color=c, label=f"reference {lab}")
        ax.set_ylabel("ZYX Euler angle (deg)")
    else:
        ax.plot(t, unwrap_deg(d["pitch_planar"]), label="body pitch (planar)")
        ax.plot(t, unwrap_deg(d["ref_pitch_planar"]), "--", label="reference Gamma")
        ax.set_ylabel("pitch (deg)")
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)

    ax = axes[1]
    for q, c in zip("wxyz", ["k", "tab:red", "tab:green", "tab:blue"]):
        ax.plot(t, d[f"ref_q_{q}"], color=c, label=f"q_{q}")
    ax.set_ylabel("reference Gamma\n(quaternion)")
    ax.legend(loc="right", fontsize=8, ncol=4)
    ax.grid(alpha=0.3)

    ax = axes[2]
    axes_used = "xyz" if three_d else "y"
    for a, c in zip(axes_used, ["tab:red", "tab:green", "tab:blue"] if three_d else ["tab:green"]):
        ax.step(t, d[f"omega_cmd_{a}"], where="post", color=c, label=f"omega_cmd_{a}")
        ax.plot(t, d[f"omega_rel_{a}"], ":", color=c, label=f"joint rate {a}")
    ax.set_ylabel("joint rate (rad/s)")
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)

    ax = axes[3]
    ax.semilogy(t, [max(math.degrees(e), 1e-3) for e in d["theta_err"]], label="error angle theta")
    twin = ax.twinx()
    twin.plot(t, d["alpha"], color="tab:gray", lw=0.8)
    twin.set_ylim(-0.05, 1.05)
    twin.set_ylabel("governor alpha (grey)")
    ax.axhline(3.0, color="tab:red", lw=0.8, ls="--", label="fire angle 3 deg")
    ax.set_ylabel("error angle (deg)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3, which="both")

    for a in axes:
        if fire_t is not None:
            a.axvline(fire_t, color="tab:red", lw=1.0)
    if fire_t is not None:
        i = t.index(fire_t)
        axes[3].plot([fire_t], [math.degrees(d["theta_err"][i])], "r*", ms=12,
                     label=f"fire at {fire_t:.3f} s")
    axes[3].legend(loc="upper right", fontsize=8)
    fig.suptitle(TITLES.get(name, name))
    fig.tight_layout()
    out = path.with_suffix(".png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "out/closed-loop")
    files = sorted(p for p in root.glob("*.csv") if p.name != "summary.csv")
    if not files:
        sys.exit(f"no case CSVs in {root}")
    for p in files:
        print(plot_case(p))


if __name__ == "__main__":
    main()
