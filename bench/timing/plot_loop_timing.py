#!/usr/bin/env python3
"""Histogram PNG of lwrctl_loop_timing's samples (issue 11): step() execution time and
wake-up lateness of the 1 kHz loop, log-scale counts, median / p99 / p99.9 / max marked.
    plot_loop_timing.py DIR      (reads DIR/loop_timing.csv, writes DIR/loop_timing.png)
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def pct(v, q):
    s = sorted(v)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))]


def main():
    d = sys.argv[1]
    late, step = [], []
    with open(os.path.join(d, "loop_timing.csv")) as f:
        for row in csv.DictReader(f):
            late.append(float(row["lateness_us"]))
            step.append(float(row["step_us"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, v, title in ((axes[0], step, "step() execution time"), (axes[1], late, "wake-up lateness")):
        ax.hist(v, bins=200, color="tab:blue")
        ax.set_yscale("log")
        ax.set_xlabel("us")
        ax.set_ylabel("cycles")
        for q, c, name in ((0.5, "tab:green", "median"), (0.99, "tab:orange", "p99"),
                           (0.999, "tab:red", "p99.9"), (1.0, "black", "max")):
            x = pct(v, q)
            ax.axvline(x, color=c, linestyle="--", linewidth=1, label=f"{name} {x:.1f}")
        ax.set_title(f"{title}, {len(v)} cycles at 1 kHz")
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = os.path.join(d, "loop_timing.png")
    fig.savefig(out, dpi=100)
    print("wrote " + out)


if __name__ == "__main__":
    main()
