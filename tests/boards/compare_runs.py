#!/usr/bin/env python3
"""Compares a board's fixed-input run with the host's (issue 11, docs/boards.md).

Both outputs come from lwrctl/boards/replay.hpp: one line per cycle
    c <k> <ticks> <tau_1..7> <r_1..7> <mode> <status bits>
with the doubles as IEEE-754 bit patterns. Checks: the same cycles, the same mode and
status flags in every cycle, and per cycle
    max_j |tau_board - tau_host| / max(1, max_j |tau_host|) <= tol   (the same for r).
With a "calibrate" line (Cortex-M7 image) the SysTick ticks around step() are turned into
instructions (under -icount shift=0 one instruction is one virtual nanosecond).
Writes a JSON summary (--json) for scripts/bench and docs/performance.md.
"""
import argparse
import json
import struct
import subprocess
import sys


def dbl(h):
    return struct.unpack(">d", bytes.fromhex(h))[0]


def parse(path):
    runs, cur, meta = {}, None, {}
    with open(path, errors="replace") as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            if w[0] == "case" and len(w) >= 4:
                cur = w[1]
                runs[cur] = []
            elif w[0] == "c" and cur is not None and len(w) == 19:
                runs[cur].append({
                    "k": int(w[1]), "ticks": int(w[2]),
                    "tau": [dbl(x) for x in w[3:10]], "r": [dbl(x) for x in w[10:17]],
                    "mode": int(w[17]), "status": w[18]})
            elif w[0] == "calibrate":
                meta["cal_insns"], meta["cal_ticks"] = int(w[2]), int(w[4])
            elif w[0] == "stack" and w[1] == "used":
                meta["stack_used"], meta["stack_size"] = int(w[2]), int(w[4])
            elif w[0] == "end":
                meta["end"] = w[1]
            elif w[0] == "fault:":
                meta["fault"] = line.strip()
    return runs, meta


def rel(a, b):
    return max(abs(x - y) for x, y in zip(a, b)) / max(1.0, max(abs(y) for y in b))


def footprint(elf, size_tool):
    out = subprocess.run([size_tool, "-A", elf], check=True, capture_output=True, text=True).stdout
    sec = {}
    for line in out.splitlines():
        w = line.split()
        if len(w) >= 3 and w[0].startswith("."):
            sec[w[0]] = int(w[1])
    text = sum(sec.get(s, 0) for s in (".isr_vector", ".text", ".ARM.extab", ".ARM.exidx", ".init_array"))
    return {"text": text, "data": sec.get(".data", 0), "bss": sec.get(".bss", 0),
            "stack_reserved": sec.get(".stack", 0), "recorded_inputs": sec.get(".recorded", 0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", required=True)
    ap.add_argument("--board", required=True)
    ap.add_argument("--case", required=True, help="I, II or III")
    ap.add_argument("--tol", type=float, default=1e-12)
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--elf")
    ap.add_argument("--size-tool", default="arm-none-eabi-size")
    ap.add_argument("--json")
    a = ap.parse_args()

    host, _ = parse(a.host)
    board, meta = parse(a.board)
    errors = []
    if "fault" in meta:
        errors.append(meta["fault"])
    if meta.get("end") != "ok":
        errors.append("the board run did not end with 'end ok'")
    h, b = host.get(a.case, []), board.get(a.case, [])
    if len(h) != a.cycles or len(b) != a.cycles:
        errors.append(f"cycles: host {len(h)}, board {len(b)}, expected {a.cycles}")
    worst_tau = worst_r = 0.0
    identical = total = 0
    for x, y in zip(b, h):
        if x["k"] != y["k"] or x["mode"] != y["mode"] or x["status"] != y["status"]:
            errors.append(f"cycle {y['k']}: mode/status board {x['mode']}/{x['status']}, "
                          f"host {y['mode']}/{y['status']}")
            break
        worst_tau = max(worst_tau, rel(x["tau"], y["tau"]))
        worst_r = max(worst_r, rel(x["r"], y["r"]))
        for u, v in zip(x["tau"] + x["r"], y["tau"] + y["r"]):
            total += 1
            identical += u == v
    if worst_tau > a.tol or worst_r > a.tol:
        errors.append(f"difference above {a.tol:g}: tau {worst_tau:.3g}, r {worst_r:.3g}")

    res = {"case": a.case, "cycles": len(b), "tol": a.tol, "max_rel_diff_tau": worst_tau,
           "max_rel_diff_r": worst_r, "bit_identical": identical, "values": total}
    print(f"case {a.case}: {len(b)} cycles, max relative difference tau {worst_tau:.3g}, "
          f"r {worst_r:.3g} (tolerance {a.tol:g}); {identical} of {total} values bit-identical")
    if "cal_ticks" in meta and meta["cal_ticks"] > 0 and b:
        ipt = meta["cal_insns"] / meta["cal_ticks"]
        ins = [x["ticks"] * ipt for x in b]
        res.update({"insns_per_tick": ipt, "insns_mean": sum(ins) / len(ins),
                    "insns_min": min(ins), "insns_max": max(ins)})
        print(f"case {a.case}: instructions per step() mean {res['insns_mean']:.0f} min "
              f"{res['insns_min']:.0f} max {res['insns_max']:.0f} (SysTick, {ipt:g} instructions "
              f"per tick from the calibration loop)")
        if min(ins) <= 0:
            errors.append("a step() took zero ticks: the counter does not run")
    if "stack_used" in meta:
        res.update({"stack_used": meta["stack_used"], "stack_size": meta["stack_size"]})
        print(f"case {a.case}: stack high-water {meta['stack_used']} of {meta['stack_size']} bytes")
        if meta["stack_used"] >= meta["stack_size"]:
            errors.append("stack exhausted (no painted word left)")
    if a.elf:
        res["footprint"] = footprint(a.elf, a.size_tool)
        fp = res["footprint"]
        print(f"case {a.case}: text {fp['text']} data {fp['data']} bss {fp['bss']} bytes "
              f"(+ {fp['recorded_inputs']} bytes of recorded inputs, {fp['stack_reserved']} stack)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    for e in errors:
        print("compare_runs: " + e, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
