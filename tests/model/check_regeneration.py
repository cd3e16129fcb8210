#!/usr/bin/python3
"""Regenerate model/gen/ into a temporary folder and fail on any difference from the committed code."""
import argparse
import difflib
import os
import shutil
import subprocess
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--generator", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--committed", required=True)
    ap.add_argument("--tmp", required=True)
    a = ap.parse_args()
    shutil.rmtree(a.tmp, ignore_errors=True)
    os.makedirs(a.tmp)
    subprocess.run(["/usr/bin/python3", a.generator, "--params", a.params, "--out", a.tmp], check=True)
    committed = sorted(os.listdir(a.committed))
    fresh = sorted(os.listdir(a.tmp))
    ok = True
    if committed != fresh:
        print(f"file sets differ: committed {committed}, regenerated {fresh}")
        ok = False
    for name in sorted(set(committed) & set(fresh)):
        with open(os.path.join(a.committed, name), "rb") as f:
            old = f.read()
        with open(os.path.join(a.tmp, name), "rb") as f:
            new = f.read()
        if old != new:
            ok = False
            print(f"{name} differs from a fresh generation (model/gen/ drifted from its source):")
            diff = difflib.unified_diff(old.decode().splitlines(), new.decode().splitlines(),
                                        "committed/" + name, "regenerated/" + name, lineterm="", n=1)
            for k, line in enumerate(diff):
                if k > 40:
                    print("...")
                    break
                print(line)
    print("regeneration identical" if ok else "REGENERATION DIFFERS")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
