#!/usr/bin/env python3
"""Static stack figure of step() on the Cortex-M7 image (issue 11).

Reads the GCC call graphs with stack sizes (-fcallgraph-info=su: one .ci file per object,
VCG text) of the board build and gives, per case, the worst-case stack depth of
Controller<Case>::step() along its call tree (sum of the frames on the deepest path),
with the path. A call to a function without a known frame (library code, e.g. memcpy) or
through a pointer is listed, as is recursion: then the figure is a lower bound.
    stack_usage.py CROSS_BUILD_DIR
"""
import os
import re
import sys

node_re = re.compile(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
edge_re = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
size_re = re.compile(r"(\d+) bytes \((static|dynamic|dynamic,bounded)\)")


def key(title):
    # Titles are "file:mangled" for functions defined in that object, "mangled" for calls out.
    return title.split(":")[-1]


def load(root):
    size, label, edges, steps = {}, {}, {}, {}
    for d, _, files in os.walk(root):
        for fn in files:
            if not fn.endswith(".ci"):
                continue
            text = open(os.path.join(d, fn), errors="replace").read()
            case = {"controller_case_i.cpp.ci": "CaseI", "controller_case_ii.cpp.ci": "CaseII",
                    "controller_case_iii.cpp.ci": "CaseIII"}.get(fn)
            for t, lab in node_re.findall(text):
                t = key(t)
                m = size_re.search(lab)
                name = lab.split("\\n")[0]
                if m:
                    size[t] = int(m.group(1))
                    label[t] = name
                    if case and re.search(r"Controller<Stack>::step\(", name):
                        steps[case] = t
                else:
                    label.setdefault(t, name)
            for a, b in edge_re.findall(text):
                edges.setdefault(key(a), set()).add(key(b))
    return size, label, edges, steps


def worst(fn, size, edges, memo, stack, unknown):
    if fn in memo:
        return memo[fn]
    if fn in stack:
        unknown.add("recursion: " + fn)
        return (0, [])
    if fn not in size:
        unknown.add(fn)
        return (0, [])
    stack.add(fn)
    best = (0, [])
    for t in edges.get(fn, ()):
        if t.startswith("__indirect_call"):
            unknown.add("indirect call in " + fn)
            continue
        r = worst(t, size, edges, memo, stack, unknown)
        if r[0] > best[0]:
            best = r
    stack.discard(fn)
    memo[fn] = (size[fn] + best[0], [fn] + best[1])
    return memo[fn]


def main():
    root = sys.argv[1]
    size, label, edges, steps = load(root)
    if not size:
        print("stack_usage: no .ci files under " + root, file=sys.stderr)
        return 1
    status = 0
    for case in ("CaseI", "CaseII", "CaseIII"):
        if case not in steps:
            print(f"stack_usage: no Controller<{case}>::step in the call graphs")
            status = 1
            continue
        memo, unknown = {}, set()
        depth, path = worst(steps[case], size, edges, memo, set(), unknown)
        print(f"static stack of Controller<{case}>::step(): {depth} bytes on the deepest path "
              f"({len(path)} frames; step() itself {size[steps[case]]} bytes)")
        for t in path:
            short = re.sub(r" \[with .*", "", label[t])[:110]
            print(f"    {size[t]:6d}  {short}")
        if unknown:
            print("    not counted (no frame known: library code, or through a pointer): "
                  + ", ".join(sorted(unknown)[:12]))
    return status


if __name__ == "__main__":
    sys.exit(main())
