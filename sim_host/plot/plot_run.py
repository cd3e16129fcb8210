#!/usr/bin/python3
"""Plots of one lwrctl-sim run, the equivalents of the paper's Figures 5-8 and 11-14.

usage: /usr/bin/python3 sim_host/plot/plot_run.py RUN_DIR [--dpi N]

Reads RUN_DIR/timeseries.csv and RUN_DIR/summary.json and writes
  tasks.png     task errors per task (force error, position errors, quaternion vector
                part): Figs. 5, 7 (top), 8, 12, 13
  tau_ext.png   external torque estimated by the observer (eq. 21) and the true one from
                the simulator, plus the tip force f_x, f_y (Case I) or the estimation
                error: Figs. 6, 7 (bottom), 11 (bottom), 14 (top)
  joints.png    joint trajectory q(t) against q_d: Fig. 14 (bottom)
  quaternion.png  eta and eps of the orientation task (Case II): Fig. 11 (top)
The push intervals of the scenario are shaded and labelled (A, B, C, D). A run that
did not end "ok" (summary.json "result": non-finite stop, safe hold, fallback) says so
in the figure titles.
"""
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(run_dir):
    with open(os.path.join(run_dir, "timeseries.csv")) as f:
        reader = csv.reader(f)
        header = next(reader)
        # reshape: a run of one logged cycle still gives a 2-D table
        data = np.array([[float(x) for x in row] for row in reader], dtype=float).reshape(-1, len(header))
    with open(os.path.join(run_dir, "summary.json")) as f:
        summary = json.load(f)
    return {name: data[:, i] for i, name in enumerate(header)}, summary


# Outside the axes, right: legends then hide neither the curves nor the interval letters.
LEGEND = dict(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)


def shade(ax, summary):
    for iv in summary["intervals"]:
        color = "0.85" if iv["name"] != "I" else "0.95"
        ax.axvspan(iv["start"], iv["end"], color=color, zorder=0)
        ax.text(0.5 * (iv["start"] + iv["end"]), 1.0, iv["name"], transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=8)


def title(summary):
    obs = "with observer" if summary["observer_compensation"] else "WITHOUT observer compensation"
    status = summary.get("result", {}).get("status", "ok")
    note = "" if status == "ok" else f" [{status.replace('_', ' ')}]"
    return f"{summary['scenario']} ({summary['stack']}), {obs}{note}"


def main():
    run_dir = sys.argv[1]
    dpi = int(sys.argv[sys.argv.index("--dpi") + 1]) if "--dpi" in sys.argv else 80
    d, s = load(run_dir)
    t = d["t"]

    tasks = s["tasks"]
    fig, axes = plt.subplots(len(tasks), 1, figsize=(9, 2.2 * len(tasks) + 0.6), sharex=True, squeeze=False)
    for ax, task in zip(axes[:, 0], tasks):
        i = task["index"]
        if task["kind"] == "force":
            ax.plot(t, d[f"task{i}_f"], label=f"f~ = f_d - f_{task['axes']}")
            ax.set_ylabel("force error [N]")
        elif task["kind"] == "orientation":
            for c in "xyz":
                ax.plot(t, d[f"quat_eps_{c}"], label=f"eps_{c}")
            ax.set_ylabel("eps_de [-]")
        else:
            for c in task["axes"]:
                ax.plot(t, 1e3 * d[f"task{i}_{c}"], label=f"{c}_d - {c}")
            ax.set_ylabel("error [mm]")
        shade(ax, s)
        ax.set_title(f"{task['label']}", fontsize=9, loc="left", pad=12)
        ax.legend(**LEGEND)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title(s), fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "tasks.png"), dpi=dpi)
    plt.close(fig)

    # The force-task axes (any of x, y, z); the other tip-force components are tangential.
    force_axes = "".join(task["axes"] for task in tasks if task["kind"] == "force")
    has_force = bool(force_axes)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for j in range(1, 8):
        axes[0].plot(t, d[f"tau_ext_est{j}"], label=f"{j}")
        axes[1].plot(t, d[f"tau_ext_true{j}"], label=f"{j}")
    axes[0].set_ylabel("estimated [N m]")
    axes[0].set_title("tau_ext estimated by the observer (eq. 21, -r)", fontsize=9, loc="left", pad=12)
    axes[1].set_ylabel("true [N m]")
    axes[1].set_title("tau_ext true (simulator: -J_c^T F of the pushes)", fontsize=9, loc="left", pad=12)
    axes[0].legend(**LEGEND)
    if has_force:
        for c in "xyz":
            if c not in force_axes:
                axes[2].plot(t, d[f"f_tip_{c}"], label=f"f_{c}")
        axes[2].set_ylabel("tip force [N]")
        axes[2].set_title("force sensor, tangential components (robot on platform)", fontsize=9, loc="left", pad=12)
    else:
        err = np.sqrt(sum((d[f"tau_ext_est{j}"] - d[f"tau_ext_true{j}"]) ** 2 for j in range(1, 8)))
        axes[2].plot(t, err, label="|estimated - true|")
        axes[2].set_ylabel("[N m]")
        axes[2].set_title("observer error norm", fontsize=9, loc="left", pad=12)
    axes[2].legend(**LEGEND)
    for ax in axes:
        shade(ax, s)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title(s), fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "tau_ext.png"), dpi=dpi)
    plt.close(fig)

    fig, ax = plt.subplots(1, 1, figsize=(9, 3.2))
    qd = s["null_space"]["q_d"]
    for j in range(1, 8):
        line, = ax.plot(t, d[f"q{j}"], label=f"q{j}")
        ax.axhline(qd[j - 1], color=line.get_color(), ls=":", lw=0.8)
    shade(ax, s)
    ax.set_ylabel("q [rad] (dotted: q_d)")
    ax.set_xlabel("t [s]")
    ax.legend(**LEGEND)
    ax.grid(alpha=0.3)
    ax.set_title(title(s) + ": joint trajectory", fontsize=10, pad=12)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "joints.png"), dpi=dpi)
    plt.close(fig)

    if any(task["kind"] == "orientation" for task in tasks):
        fig, axes = plt.subplots(2, 1, figsize=(9, 4), sharex=True)
        axes[0].plot(t, d["quat_eta"], label="eta_de")
        axes[0].set_ylabel("eta [-]")
        for c in "xyz":
            axes[1].plot(t, d[f"quat_eps_{c}"], label=f"eps_{c}")
        axes[1].set_ylabel("eps [-]")
        for ax in axes:
            shade(ax, s)
            ax.legend(**LEGEND)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(title(s) + ": quaternion of R_d R_e^T", fontsize=10)
        fig.tight_layout()
        fig.savefig(os.path.join(run_dir, "quaternion.png"), dpi=dpi)
        plt.close(fig)


if __name__ == "__main__":
    main()
