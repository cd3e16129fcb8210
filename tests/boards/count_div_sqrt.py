#!/usr/bin/env python3
"""Double-precision divisions and square roots per step() on the Cortex-M7 image (issue 11).

FPv5-D16's VDIV.F64 and VSQRT.F64 are iterative (tens of cycles each, against one or two
for VMUL/VADD), so their dynamic count matters more than their share of the instructions.
Runs the image once more under qemu-system-arm with one instruction per translation block
(-singlestep) and exec logging restricted (-dfilter) to the addresses of every vdiv.f64 /
vsqrt.f64 of the image, so the log has one line per executed division or square root;
prints them per function, divided by the number of cycles (configure()/start() run once:
their few operations add < 1 per cycle).
    count_div_sqrt.py ELF [CYCLES [TOP]]      (TOP: functions listed, default 12)
"""
import collections
import os
import re
import subprocess
import sys
import tempfile


def main():
    elf = sys.argv[1]
    cycles = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
    top = int(sys.argv[3]) if len(sys.argv) > 3 else 12
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "-C", "--no-show-raw-insn", elf],
                         check=True, capture_output=True, text=True).stdout
    ops, fn = {}, "?"
    for line in dis.splitlines():
        m = re.match(r"^([0-9a-f]+) <(.*)>:$", line)
        if m:
            fn = m.group(2)
            continue
        m = re.match(r"^\s+([0-9a-f]+):\s+(vdiv\.f64|vsqrt\.f64)\b", line)
        if m:
            ops[int(m.group(1), 16)] = (m.group(2), fn)
    if not ops:
        print("count_div_sqrt: no vdiv.f64/vsqrt.f64 in " + elf)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "exec.log")
        out = os.path.join(tmp, "out.txt")
        ranges = ",".join(f"0x{a:x}+2" for a in sorted(ops))
        subprocess.run(["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor", "none",
                        "-serial", "null", "-chardev", f"file,id=sh,path={out}",
                        "-semihosting-config", "enable=on,target=native,chardev=sh", "-singlestep",
                        "-d", "exec,nochain", "-dfilter", ranges, "-D", log, "-kernel", elf],
                       check=True, timeout=900)
        if "end ok" not in open(out).read():
            print("count_div_sqrt: the run did not end ok")
            return 1
        per = collections.Counter()
        kinds = collections.Counter()
        for line in open(log):
            m = re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if pc in ops:
                kind, f = ops[pc]
                per[(kind, f)] += 1
                kinds[kind] += 1
    print(f"per cycle ({cycles} cycles): vdiv.f64 {kinds['vdiv.f64'] / cycles:.1f}, "
          f"vsqrt.f64 {kinds['vsqrt.f64'] / cycles:.1f}")
    for (kind, f), n in per.most_common(top):
        short = re.sub(r"\(.*", "", f)
        short = re.sub(r"<[^<>]*(<[^<>]*(<[^<>]*>[^<>]*)*>[^<>]*)*>", "<>", short)
        print(f"  {n / cycles:7.1f}  {kind:10s} {short[:90]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
