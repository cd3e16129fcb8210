#!/usr/bin/env python3
"""Checks of vcan.board_aarch64_matches_x86 (tests/vcan/board-aarch64.sh) on the VM's outputs.

The x86-64 and the aarch64 lwrctl-board, each against `lwrctl-sim plant` with the same
bus and controller files:
1. both runs complete: exit 0, every planned cycle, drives disabled at the end, the plant
   ok; the aarch64 one really ran as aarch64 code (its summary's machine) under qemu-user;
2. no late frame in either run (every cycle stepped on fresh feedback of all 7 joints and
   the sensor), so the two loops ran the same cycles in lockstep with the plant's SYNCs;
3. row for row, as text, with no tolerance:
   - the boards' ctrl.csv (t, q, tau, mode, fresh bits of every cycle): q is what the
     TPDOs carried (encoder counts), tau the controller's output before the RPDO's
     quantization, printed with 17 significant digits (every double exactly): the two
     builds' controllers computed the same bits;
   - the plant's timeseries.csv (t, q, qd, tau of every cycle: csv_every 1): tau there
     is the torque the drives received (0.1 mN m steps, below 1000 N m exact in the
     CSV's 7 significant digits), q and qd the Bullet state the plant integrated from it.
"""
import csv
import json
import re
import sys

out = sys.argv[1]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


ARCHS = ("x86_64", "aarch64")
rcs = dict(re.findall(r"^(.*) rc=(\d+)$", open(f"{out}/rc.txt").read(), re.M))
summary = {}
for a in ARCHS:
    check(rcs.get(f"{a} board") == "0", f"{a} lwrctl-board exited {rcs.get(f'{a} board')}")
    check(rcs.get(f"{a} plant") == "0", f"{a} run: the plant exited {rcs.get(f'{a} plant')}")
    try:
        b = json.load(open(f"{out}/{a}/board/ctrl_summary.json"))
        p = json.load(open(f"{out}/{a}/plant/summary.json"))
    except (OSError, ValueError) as e:
        check(False, f"{a}: no summary: {e}")
        continue
    summary[a] = b
    check(b["result"] == "ok" and b["cycles"] == b["cycles_planned"] and b["drives_disabled_at_exit"],
          f"{a} lwrctl-board: {b['result']}, {b['cycles']}/{b['cycles_planned']} cycles, "
          f"drives disabled {b['drives_disabled_at_exit']}")
    check(p["result"]["status"] == "ok", f"{a} plant: {p['result']}")
    check(b.get("bus_file", "").endswith("bus_vm.json"), f"{a}: not run from the bus file: {b.get('bus_file')}")
    check(b["late_frames"] == 0, f"{a}: {b['late_frames']} cycles without the whole feedback in the "
          f"500 ms window: the runs are not comparable row for row")
    print(f"{a}: {b['cycles']} cycles, late frames {b['late_frames']}, skipped periods "
          f"{b['skipped_periods']}, step (us) {b['step_us']}, wake-up lateness (us) {b['wake_late_us']}")
# qemu-user alone (no preload library): the port's first CAN socket option refused.
np = [l for l in open(f"{out}/no_preload.txt").read().splitlines() if "cannot open" in l]
print(f"aarch64 under qemu-user without the preload library: exit {rcs.get('no-preload board')}, "
      f"{np[0] if np else 'no port error printed'}")
# What each program ran on (uname -m: under qemu-user, the emulated CPU's), on the
# guest's kernel (the same one, with its vcan buses).
for a in summary:
    k = summary[a]["kernel"]
    check(k.get("machine") == a, f"{a} run: lwrctl-board says it ran on {k.get('machine')}")
if len(summary) == 2:
    check(summary["x86_64"]["kernel"]["uname_v"] == summary["aarch64"]["kernel"]["uname_v"],
          "the two runs did not see the same kernel")


def rows(path, keep):
    with open(path) as f:
        r = list(csv.DictReader(f))
    return [[row[k] for k in row if keep(k)] for row in r], (list(r[0].keys()) if r else [])


def check_rows(what, path, keep):
    """The two runs' rows compared as text: the same doubles print the same digits."""
    x, cols = rows(f"{out}/x86_64/{path}", keep)
    y, _ = rows(f"{out}/aarch64/{path}", keep)
    kept = [c for c in cols if keep(c)]
    if not check(len(x) == len(y) and len(x) > 0, f"{what}: {len(x)} rows (x86_64) vs {len(y)} (aarch64)"):
        return
    diff = [i for i, (p, q) in enumerate(zip(x, y)) if p != q]
    worst = 0.0
    for i in diff:
        for c, p, q in zip(kept, x[i], y[i]):
            if p != q and c != "t":
                try:
                    worst = max(worst, abs(float(p) - float(q)))
                except ValueError:
                    worst = float("inf")
    first = ""
    if diff:
        i = diff[0]
        cells = [f"{c}: {p} vs {q}" for c, p, q in zip(kept, x[i], y[i]) if p != q]
        first = f"; first in row {i} (t = {x[i][0]}): " + ", ".join(cells[:4])
    check(not diff, f"{what}: {len(diff)} of {len(x)} rows differ, largest difference {worst:.3g}{first}")
    print(f"{what}: {len(x)} rows, {len(x) - len(diff)} identical ({', '.join(kept[:1] + ['...'] + kept[-1:])})")


if len(summary) == 2:
    # The plant's state and the torque it integrated, per cycle (the other columns of
    # timeseries.csv are the plant's own estimates of the task errors, derived from these).
    check_rows("plant trajectory (t, q, qd, tau)", "plant/timeseries.csv",
               lambda k: k == "t" or k[:-1] in ("q", "qd", "tau"))
    check_rows("controller rows (t, q, tau, mode, fresh bits)", "board/ctrl.csv",
               lambda k: k in ("t", "mode", "joints_fresh", "force_fresh") or k[:-1] in ("q", "tau"))

if failures:
    print("FAIL:\n  " + "\n  ".join(failures[:40]))
    sys.exit(1)
print("aarch64 board checks passed")
