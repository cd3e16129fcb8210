#!/usr/bin/env python3
"""Plots of a traced impact run (lwrctl-sim collisions --trace FILE --out DIR): the
detection residual r_det and its high pass r_hp (collision.hpp) per joint with their
levels, the first contact (ground truth) and the detection instant, the class and the
reaction mode. Usage: plot_collision.py DIR/trace.csv OUT.png [title]"""
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

csv, out = sys.argv[1], sys.argv[2]
title = sys.argv[3] if len(sys.argv) > 3 else csv
d = np.genfromtxt(csv, delimiter=",", names=True)
t = d["t"]
contact = d["truth_contact"] > 0
first = t[np.argmax(contact)] if contact.any() else None
coll = d["class"] == 2
det = None
if first is not None:
    after = coll & (t >= first)
    det = t[np.argmax(after)] if after.any() else None
joints = [j for j in range(1, 8) if np.max(np.abs(d[f"rt{j}"])) > 0.2 or np.max(np.abs(d[f"r{j}"])) > 1.0][:4]
if not joints:
    joints = [2, 4]
fig, ax = plt.subplots(len(joints) + 2, 1, figsize=(9, 2.1 * (len(joints) + 2)), sharex=True)
for a, j in zip(ax, joints):
    a.plot(t, d[f"r{j}"], label=f"r_det,{j}")
    a.plot(t, d[f"hp{j}"], label=f"r_hp,{j} (high pass)")
    a.plot(t, d[f"rt{j}"], "k:", lw=1, label="true -tau_ext (filtered)")
    for lv, st, nm in (("lo", "--", "contact level"), ("up", "-.", "collision level"), ("im", ":", "impact level")):
        a.plot(t, d[f"{lv}{j}"], color="C3", ls=st, lw=0.8, label=nm)
        a.plot(t, -d[f"{lv}{j}"], color="C3", ls=st, lw=0.8)
    a.set_ylabel(f"joint {j} [N m]")
    lim = max(2.0, 1.3 * np.max(np.abs(d[f"r{j}"])))
    a.set_ylim(-lim, lim)
    a.legend(fontsize=6, ncol=3, loc="upper right")
ax[-2].plot(t, d["truth_force"], label="contact force |F| (manifolds)")
ax[-2].plot(t, d["force_hat"], label="identified |F|")
ax[-2].set_ylabel("[N]")
ax[-2].legend(fontsize=7)
ax[-1].step(t, d["class"], where="post", label="class (0 none, 1 contact, 2 collision)")
ax[-1].step(t, d["reacting"] + 0.05, where="post", label="reaction latched")
ax[-1].set_ylabel("class")
ax[-1].set_xlabel("t [s]")
ax[-1].legend(fontsize=7)
for a in ax:
    if first is not None:
        a.axvline(first, color="k", lw=0.6)
    if det is not None:
        a.axvline(det, color="C3", lw=0.6)
msg = ""
if first is not None:
    msg = f"first contact {first:.3f} s (black)"
    if det is not None:
        msg += f", detected {det:.3f} s (red): {1e3 * (det - first):.0f} ms"
fig.suptitle(f"{title}\n{msg}", fontsize=9)
fig.tight_layout()
fig.savefig(out, dpi=110)
