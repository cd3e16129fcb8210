#!/usr/bin/env python3
"""Cost per cycle of the Cortex-M7 collision run (issues 19 and 23, docs/boards.md).

The collision image (lwrctl_board_an500_collision.elf: Case III with the collision pipeline
on) prints per cycle the "c" line of replay.hpp (SysTick ticks around step()) and an "x"
line (contact class, fitted, link, reacting). This script
  - turns the ticks into instructions (the image's "calibrate" line, as compare_runs.py),
  - reruns the image as count_div_sqrt.py does (-singlestep, exec log filtered to every
    vdiv.f64 / vsqrt.f64) with the address of lwrctl_cycle_mark() (called after
    configure()/start() and after every cycle) in the filter too, so the log splits into
    cycles: divisions and square roots per cycle,
  - applies docs/boards.md's model per cycle: (CPI x instructions + 29 x (div + sqrt))
    cycles at 600 MHz, as a share of the 1 ms period,
  - reports mean and max for free cycles (class none) and event cycles (contact or
    collision: the isolation fit runs its stations), and fails if any cycle's share
    exceeds --budget (default 0.30).
    collision_cost.py --board OUT.txt --elf ELF [--json J] [--budget 0.30] [--cpi 2]
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

MHZ = 600.0
DIV_EXTRA = 29  # cycles beyond the instruction's own, per vdiv.f64 / vsqrt.f64
PERIOD_CYCLES = MHZ * 1e3  # 1 ms at 600 MHz


def parse_board(path):
    ticks, cls, meta = {}, {}, {}
    for line in open(path, errors="replace"):
        w = line.split()
        if not w:
            continue
        if w[0] == "c" and len(w) == 19:
            ticks[int(w[1])] = int(w[2])
        elif w[0] == "x" and len(w) == 6:
            cls[int(w[1])] = {"class": int(w[2]), "fitted": int(w[3]), "link": int(w[4]),
                              "reacting": int(w[5])}
        elif w[0] == "calibrate":
            meta["ipt"] = int(w[2]) / int(w[4])
        elif w[0] == "end":
            meta["end"] = w[1]
    return ticks, cls, meta


def div_sqrt_per_cycle(elf, cycles):
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", elf], check=True,
                         capture_output=True, text=True).stdout
    ops, mark, fn = set(), None, "?"
    for line in dis.splitlines():
        m = re.match(r"^([0-9a-f]+) <(.*)>:$", line)
        if m:
            fn = m.group(2)
            if fn == "lwrctl_cycle_mark":
                mark = int(m.group(1), 16)
            continue
        m = re.match(r"^\s+([0-9a-f]+):\s+(vdiv\.f64|vsqrt\.f64)\b", line)
        if m:
            ops.add(int(m.group(1), 16))
    if mark is None:
        raise SystemExit("collision_cost: no lwrctl_cycle_mark in " + elf)
    with tempfile.TemporaryDirectory() as tmp:
        log, out = os.path.join(tmp, "exec.log"), os.path.join(tmp, "out.txt")
        ranges = ",".join(f"0x{a:x}+2" for a in sorted(ops | {mark}))
        subprocess.run(["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor", "none",
                        "-serial", "null", "-chardev", f"file,id=sh,path={out}",
                        "-semihosting-config", "enable=on,target=native,chardev=sh", "-singlestep",
                        "-d", "exec,nochain", "-dfilter", ranges, "-D", log, "-kernel", elf],
                       check=True, timeout=1200)
        if "end ok" not in open(out).read():
            raise SystemExit("collision_cost: the counting run did not end ok")
        # Segment -1: configure() and start(); segment k: cycle k (mark after its line).
        per, seg = [], -1
        count = 0
        for line in open(log):
            m = re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if pc == mark:
                if seg >= 0:
                    per.append(count)
                seg += 1
                count = 0
            elif pc in ops:
                count += 1
    if len(per) != cycles:
        raise SystemExit(f"collision_cost: {len(per)} marked cycles, expected {cycles}")
    return per


def summary(rows, key):
    v = [r[key] for r in rows]
    return {"mean": sum(v) / len(v), "max": max(v)} if v else {"mean": 0.0, "max": 0.0}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--board", required=True)
    ap.add_argument("--elf", required=True)
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--budget", type=float, default=0.30)
    ap.add_argument("--cpi", type=float, default=2.0)
    ap.add_argument("--json")
    a = ap.parse_args()

    ticks, cls, meta = parse_board(a.board)
    errors = []
    if meta.get("end") != "ok":
        errors.append("the board run did not end with 'end ok'")
    if "ipt" not in meta or len(ticks) != a.cycles or len(cls) != a.cycles:
        raise SystemExit(f"collision_cost: {len(ticks)} cycle lines, {len(cls)} x lines, "
                         f"expected {a.cycles} of each and a calibrate line")
    ds = div_sqrt_per_cycle(a.elf, a.cycles)
    rows = []
    for k in range(a.cycles):
        ins = ticks[k] * meta["ipt"]
        cyc = a.cpi * ins + DIV_EXTRA * ds[k]
        rows.append({"k": k, "insns": ins, "div_sqrt": ds[k], "cycles": cyc,
                     "share": cyc / PERIOD_CYCLES, "share_cpi1": (ins + DIV_EXTRA * ds[k]) / PERIOD_CYCLES,
                     "event": cls[k]["class"] != 0, **cls[k]})
    free = [r for r in rows if not r["event"] and not r["reacting"]]
    hold = [r for r in rows if not r["event"] and r["reacting"]]
    event = [r for r in rows if r["event"]]
    res = {"cycles": a.cycles, "cpi": a.cpi, "budget": a.budget,
           "free_cycles": len(free), "hold_cycles": len(hold), "event_cycles": len(event),
           "fitted_cycles": sum(r["fitted"] for r in rows),
           "reacting_cycles": sum(r["reacting"] for r in rows)}
    for name, part in (("free", free), ("hold", hold), ("event", event), ("all", rows)):
        for key in ("insns", "div_sqrt", "share", "share_cpi1"):
            res[f"{name}_{key}"] = summary(part, key)
    worst = max(rows, key=lambda r: r["share"])
    res["worst"] = {k: worst[k] for k in ("k", "insns", "div_sqrt", "share", "class", "fitted")}
    print(f"collision run: {len(free)} free cycles, {len(hold)} after an event (reflex or hold, "
          f"no class), {len(event)} event cycles (the fit runs), "
          f"{res['fitted_cycles']} with a completed fit, {res['reacting_cycles']} reacting")
    print(f"{'cycles':8s} {'insns mean':>11s} {'max':>7s} {'div+sqrt mean':>14s} {'max':>5s} "
          f"{'share mean':>11s} {'max':>7s} {'CPI 1 max':>10s}")
    for name in ("free", "hold", "event", "all"):
        i, d, s, s1 = (res[f"{name}_{k}"] for k in ("insns", "div_sqrt", "share", "share_cpi1"))
        print(f"{name:8s} {i['mean']:11.0f} {i['max']:7.0f} {d['mean']:14.1f} {d['max']:5.0f} "
              f"{100 * s['mean']:10.1f}% {100 * s['max']:6.1f}% {100 * s1['max']:9.1f}%")
    print(f"worst cycle {worst['k']} (class {worst['class']}): {worst['insns']:.0f} instructions, "
          f"{worst['div_sqrt']} div+sqrt, {100 * worst['share']:.1f} % of 1 ms at 600 MHz, CPI {a.cpi:g}")
    if not event:
        errors.append("no event cycle in the collision run: the test would assert nothing")
    if worst["share"] > a.budget:
        errors.append(f"cycle {worst['k']} takes {100 * worst['share']:.1f} % of 1 ms, "
                      f"above {100 * a.budget:.0f} %")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    for e in errors:
        print("collision_cost: " + e, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
