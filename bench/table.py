#!/usr/bin/env python3
"""The one table of scripts/bench (issue 11): host time and instructions per call of the
model cycle set and of step() per case, lwrctl against the KDL-based reference, the ratios,
the Cortex-M7 instruction counts and footprint, heap allocations per cycle.
    table.py DIR
DIR holds what scripts/bench wrote: model.json, step.json (Google Benchmark JSON),
model_callgrind.txt, step_callgrind.txt (bench/*/callgrind.sh), heap.txt
(lwrctl_heap_per_cycle), m7/case{1,2,3}.json (tests/boards/run-cortex-m7.sh).
"""
import json
import os
import re
import sys


def gbench(path):
    """name -> CPU ns per call (median aggregate if there is one), 'cycle' counter if any."""
    out = {}
    if not os.path.exists(path):
        return out
    for b in json.load(open(path)).get("benchmarks", []):
        name = b.get("run_name", b["name"])
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        unit = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b.get("time_unit", "ns")]
        ns = b["cpu_time"] * unit
        if "cycle" in b:
            ns = b["cycle"] * 1e9  # seconds per control cycle (bench/step's counter)
        if b.get("run_type") == "aggregate" or name not in out:
            out[name] = ns
    return out


def callgrind_table(path, pattern):
    rows = {}
    if not os.path.exists(path):
        return rows
    for line in open(path):
        m = re.match(pattern, line)
        if m:
            rows[m.group(1) if m.lastindex > 1 else "x", ] = m.groups()
    return rows


def main():
    d = sys.argv[1]
    model = gbench(os.path.join(d, "model.json"))
    step = gbench(os.path.join(d, "step.json"))
    cg_model, cg_step, heap = {}, {}, {}
    p = os.path.join(d, "model_callgrind.txt")
    if os.path.exists(p):
        for line in open(p):
            w = line.split()
            if len(w) >= 6 and w[0] in ("lwrctl_model_cycle_set", "lwrctl_kdl_cycle_set"):
                cg_model[w[0]] = float(w[3])
    p = os.path.join(d, "step_callgrind.txt")
    if os.path.exists(p):
        for line in open(p):
            w = line.split()
            if len(w) == 5 and w[1] in ("firmware", "reference"):
                cg_step[(w[0], w[1])] = float(w[2])
    p = os.path.join(d, "heap.txt")
    if os.path.exists(p):
        for line in open(p):
            w = line.split()
            if len(w) == 4 and w[1] in ("firmware", "reference"):
                heap[(w[0], w[1])] = (float(w[2]), int(w[3]))
    m7 = {}
    for c, name in ((1, "CaseI"), (2, "CaseII"), (3, "CaseIII")):
        p = os.path.join(d, "m7", f"case{c}.json")
        if os.path.exists(p):
            m7[name] = json.load(open(p))

    def f(v, fmt):
        return "-" if v is None else fmt.format(v)

    hdr = ("", "lwrctl time", "ref time", "ratio", "lwrctl Ir", "ref Ir", "ratio",
           "M7 insns mean/min/max", "M7 text/data/bss [B]", "heap/cycle lwrctl (ref)")
    rows = []
    gm, km = model.get("gen/cycle_set"), model.get("kdl/cycle_set")
    cgm, cgk = cg_model.get("lwrctl_model_cycle_set"), cg_model.get("lwrctl_kdl_cycle_set")
    rows.append(("model cycle set", f(gm and gm / 1e3, "{:.2f} us"), f(km and km / 1e3, "{:.2f} us"),
                 f(gm and km and km / gm, "{:.1f}x"), f(cgm, "{:.0f}"), f(cgk, "{:.0f}"),
                 f(cgm and cgk and cgk / cgm, "{:.1f}x"), "-", "-", "-"))
    for name in ("CaseI", "CaseII", "CaseIII"):
        ft, rt = step.get(f"firmware/{name}"), step.get(f"reference/{name}")
        fi, ri = cg_step.get((name, "firmware")), cg_step.get((name, "reference"))
        t = m7.get(name, {})
        ins = (f"{t['insns_mean']:.0f}/{t['insns_min']:.0f}/{t['insns_max']:.0f}" if "insns_mean" in t else "-")
        fp = t.get("footprint")
        fps = f"{fp['text']}/{fp['data']}/{fp['bss']}" if fp else "-"
        hf, hr = heap.get((name, "firmware")), heap.get((name, "reference"))
        hs = "-" if hf is None else f"{hf[0]:.0f} (max {hf[1]})" + ("" if hr is None else f" ({hr[0]:.0f})")
        rows.append((f"step() {name}", f(ft and ft / 1e3, "{:.2f} us"), f(rt and rt / 1e3, "{:.2f} us"),
                     f(ft and rt and rt / ft, "{:.1f}x"), f(fi, "{:.0f}"), f(ri, "{:.0f}"),
                     f(fi and ri and ri / fi, "{:.1f}x"), ins, fps, hs))
    widths = [max(len(str(r[i])) for r in rows + [hdr]) for i in range(len(hdr))]
    line = lambda r: "| " + " | ".join(str(v).ljust(w) for v, w in zip(r, widths)) + " |"
    print(line(hdr))
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print(line(r))
    print("(host: CPU time per call, median of the repetitions; Ir = callgrind instructions per call, mean;"
          " M7: qemu-system-arm -M mps2-an500 -icount shift=0, SysTick, 1000 recorded cycles;"
          " text excludes the recorded inputs; heap: allocations per step(), mean (max) over 1000 cycles)")
    bad = [k for k, v in heap.items() if k[1] == "firmware" and (v[0] != 0 or v[1] != 0)]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
