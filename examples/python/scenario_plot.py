#!/usr/bin/env python3
"""A scenario's task errors with and without the observer, plotted with matplotlib.

    PYTHONPATH=build/host-release/python /usr/bin/python3 examples/python/scenario_plot.py [case1] [out.png]
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lwrctl import sim  # noqa: E402

name = sys.argv[1] if len(sys.argv) > 1 else "case1"
png = sys.argv[2] if len(sys.argv) > 2 else f"{name}_errors.png"
runs = {"with observer": sim.run(name), "without observer": sim.run(name, observer=False)}
# task<i>_<axis>: Output::task_error of task i (x_d - x [m]; force: f_d - f_f [N])
columns = [c for c in runs["with observer"].series if c.startswith("task")]
fig, axes = plt.subplots(len(columns), 1, sharex=True, figsize=(8, 1.8 * len(columns)))
for ax, col in zip(axes if len(columns) > 1 else [axes], columns):
    for label, r in runs.items():
        ax.plot(r.time, r.series[col], label=label, lw=0.8)
    ax.set_ylabel(col, fontsize=7)
axes[-1].set_xlabel("t [s]")
axes[0].legend(fontsize=7)
fig.tight_layout()
fig.savefig(png, dpi=120)
print(png, "; status:", {k: r.summary["result"]["status"] for k, r in runs.items()})
