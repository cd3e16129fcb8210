#!/usr/bin/env python3
"""Case II (section 5) in a Python loop against a simple plant: the model itself,
qdd = M^-1 (tau - C qd - g - tau_ext), semi-implicit Euler at 1 kHz, with a push on the
arm from 0.5 s to 1.0 s that the observer (eq. 21) estimates.

    PYTHONPATH=build/host-release/python /usr/bin/python3 examples/python/case2_loop.py
"""
import numpy as np

from lwrctl.controller import CaseII
from lwrctl.model import Frame, Model

model = Model()
ctrl = CaseII()
cfg = CaseII.Config()                     # default_config<CaseII>()
cfg.observer.gain = np.full(7, 50.0)      # K_obs of eq. 21
ctrl.configure(cfg)                       # the C++ checks; StatusError names a refused field

q = cfg.null_space.q_d + 0.02
qd = np.zeros(7)
ctrl.start(q, qd)
dt = 1e-3
push = np.array([0.0, 20.0, 0.0])         # N on the origin of link 4, base frame
for k in range(1500):
    t = k * dt
    out = ctrl.step(q, qd, dt=dt)
    tau_ext = np.zeros(7)
    if 0.5 <= t < 1.0:
        tau_ext = -model.jacobian(q, Frame.LINK4)[:3].T @ push   # sign convention of eq. 1
    M, C, g = model.dynamics(q, qd)
    qdd = np.linalg.solve(M, out.tau - C @ qd - g - tau_ext)
    qd = qd + dt * qdd
    q = q + dt * qd
    if k % 250 == 0 or k == 999:
        print(f"t={t:5.3f} mode={out.mode:8s} |task error|={np.abs(out.task_error).max():.2e} "
              f"r={np.round(out.residual, 2)} (-tau_ext={np.round(-tau_ext, 2)}) flags={out.status_flags}")
