#!/usr/bin/env python3
"""Checks of vcan.two_process_case1 (tests/vcan/two-process.sh) on the VM's outputs.

1. The bus record of the lifecycle run (candump -L of vcan0 and vcan2): every node on its
   bus only, NMT pre-operational and start, each SDO request answered, SYNC, RPDOs and
   TPDOs as CAN FD frames with bit rate switch, heartbeats as classic frames.
2. The controller's reaction to the injected frames: the wrong-length TPDO counted as
   malformed, the EMCY recorded with its code, the run still complete (an EMCY alone is
   not a fault: the drive's statusword is, docs/hal.md "Faults on the bus").
3. The shortened Cases I-III of the two processes against the in-process canopen run:
   without late frames, the plant's trajectory (t, q, qd, tau per cycle) identical; the
   tasks' RMS and max errors within 10 % + an absolute floor, 3x + floor in windows
   with late frames (docs/vcan.md).
"""
import json
import csv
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
CASES = ("case1", "case2", "case3")
for k in ("life ctrl", "life plant") + tuple(f"{c} {p}" for c in CASES for p in ("ctrl", "plant")):
    check(rcs.get(k) == "0", f"{k} exited {rcs.get(k)}")
# SIGINT: the controller disables the drives and exits 9; the plant
# sees the drives leave operation enabled before its end: a bus fault, exit 7.
check(rcs.get("int ctrl") == "9", f"interrupted controller exited {rcs.get('int ctrl')}, not 9")
check(rcs.get("int plant") == "7", f"plant of the interrupted run exited {rcs.get('int plant')}, not 7")
intr = json.load(open(f"{out}/int_ctrl/ctrl_summary.json"))
check(intr["result"] == "interrupted" and intr["drives_disabled_at_exit"],
      f"interrupted run: {intr['result']}, drives disabled {intr['drives_disabled_at_exit']}")
check(0 < intr["cycles"] < intr["cycles_planned"], f"interrupted run: {intr['cycles']} cycles")
# A plant without a controller: the start-up timeout has its own exit code and says so.
alone = open(f"{out}/alone_plant.txt").read()
check(rcs.get("alone plant") == "10", f"plant without a controller exited {rcs.get('alone plant')}, not 10")
check("start-up timeout" in alone and "no controller configured and enabled the drives" in alone,
      f"plant without a controller: unclear message: {alone[-300:]}")

# --- the board program (issue 20): the communication test over vcan with the feedback
# window (every cycle's feedback waited for: all in time, verdict ok), the hold run (the
# firmware's default Case I gains hold the simulated arm at the scenario's q0)
for m in ("comm", "hold"):
    check(rcs.get(f"board {m}") == "0", f"lwrctl-board {m} exited {rcs.get(f'board {m}')}")
    b = json.load(open(f"{out}/board_{m}/ctrl_summary.json"))
    check(b["result"] == "ok" and b["cycles"] == b["cycles_planned"] and b["drives_disabled_at_exit"],
          f"lwrctl-board {m}: {b['result']}, {b['cycles']}/{b['cycles_planned']} cycles, "
          f"drives disabled {b['drives_disabled_at_exit']}")
comm = json.load(open(f"{out}/board_comm/ctrl_summary.json")).get("communication_test", {})
check(comm.get("verdict") == "ok" and comm.get("cycles", 0) > 0, f"communication test over vcan: {comm}")
hold = list(csv.DictReader(open(f"{out}/board_hold/ctrl.csv")))
drift = max(abs(float(r[f"q{j}"]) - float(hold[0][f"q{j}"])) for r in hold for j in range(1, 8)) if hold else 1
check(drift < 0.02, f"lwrctl-board hold: q moved {drift:.4g} rad from where it started")
check(all(r["mode"] == "1" for r in hold), "lwrctl-board hold: a cycle not in mode kTasks")
print(f"lwrctl-board over vcan: communication test {comm.get('share_in_time')} in time, "
      f"verdict {comm.get('verdict')}; hold run: q within {drift:.3g} rad")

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
# The end of the run as docs/vcan.md states it (lwrctl-ctrl step 5): per drive, the
# controlwords of its RPDO1 after the last enable operation (0x000F) are 0x0007, 0x0006,
# 0x0000 (repeats removed); the controller's last frame on each bus is NMT stop to all.
END = [0x0007, 0x0006, 0x0000]
for n in range(1, 8):
    cws = [d[0] | (d[1] << 8) for i, c, fd, fl, d in frames if i == BUS[n] and c == 0x200 + n and len(d) >= 2]
    seq = [cw for k, cw in enumerate(cws) if k == 0 or cws[k - 1] != cw]
    tail = seq[len(seq) - seq[::-1].index(0x000F):] if 0x000F in seq else seq
    check(tail == END, f"joint {n}: end-of-run controlwords {[hex(x) for x in tail]}, not {[hex(x) for x in END]}")
for b in ("vcan0", "vcan2"):
    master = [(c, d) for i, c, fd, fl, d in frames if i == b and (c in (0x000, 0x080) or (c & 0x780) == 0x200)]
    check(bool(master) and master[-1] == (0, bytes([0x02, 0x00])),
          f"{b}: the controller's last frame is not NMT stop to all: {master[-1:] }")
for iface, cob, fd, flags, data in frames:
    fn = cob & 0x780
    pdo_or_sync = cob == 0x080 or fn in (0x180, 0x200, 0x280)
    injected = cob == 0x181 and len(data) == 2
    if pdo_or_sync and not injected:
        check(fd and (flags & 1) == 1, f"0x{cob:03X} on {iface} not FD with BRS")
    if fn in (0x000, 0x580, 0x600, 0x700) and cob != 0x080:
        check(not fd, f"0x{cob:03X} on {iface} is FD (service frames stay classic)")

