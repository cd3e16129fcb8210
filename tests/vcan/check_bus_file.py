#!/usr/bin/env python3
"""Checks of vcan.bus_file_moves_drive (tests/vcan/bus-file.sh) on the VM's outputs.

Two runs of the shortened Case I, lwrctl-ctrl against `lwrctl-sim plant` over can0 + can1:
"committed" with the committed bus file (both programs' default), "moved" with a copy in
which joint 4 has node-ID 12 (not 4), 65536 encoder counts per revolution (not 16384) and
bus 1 (not 0). Checked:
1. both runs complete (exit 0, every cycle, drives disabled, the plant ok), no late frame;
2. the bus (the plant's bus.log, counted; candump -L, where frames were and were not):
   joint 4's COB-IDs (NMT commands to it, SDO request / response,
   heartbeat, RPDO1, TPDO1, TPDO2) with its node-ID of that run on its bus of that run,
   none on the other bus, and none with the other run's node-ID anywhere; the other nodes
   where the committed file puts them in both runs;
3. the encoder counts: joint 4's first position in TPDO1 (0x6064 after the statusword,
   the arm at q0) is q0 x counts x gear / 2 pi of that run's file, and the controller's
   q4 lies on that run's encoder grid;
4. the controller's rows (ctrl.csv: q, tau per cycle) of the two runs, and the plant's task
   errors within vcan.two_process's tolerance (10 % + its floors, no late frames): the
   runs differ only by joint 4's finer encoder quantization (printed: the largest
   differences of q and tau).
"""
import csv
import json
import math
import re
import sys
from collections import Counter, defaultdict

out = sys.argv[1]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


RUNS = ("committed", "moved")
rcs = dict(re.findall(r"^(.*) rc=(\d+)$", open(f"{out}/rc.txt").read(), re.M))
ctrl, plant = {}, {}
for r in RUNS:
    check(rcs.get(f"{r} ctrl") == "0", f"{r}: lwrctl-ctrl exited {rcs.get(f'{r} ctrl')}")
    check(rcs.get(f"{r} plant") == "0", f"{r}: the plant exited {rcs.get(f'{r} plant')}")
    try:
        ctrl[r] = json.load(open(f"{out}/{r}/ctrl/ctrl_summary.json"))
        plant[r] = json.load(open(f"{out}/{r}/plant/summary.json"))
    except (OSError, ValueError) as e:
        check(False, f"{r}: no summary: {e}")
        continue
    c = ctrl[r]
    check(c["result"] == "ok" and c["cycles"] == c["cycles_planned"] and c["drives_disabled_at_exit"],
          f"{r} lwrctl-ctrl: {c['result']}, {c['cycles']}/{c['cycles_planned']} cycles, "
          f"drives disabled {c['drives_disabled_at_exit']}")
    check(plant[r]["result"]["status"] == "ok", f"{r} plant: {plant[r]['result']}")
    check(c["late_frames"] == 0, f"{r}: {c['late_frames']} cycles without the whole feedback")
    check(c.get("can") == ["can0", "can1"], f"{r}: lwrctl-ctrl ran on {c.get('can')}, not the file's can0, can1")
    check(c.get("bus_file", "").endswith("bus_moved.json" if r == "moved" else "config/bus_two_fd.json"),
          f"{r}: lwrctl-ctrl read the bus file {c.get('bus_file')}")
    print(f"{r}: {c['cycles']} cycles, late frames {c['late_frames']}, bus file {c.get('bus_file')}")

