"""lwrctl.controller: Case II driven from Python equals the C++ closed loop (reference.cpp)
bit for bit, the outputs' layout, and the configuration objects."""
import math

import numpy as np
import pytest

from lwrctl.controller import CaseI, CaseII, CaseIII, ObserverDiscretization, StatusError
from lwrctl.model import Model
from conftest import reference

OFFSET = [0.02, -0.03, 0.01, 0.02, -0.02, 0.03, 0.01]


def solve_spd(M, y):
    """x = M^-1 y by the explicit Cholesky of reference.cpp, in Python floats (same operation order)."""
    L = [[0.0] * 7 for _ in range(7)]
    for i in range(7):
        for j in range(i + 1):
            s = float(M[i, j])
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = math.sqrt(s) if i == j else s / L[j][j]
    z = [0.0] * 7
    for i in range(7):
        s = y[i]
        for k in range(i):
            s = s - L[i][k] * z[k]
        z[i] = s / L[i][i]
    x = [0.0] * 7
    for i in range(6, -1, -1):
        s = z[i]
        for k in range(i + 1, 7):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return x


def case2_python_loop(cycles):
    model = Model()
    ctrl = CaseII()
    cfg = CaseII.Config()
    ctrl.configure(cfg)
    q = [float(a) + b for a, b in zip(cfg.null_space.q_d, OFFSET)]
    qd = [0.0] * 7
    ctrl.start(np.array(q), np.array(qd))
    dt = 1e-3
    rows = []
    for _ in range(cycles):
        out = ctrl.step(np.array(q), np.array(qd), dt=dt)
        tau = [float(t) for t in out.tau]
        M, C, g = model.dynamics(np.array(q), np.array(qd))
        y = []
        for i in range(7):
            cqd = 0.0
            for j in range(7):
                cqd = cqd + float(C[i, j]) * qd[j]
            y.append(tau[i] - cqd - float(g[i]))
        qdd = solve_spd(M, y)
        for i in range(7):
            qd[i] = qd[i] + dt * qdd[i]
            q[i] = q[i] + dt * qd[i]
        rows.append((np.array(tau), np.array(q), out))
    return rows


def test_case2_python_loop_equals_cpp_closed_loop():
    cpp = reference("case2", "1000")
    py = case2_python_loop(1000)
    assert len(cpp) == 1000
    for k, ((tau, q, _), ref) in enumerate(zip(py, cpp)):
        assert np.array_equal(tau, ref[:7]), k
        assert np.array_equal(q, ref[7:]), k
    # The loop does something: the tasks pull the offset start back, the torques are not constant.
    last = py[-1][2]
    assert last.mode == "kTasks"
    assert np.abs(last.task_error).max() < np.abs(py[0][2].task_error).max()
    assert np.abs(py[0][0] - py[-1][0]).max() > 1e-3


def test_output_layout():
    ctrl = CaseI()
    cfg = CaseI.default_config()
    ctrl.configure(cfg)
    q = cfg.null_space.q_d
    out = ctrl.step(q, np.zeros(7))
    assert out.mode == "kNotStarted" and "kNotStarted" in out.status_flags
    ctrl.start(q)
    out = ctrl.step(q, np.zeros(7), np.zeros(3), 1e-3)
    assert out.tau.shape == (7,) and out.residual.shape == (7,)
    assert out.task_error.shape == (CaseI.num_tasks, 3)
    assert out.mode == "kTasks"
    assert out.basis == ["kOtt", "kOtt"]
    assert out.collision.contact_class == "kNone"
    assert [t["kind"] for t in CaseI.tasks] == ["force", "position", "position"]
    assert [t["kind"] for t in CaseII.tasks] == ["orientation", "position", "position"]
    assert [t["level"] for t in CaseIII.tasks] == [1, 2]


def test_config_objects_round_trip():
    ctrl = CaseIII()
    cfg = CaseIII.Config()
    cfg.observer.gain = np.full(7, 30.0)
    cfg.observer.discretization = ObserverDiscretization.kEuler
    cfg.tasks[0].gains.kp = np.array([400.0, 400.0, 400.0])
    cfg.null_space.stiffness = np.full(7, 5.0)
    ctrl.configure(cfg)
    stored = ctrl.config
    assert np.array_equal(stored.observer.gain, np.full(7, 30.0))
    assert stored.observer.discretization == ObserverDiscretization.kEuler
    assert np.array_equal(stored.tasks[0].gains.kp, [400.0, 400.0, 400.0])
    assert np.array_equal(stored.null_space.stiffness, np.full(7, 5.0))


def test_targets_change_the_torque():
    ctrl = CaseIII()
    cfg = CaseIII.Config()
    ctrl.configure(cfg)
    q = cfg.null_space.q_d
    ctrl.start(q)
    t0 = ctrl.step(q, np.zeros(7)).tau
    targets = [t.target for t in cfg.tasks]
    targets[0].x_d = targets[0].x_d + np.array([0.0, 0.0, 0.01])
    ctrl.set_targets(targets)
    t1 = ctrl.step(q, np.zeros(7)).tau
    assert np.abs(t1 - t0).max() > 0.01
