#!/usr/bin/env python3
"""Checks of vcan.two_process_case1 (tests/vcan/two-process.sh) on the VM's outputs.

1. The bus record of the lifecycle run (candump -L of vcan0 and vcan2): every node on its
   bus only, NMT pre-operational and start, each SDO request answered, SYNC, RPDOs and
   TPDOs as CAN FD frames with bit rate switch, heartbeats as classic frames.
2. The controller's reaction to the injected frames: the wrong-length TPDO counted as
   malformed, the EMCY recorded with its code, the run still complete (an EMCY alone is
   not a fault: the drive's statusword is, docs/hal.md "Faults on the bus").
3. The shortened Case I of the two processes against the in-process canopen run: the
   same tasks' RMS and max errors within 10 % + an absolute floor (docs/vcan.md).
"""
import json
import re
import sys
from collections import Counter, defaultdict

out = sys.argv[1]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)


# --- exit codes of the four programs
rcs = dict(re.findall(r"^(.*) rc=(\d+)$", open(f"{out}/rc.txt").read(), re.M))
for k in ("life ctrl", "life plant", "case ctrl", "case plant"):
    check(rcs.get(k) == "0", f"{k} exited {rcs.get(k)}")

# --- 1. the bus record
BUS = {n: ("vcan0" if n <= 4 else "vcan2") for n in range(1, 9)}
line_re = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-F]{3})(##?)([0-9A-F]*)$")
frames = []
for line in open(f"{out}/candump.log"):
    m = line_re.match(line.strip())
    check(m is not None, f"candump line does not parse: {line.strip()}")
    if m:
        iface, cob, sep, rest = m.group(2), int(m.group(3), 16), m.group(4), m.group(5)
        fd = sep == "##"
        flags = int(rest[0], 16) if fd else 0
        data = bytes.fromhex(rest[1:] if fd else rest)
        frames.append((iface, cob, fd, flags, data))
count = Counter((f[0], f[1]) for f in frames)
print(f"candump: {len(frames)} frames on vcan0 + vcan2")
nmt = defaultdict(set)
for iface, cob, fd, flags, data in frames:
    if cob == 0 and len(data) == 2:
        nmt[(iface, data[1])].add(data[0])
for n in range(1, 9):
    b = BUS[n]
    other = "vcan2" if b == "vcan0" else "vcan0"
    check({0x80, 0x01} <= nmt[(b, n)], f"node {n}: NMT pre-operational and start on {b}: {nmt[(b, n)]}")
    check(count[(b, 0x600 + n)] >= 5, f"node {n}: SDO requests on {b}: {count[(b, 0x600 + n)]}")
    check(count[(b, 0x580 + n)] == count[(b, 0x600 + n)], f"node {n}: every SDO request answered")
    check(count[(b, 0x180 + n)] >= 50 and count[(b, 0x280 + n)] >= 50, f"node {n}: TPDOs on {b}")
    check(count[(b, 0x700 + n)] >= 1, f"node {n}: heartbeat on {b}")
    if n <= 7:
        check(count[(b, 0x200 + n)] >= 50, f"joint {n}: RPDO1 on {b}")
    for cob in (0x180 + n, 0x280 + n, 0x200 + n, 0x600 + n, 0x700 + n):
        check(count[(other, cob)] == 0, f"node {n}: 0x{cob:03X} seen on {other}")
for b in ("vcan0", "vcan2"):
    check(count[(b, 0x080)] >= 50, f"SYNC on {b}: {count[(b, 0x080)]}")
for iface, cob, fd, flags, data in frames:
    fn = cob & 0x780
    pdo_or_sync = cob == 0x080 or fn in (0x180, 0x200, 0x280)
    injected = cob == 0x181 and len(data) == 2
    if pdo_or_sync and not injected:
        check(fd and (flags & 1) == 1, f"0x{cob:03X} on {iface} not FD with BRS")
    if fn in (0x000, 0x580, 0x600, 0x700) and cob != 0x080:
        check(not fd, f"0x{cob:03X} on {iface} is FD (service frames stay classic)")

# --- 2. the reaction to the injected frames
life = json.load(open(f"{out}/life_ctrl/ctrl_summary.json"))
check(life["result"] == "ok", f"lifecycle controller result: {life['result']}")
check(life["facade_counters"]["malformed"] >= 1, f"malformed TPDO not counted: {life['facade_counters']}")
check(life["emcy"].get("1", {}).get("last_code") == "0x1000", f"EMCY of node 1 not recorded: {life['emcy']}")
check(life["drives_disabled_at_exit"], "lifecycle: drives not disabled at exit")

# --- 3. two processes against the in-process canopen run
ctrl = json.load(open(f"{out}/ctrl/ctrl_summary.json"))
plant = json.load(open(f"{out}/plant/summary.json"))
ref = json.load(open(f"{out}/inproc/summary.json"))
check(ctrl["result"] == "ok" and ctrl["cycles"] == ctrl["cycles_planned"], f"controller: {ctrl['result']}, "
      f"{ctrl['cycles']}/{ctrl['cycles_planned']} cycles")
check(plant["result"]["status"] == "ok", f"plant: {plant['result']}")
print(f"controller: {ctrl['cycles']} cycles, late cycles {ctrl['late_cycles']}, late frames {ctrl['late_frames']}, "
      f"skipped periods {ctrl['skipped_periods']}, wake-up lateness {ctrl['wake_late_us']}, step {ctrl['step_us']}")
# Floors: what one cycle of stale feedback (a late frame: the firmware holds the last
# torque) moves the tasks by, in the units of the summary (m, N, rad).
FLOOR = {"force": 0.05, "position": 2e-5, "orientation": 2e-4}
# Late frames are the one expected difference (the in-process bus is never late): a
# window's RMS and max are compared within 10 % + floor if no late frame fell into it
# (the controller's CSV has the fresh bits of every cycle); with late frames inside,
# within 3x + floor, and the table says how many.
import csv

late_t = [float(r["t"]) for r in csv.DictReader(open(f"{out}/ctrl/ctrl.csv"))
          if r["joints_fresh"] != "127" or r["force_fresh"] != "1"]
windows = {w["name"]: (w["start"], w["end"]) for w in json.load(open(f"{out}/case1_vm.json"))["intervals"]}
windows["all"] = (0.0, float("inf"))
print(f"late frames at t = {late_t[:20]}{' ...' if len(late_t) > 20 else ''}")
print("| task | window | late frames in it | two processes RMS / max | in-process RMS / max |")
print("|---|---|---|---|---|")
for t2, t1 in zip(plant["tasks"], ref["tasks"]):
    for w in ("I", "A", "all"):
        a, b = t2["windows"][w], t1["windows"][w]
        if b["rms"] is None:
            continue
        lo, hi = windows[w]
        late = sum(1 for t in late_t if lo <= t < hi)
        print(f"| {t2['label']} | {w} | {late} | {a['rms']:.6g} / {a['max']:.6g} | {b['rms']:.6g} / {b['max']:.6g} |")
        floor = FLOOR.get(t2["kind"], 0.0)
        for k in ("rms", "max"):
            bound = 0.10 * abs(b[k]) + floor if late == 0 else 3.0 * abs(b[k]) + floor
            check(abs(a[k] - b[k]) <= bound,
                  f"{t2['label']} {w} {k}: {a[k]:.6g} two-process vs {b[k]:.6g} in-process ({late} late frames)")

if failures:
    print("FAIL:\n  " + "\n  ".join(failures[:40]))
    sys.exit(1)
print("two-process checks passed")