# --- 2. the reaction to the injected frames (sent while the controller ran: between
# its first NMT command and its NMT stop at the end)
stamp = lambda l: float(l[1:l.index(")")])
log = open(f"{out}/candump.log").read().splitlines()
nmt_t = [stamp(l) for l in log if " 000#" in l and "vcan0" in l]
inj_t = [stamp(l) for l in log if "181##50102" in l or " 081#0010" in l]
check(len(inj_t) == 2 and nmt_t and all(min(nmt_t) < t < max(nmt_t) for t in inj_t),
      f"the injected frames were not sent while the controller ran (at {inj_t}, its NMT frames "
      f"{min(nmt_t, default=0)}..{max(nmt_t, default=0)})")
life = json.load(open(f"{out}/life_ctrl/ctrl_summary.json"))
check(life["result"] == "ok", f"lifecycle controller result: {life['result']}")
check(life["facade_counters"]["malformed"] >= 1, f"malformed TPDO not counted: {life['facade_counters']}")
check(life["emcy"].get("1", {}).get("last_code") == "0x1000", f"EMCY of node 1 not recorded: {life['emcy']}")
check(life["drives_disabled_at_exit"], "lifecycle: drives not disabled at exit")

# --- 3. two processes against the in-process canopen run, each case
# Floors: what one cycle of stale feedback (a late frame: the firmware holds the last
# torque) moves the tasks by, in the units of the summary (m, N, rad).
# Late frames are the one expected difference (the in-process bus is never late): a
# window's RMS and max are compared within 10 % + floor if no late frame fell into it
# (the controller's CSV has the fresh bits of every cycle); with late frames inside,
# within 3x + floor, and the table says how many.
FLOOR = {"force": 0.05, "position": 2e-5, "orientation": 2e-4}
print("| case | task | window | late frames in it | two processes RMS / max | in-process RMS / max |")
print("|---|---|---|---|---|---|")
notes = []
for case in CASES:
    ctrl = json.load(open(f"{out}/{case}/ctrl/ctrl_summary.json"))
    plant = json.load(open(f"{out}/{case}/plant/summary.json"))
    ref = json.load(open(f"{out}/{case}/inproc/summary.json"))
    check(ctrl["result"] == "ok" and ctrl["cycles"] == ctrl["cycles_planned"],
          f"{case} controller: {ctrl['result']}, {ctrl['cycles']}/{ctrl['cycles_planned']} cycles")
    check(plant["result"]["status"] == "ok", f"{case} plant: {plant['result']}")
    notes.append(f"{case}: {ctrl['cycles']} cycles, late cycles {ctrl['late_cycles']}, late frames "
                 f"{ctrl['late_frames']}, skipped periods {ctrl['skipped_periods']}, wake-up lateness (us) "
                 f"{ctrl['wake_late_us']}, step (us) {ctrl['step_us']}")
    late_t = [float(r["t"]) for r in csv.DictReader(open(f"{out}/{case}/ctrl/ctrl.csv"))
              if r["joints_fresh"] != "127" or r["force_fresh"] != "1"]
    # Without late frames the two-process loop is the in-process loop: the plant's state
    # and the torque it integrated, cycle by cycle, are the same numbers (the CSV's
    # residual columns differ: the plant process does not know the controller's r).
    if not late_t:
        cols = lambda row: [v for k, v in row.items() if k == "t" or k[:-1] in ("q", "qd", "tau")]
        a_rows = [cols(r) for r in csv.DictReader(open(f"{out}/{case}/plant/timeseries.csv"))]
        b_rows = [cols(r) for r in csv.DictReader(open(f"{out}/{case}/inproc/timeseries.csv"))]
        same = a_rows == b_rows
        first = next((i for i, (x, y) in enumerate(zip(a_rows, b_rows)) if x != y), None)
        check(same, f"{case}: no late frame, but t, q, qd, tau differ from the in-process run "
              f"({len(a_rows)} vs {len(b_rows)} rows, first difference in row {first})")
        notes.append(f"{case}: t, q, qd, tau identical to the in-process run in all {len(a_rows)} rows: {same}")
    windows = {w["name"]: (w["start"], w["end"]) for w in json.load(open(f"{out}/{case}_vm.json"))["intervals"]}
    windows["all"] = (0.0, float("inf"))
    for t2, t1 in zip(plant["tasks"], ref["tasks"]):
        for w in ("I", "A", "all"):
            a, b = t2["windows"][w], t1["windows"][w]
            if b["rms"] is None:
                continue
            if a["rms"] is None:
                # The two-process run has no sample in a window the in-process one has
                # (it ended early): a failure to report, not a TypeError to crash on.
                check(False, f"{case} {t2['label']} {w}: no data in the two-process run "
                      f"(plant: {plant['result']})")
                continue
            lo, hi = windows[w]
            late = sum(1 for t in late_t if lo <= t < hi)
            print(f"| {case} | {t2['label']} | {w} | {late} | {a['rms']:.6g} / {a['max']:.6g} | "
                  f"{b['rms']:.6g} / {b['max']:.6g} |")
            floor = FLOOR.get(t2["kind"], 0.0)
            for k in ("rms", "max"):
                bound = 0.10 * abs(b[k]) + floor if late == 0 else 3.0 * abs(b[k]) + floor
                check(abs(a[k] - b[k]) <= bound, f"{case} {t2['label']} {w} {k}: {a[k]:.6g} two-process vs "
                      f"{b[k]:.6g} in-process ({late} late frames)")
print("\n".join(notes))

if failures:
    print("FAIL:\n  " + "\n  ".join(failures[:40]))
    sys.exit(1)
print("two-process checks passed")
