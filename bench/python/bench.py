#!/usr/bin/env python3
"""Cost of the Python bindings (issue 21; docs/performance.md "Python bindings"):
one CaseII.step() called from Python against the same step() in C++ (lwrctl_py_bench_cpp,
Google Benchmark), and the model's (M, C, g) batched over (N, 7) against a Python loop over
single states and against C++ per state. Not a test: wall-clock figures on this host.

    bench/python/bench.py BUILD_DIR [--quick]
"""
import json
import os
import subprocess
import sys
import time

build = sys.argv[1] if len(sys.argv) > 1 else "build/host-release"
quick = "--quick" in sys.argv
sys.path.insert(0, os.path.join(build, "python"))

import numpy as np  # noqa: E402

from lwrctl.controller import CaseII  # noqa: E402
from lwrctl.model import Model  # noqa: E402


def best_per_call(fn, calls, reps):
    """Median over `reps` repetitions of the time per call of `calls` calls [s]."""
    per = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn(calls)
        per.append((time.perf_counter() - t0) / calls)
    return float(np.median(per))


reps = 3 if quick else 7
calls = 2000 if quick else 20000
n_batch = 2000 if quick else 10000

# C++: the same step and update_dynamics.
exe = os.path.join(build, "bench", "python", "lwrctl_py_bench_cpp")
cpp = json.loads(subprocess.run([exe, "--benchmark_format=json", f"--benchmark_min_time={0.05 if quick else 0.5}",
                                 f"--benchmark_repetitions={reps}", "--benchmark_report_aggregates_only=true"],
                                capture_output=True, text=True, check=True).stdout)
cpp_ns = {b["run_name"]: b["real_time"] for b in cpp["benchmarks"] if b.get("aggregate_name") == "median"}

ctrl = CaseII()
cfg = CaseII.Config()
ctrl.configure(cfg)
q = cfg.null_space.q_d + 0.02
qd = np.zeros(7)
ctrl.start(q, qd)


def steps(n):
    for _ in range(n):
        ctrl.step(q, qd)


def steps_tau(n):
    for _ in range(n):
        ctrl.step(q, qd).tau


py_step = best_per_call(steps, calls, reps)
py_step_tau = best_per_call(steps_tau, calls, reps)

m = Model()
rng = np.random.default_rng(1)
Q = rng.uniform(m.q_min, m.q_max, size=(n_batch, 7))
QD = rng.uniform(-1, 1, size=(n_batch, 7))
batch = best_per_call(lambda n: m.dynamics(Q, QD), 1, reps) / n_batch


def loop(n):
    for i in range(n_batch):
        m.dynamics(Q[i], QD[i])


single = best_per_call(loop, 1, reps) / n_batch

print("| call | per call | vs C++ |")
print("|---|---|---|")
c_step = cpp_ns["BM_CaseII_step"] * 1e-9
c_dyn = cpp_ns["BM_update_dynamics"] * 1e-9
print(f"| CaseII step() in C++ (Google Benchmark) | {c_step * 1e6:.2f} us | 1.00 |")
print(f"| CaseII.step(q, qd) from Python (Output object returned) | {py_step * 1e6:.2f} us | {py_step / c_step:.2f} |")
print(f"| CaseII.step(q, qd).tau from Python (and the torque read) | {py_step_tau * 1e6:.2f} us | {py_step_tau / c_step:.2f} |")
print(f"| update_dynamics (M, C, g) in C++ | {c_dyn * 1e6:.3f} us | 1.00 |")
print(f"| Model.dynamics over an ({n_batch}, 7) batch, per state | {batch * 1e6:.3f} us | {batch / c_dyn:.2f} |")
print(f"| Model.dynamics in a Python loop over single states | {single * 1e6:.3f} us | {single / c_dyn:.2f} |")
print(f"batch vs Python loop: {single / batch:.1f}x faster per state")
