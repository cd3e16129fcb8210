#!/usr/bin/env python3
"""A bus log's CiA 402 drive states over time (the hal's decoders), from a run through the
CANopen bus (or a candump -L log given as the argument).

    PYTHONPATH=build/host-release/python /usr/bin/python3 examples/python/bus_states.py [bus.log]
"""
import collections
import sys
import tempfile

from lwrctl import can, sim

if len(sys.argv) > 1:
    log = sys.argv[1]
else:
    out = tempfile.mkdtemp(prefix="lwrctl-bus-")
    sim.run("case1", duration=0.1, transport="canopen", out_dir=out)
    log = out + "/bus.log"
records = can.read_candump(log)
print(len(records), "frames:", dict(collections.Counter(r["kind"] for r in records)))
for node, line in sorted(can.cia402_states(records).items()):
    print(f"node {node}: " + " -> ".join(f"{state} ({t:.4f} s)" for t, state in line))
for r in records:
    if r["kind"] == "EMCY" or r.get("command") == "abort":
        print(r)
