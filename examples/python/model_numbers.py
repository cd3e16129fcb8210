#!/usr/bin/env python3
"""The model against your own numbers: FK, Jacobian, M, C, g at a state, and a batch.

    PYTHONPATH=build/host-release/python /usr/bin/python3 examples/python/model_numbers.py
"""
import numpy as np

from lwrctl.model import FLANGE, WRIST, Frame, Model

m = Model()
q = np.array([0, np.pi / 6, 0, -np.pi / 2, 0, np.pi / 3, 0])  # the paper's q_d of Cases I and III
qd = np.array([0.1, -0.2, 0.0, 0.3, 0.0, 0.1, 0.0])

T = m.fk(q)  # (8, 4, 4): link frames 1..7 and the tool tip
print("flange  ", T[FLANGE.value, :3, 3])    # docs/model.md: (-0.5377, 0, 0.3839)
print("wrist   ", T[WRIST.value, :3, 3])     # (-0.5377, 0, 0.4619), the paper's x_d1 of Case I
print("tool tip", m.point_position(q, Frame.TOOL))
J = m.jacobian(q, Frame.TOOL)                # eq. 2, rows 0-2 linear, 3-5 angular
M, C, g = m.dynamics(q, qd)                  # eq. 1: M qdd + C qd + g = tau
print("M eigenvalues", np.linalg.eigvalsh(M))
print("g", g)
# Your own check: the kinetic energy 1/2 qd^T M qd against the Jacobian's tip speed.
print("tip speed", np.linalg.norm(J[:3] @ qd), "m/s; kinetic energy", 0.5 * qd @ M @ qd, "J")
# dM/dt = C + C^T (the momentum observer of eq. 21 relies on it), by a central difference.
h = 1e-6
dM = (m.dynamics(q + h * qd, qd)[0] - m.dynamics(q - h * qd, qd)[0]) / (2 * h)
print("|dM/dt - (C + C^T)| =", np.abs(dM - (C + C.T)).max())
# A batch of 1000 random states in one call (no Python loop, the GIL released).
rng = np.random.default_rng(0)
Q = rng.uniform(m.q_min, m.q_max, size=(1000, 7))
tau = m.inverse_dynamics(Q, np.zeros((1000, 7)), np.zeros((1000, 7)))  # = g(q)
print("largest static torque over 1000 states", np.abs(tau).max(axis=0))