# --- 2. the bus. The plant's bus.log (every frame its sockets on can0 and can1 received
# from the controller and sent for its nodes: nothing is lost there) is counted; candump
# (another process on the buses, which can drop frames when it falls behind the two
# SCHED_FIFO programs on the one vCPU) is the outside witness of where frames were and
# were not.
line_re = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-F]{3})(##?)([0-9A-F]*)$")


def frames_of(path):
    fr = []
    try:
        lines = open(path).read().splitlines()
    except OSError as e:
        check(False, f"no bus record: {e}")
        lines = []
    for line in lines:
        m = line_re.match(line.strip())
        if not check(m is not None, f"{path}: line does not parse: {line.strip()}"):
            continue
        iface, cob, fd, rest = m.group(2), int(m.group(3), 16), m.group(4) == "##", m.group(5)
        fr.append((iface, cob, bytes.fromhex(rest[1:] if fd else rest)))
    return fr


COMMITTED = {n: ("can0" if n <= 4 else "can1") for n in range(1, 9)}
WHERE = {"committed": dict(COMMITTED), "moved": dict(COMMITTED)}
WHERE["moved"].pop(4)
WHERE["moved"][12] = "can1"
NODE_COBS = (0x180, 0x280, 0x200, 0x580, 0x600, 0x700)
frames = {}
for r in RUNS:
    fr = frames_of(f"{out}/{r}/plant/bus.log")
    frames[r] = fr
    count = Counter((i, c) for i, c, d in fr)
    nmt = defaultdict(set)
    for i, c, d in fr:
        if c == 0 and len(d) == 2:
            nmt[(i, d[1])].add(d[0])
    dump = Counter((i, c) for i, c, d in frames_of(f"{out}/{r}.candump.log"))
    print(f"{r}: plant bus.log {len(fr)} frames, candump {sum(dump.values())} frames on can0 + can1")
    for n, bus in WHERE[r].items():
        other = "can1" if bus == "can0" else "can0"
        check({0x80, 0x01} <= nmt[(bus, n)], f"{r}: node {n}: NMT pre-operational and start on {bus}: {nmt[(bus, n)]}")
        check(not nmt[(other, n)], f"{r}: node {n}: NMT commands on {other}: {nmt[(other, n)]}")
        check(count[(bus, 0x600 + n)] >= 5, f"{r}: node {n}: {count[(bus, 0x600 + n)]} SDO requests on {bus}")
        check(count[(bus, 0x580 + n)] == count[(bus, 0x600 + n)], f"{r}: node {n}: every SDO request answered")
        check(count[(bus, 0x180 + n)] >= 2500 and count[(bus, 0x280 + n)] >= 2500,
              f"{r}: node {n}: TPDOs on {bus}: {count[(bus, 0x180 + n)]}, {count[(bus, 0x280 + n)]}")
        check(count[(bus, 0x700 + n)] >= 1, f"{r}: node {n}: no heartbeat on {bus}")
        if n != 8:
            check(count[(bus, 0x200 + n)] >= 2500, f"{r}: node {n}: RPDO1 on {bus}: {count[(bus, 0x200 + n)]}")
        check(dump[(bus, 0x180 + n)] >= 100 and dump[(bus, 0x700 + n)] >= 1,
              f"{r}: node {n}: candump saw {dump[(bus, 0x180 + n)]} TPDO1, {dump[(bus, 0x700 + n)]} heartbeats on {bus}")
        for cob in (c + n for c in NODE_COBS):
            check(count[(other, cob)] == 0 and dump[(other, cob)] == 0,
                  f"{r}: node {n}: 0x{cob:03X} on {other} ({count[(other, cob)]} frames, candump {dump[(other, cob)]})")
    gone = 12 if r == "committed" else 4
    for cob in (c + gone for c in NODE_COBS):
        seen = sum(count[(b, cob)] + dump[(b, cob)] for b in ("can0", "can1"))
        check(seen == 0, f"{r}: {seen} frames 0x{cob:03X} of node {gone}, not in this run's file")
    check(not nmt[("can0", gone)] and not nmt[("can1", gone)], f"{r}: NMT commands to node {gone}")
    j4 = 4 if r == "committed" else 12
    b4 = WHERE[r][j4]
    print(f"{r}: joint 4 (node {j4}) on {b4}: TPDO1 {count[(b4, 0x180 + j4)]}, RPDO1 "
          f"{count[(b4, 0x200 + j4)]}, SDO {count[(b4, 0x600 + j4)]}, heartbeats {count[(b4, 0x700 + j4)]} "
          f"(candump {dump[(b4, 0x180 + j4)]}, {dump[(b4, 0x200 + j4)]}, {dump[(b4, 0x600 + j4)]}, "
          f"{dump[(b4, 0x700 + j4)]}); 0x{0x180 + j4:03X} on the other bus 0, node {gone} nowhere")


# --- 3. the encoder counts: joint 4's 0x6064 in its first TPDO1 (bytes 2-5 after the
# statusword; the plant is frozen at q0 until the controller's first cycle) against
# q0 x counts x gear / 2 pi of the run's file.
def positions(run, node, bus):
    return [int.from_bytes(d[2:6], "little", signed=True) for i, c, d in frames[run]
            if i == bus and c == 0x180 + node and len(d) >= 6]


q0 = json.load(open(f"{out}/case1_vm.json"))["q0"][3]
q0 = eval(str(q0), {"__builtins__": {}}, {"pi": math.pi})  # the scenario's "-pi/2"
GEAR = 160
for r, node, bus, counts in (("committed", 4, "can0", 16384), ("moved", 12, "can1", 65536)):
    p = positions(r, node, bus)
    expect = round(q0 * counts * GEAR / (2 * math.pi))
    if check(len(p) > 0, f"{r}: no TPDO1 of joint 4"):
        check(p[0] == expect and expect != 0, f"{r}: joint 4's first position {p[0]} counts, expected {expect} "
              f"(q0 {q0:.6g} rad at {counts} counts per motor revolution)")
        print(f"{r}: joint 4's first TPDO1 position {p[0]} counts = q0 x {counts} x {GEAR} / 2 pi ({expect})")

# --- 4. the controller's rows and the plant's task errors
if len(ctrl) == 2 and len(plant) == 2:
    ra = list(csv.DictReader(open(f"{out}/committed/ctrl/ctrl.csv")))
    rb = list(csv.DictReader(open(f"{out}/moved/ctrl/ctrl.csv")))
    check(len(ra) == len(rb) and len(ra) > 0, f"ctrl.csv: {len(ra)} vs {len(rb)} rows")
    dq = [0.0] * 7
    dt = [0.0] * 7
    same_t = True
    for a, b in zip(ra, rb):
        same_t = same_t and a["t"] == b["t"]
        for j in range(7):
            dq[j] = max(dq[j], abs(float(a[f"q{j + 1}"]) - float(b[f"q{j + 1}"])))
            dt[j] = max(dt[j], abs(float(a[f"tau{j + 1}"]) - float(b[f"tau{j + 1}"])))
    check(same_t, "ctrl.csv: the two runs' cycle times differ")
    # The controller's q4 is what the TPDOs carried, divided by the file's counts per rad:
    # a whole number of 16384-count steps in the committed run; in the moved run a whole
    # number of 65536-count steps and mostly not of 16384-count steps (the finer encoder
    # reached the controller).
    step = {c: 2 * math.pi / (c * GEAR) for c in (16384, 65536)}
    off = lambda q, c: abs(q / step[c] - round(q / step[c]))
    qa = [float(x["q4"]) for x in ra]
    qb = [float(x["q4"]) for x in rb]
    check(max((off(q, 16384) for q in qa), default=1) < 1e-6, "committed run: q4 not on the 16384-count grid")
    check(max((off(q, 65536) for q in qb), default=1) < 1e-6, "moved run: q4 not on the 65536-count grid")
    fine = sum(1 for q in qb if off(q, 16384) > 1e-3) / max(1, len(qb))
    check(fine > 0.3, f"moved run: only {100 * fine:.1f} % of q4 values off the 16384-count grid")
    print(f"controller q4: committed on the 16384-count grid, moved on the 65536-count grid "
          f"({100 * fine:.1f} % of its cycles between 16384-count steps)")
    identical = all(x == 0 for x in dq + dt)
    print(f"controller rows: {len(ra)} cycles; identical: {identical}; max |dq| per joint (rad) "
          f"{['%.3g' % x for x in dq]}; max |dtau| per joint (N m) {['%.3g' % x for x in dt]}")
    FLOOR = {"force": 0.05, "position": 2e-5, "orientation": 2e-4}
    print("| task | window | committed RMS / max | moved RMS / max |")
    print("|---|---|---|---|")
    for ta, tb in zip(plant["committed"]["tasks"], plant["moved"]["tasks"]):
        for w in ("I", "A", "all"):
            a, b = ta["windows"][w], tb["windows"][w]
            if a["rms"] is None:
                continue
            print(f"| {ta['label']} | {w} | {a['rms']:.6g} / {a['max']:.6g} | {b['rms']:.6g} / {b['max']:.6g} |")
            for k in ("rms", "max"):
                bound = 0.10 * abs(a[k]) + FLOOR.get(ta["kind"], 0.0)
                check(abs(a[k] - b[k]) <= bound, f"{ta['label']} {w} {k}: {b[k]:.6g} moved vs {a[k]:.6g} committed")

if failures:
    print("FAIL:\n  " + "\n  ".join(failures[:40]))
    sys.exit(1)
print("bus file checks passed")
