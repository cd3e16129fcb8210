"""lwrctl.model against the C++ model bit for bit, and against an independent numpy model."""
import os

import numpy as np
import pytest

import lwrctl
from lwrctl.model import Frame, Model
from conftest import SOURCE_DIR, reference
from numpy_model import NumpyModel


def random_states(rng, n, model):
    q = rng.uniform(model.q_min, model.q_max, size=(n, 7))
    qd = rng.uniform(-model.qd_max, model.qd_max, size=(n, 7))
    qdd = rng.uniform(-5.0, 5.0, size=(n, 7))
    return q, qd, qdd


def test_bit_identical_to_cpp(rng):
    m = Model()
    q, qd, qdd = random_states(rng, 20, m)
    stdin = "\n".join(" ".join(repr(float(x)) for x in np.concatenate([a, b, c])) for a, b, c in zip(q, qd, qdd))
    lines = reference("model", stdin=stdin + "\n")
    assert len(lines) == 7 * 20
    for n in range(20):
        fk, J, b, M, C, g, tau = lines[7 * n:7 * n + 7]
        T = m.fk(q[n])
        assert np.array_equal(T[:, :3, :].reshape(-1), fk)
        assert np.array_equal(m.jacobian(q[n], Frame.TOOL).reshape(-1), J)
        assert np.array_equal(m.jacobian_dot_qd(q[n], qd[n], Frame.TOOL), b)
        Mp, Cp, gp = m.dynamics(q[n], qd[n])
        assert np.array_equal(Mp.reshape(-1), M)
        assert np.array_equal(Cp.reshape(-1), C)
        assert np.array_equal(gp, g)
        assert np.array_equal(m.inverse_dynamics(q[n], qd[n], qdd[n]), tau)


def test_batch_equals_single_states(rng):
    m = Model()
    q, qd, qdd = random_states(rng, 50, m)
    T = m.fk(q)
    M, C, g = m.dynamics(q, qd)
    J = m.jacobian(q, lwrctl.model.WRIST)
    b = m.jacobian_dot_qd(q, qd, Frame.TOOL, np.array([0.01, 0.0, 0.02]))
    Jd = m.jacobian_dot(q, qd, Frame.LINK4)
    tau = m.inverse_dynamics(q, qd, qdd)
    p = m.point_position(q, Frame.TOOL)
    assert T.shape == (50, 8, 4, 4) and M.shape == (50, 7, 7) and J.shape == (50, 6, 7)
    for n in range(50):
        assert np.array_equal(T[n], m.fk(q[n]))
        Ms, Cs, gs = m.dynamics(q[n], qd[n])
        assert np.array_equal(M[n], Ms) and np.array_equal(C[n], Cs) and np.array_equal(g[n], gs)
        assert np.array_equal(J[n], m.jacobian(q[n], lwrctl.model.WRIST))
        assert np.array_equal(b[n], m.jacobian_dot_qd(q[n], qd[n], Frame.TOOL, np.array([0.01, 0.0, 0.02])))
        assert np.array_equal(Jd[n], m.jacobian_dot(q[n], qd[n], Frame.LINK4))
        assert np.array_equal(tau[n], m.inverse_dynamics(q[n], qd[n], qdd[n]))
        assert np.array_equal(p[n], T[n, 7, :3, 3])


def test_against_independent_numpy_model(rng):
    ref = NumpyModel(os.path.join(SOURCE_DIR, "model", "lwr4.json"))
    m = Model()
    q, qd, _ = random_states(rng, 200, m)
    T = m.fk(q)
    M, _, g = m.dynamics(q, qd)
    J = m.jacobian(q, Frame.TOOL)
    worst = {"fk": 0.0, "M": 0.0, "g": 0.0, "J": 0.0}
    for n in range(200):
        worst["fk"] = max(worst["fk"], np.abs(T[n] - ref.frames(q[n])).max())
        worst["M"] = max(worst["M"], np.abs(M[n] - ref.mass_matrix(q[n])).max())
        worst["g"] = max(worst["g"], np.abs(g[n] - ref.gravity_torque(q[n])).max())
        worst["J"] = max(worst["J"], np.abs(J[n] - ref.tool_jacobian(q[n])).max())
    for k, v in worst.items():
        assert v < 1e-12, (k, v)


def test_inverse_dynamics_against_numpy_rnea(rng):
    """RNEA (the C++ generator's, in local frames) against a base-frame numpy RNEA from lwr4.json."""
    ref = NumpyModel(os.path.join(SOURCE_DIR, "model", "lwr4.json"))
    m = Model()
    q, qd, qdd = random_states(rng, 200, m)
    tau = m.inverse_dynamics(q, qd, qdd)
    worst = max(np.abs(tau[n] - ref.rnea(q[n], qd[n], qdd[n])).max() for n in range(200))
    assert worst < 1e-12, worst


def test_model_identities(rng):
    """dM/dt = C + C^T (eq. 21 relies on it) and RNEA = M qdd + C qd + g, on the bindings' values."""
    m = Model()
    q, qd, qdd = random_states(rng, 20, m)
    h = 1e-6
    for n in range(20):
        M, C, g = m.dynamics(q[n], qd[n])
        Mp, _, _ = m.dynamics(q[n] + h * qd[n], qd[n])
        Mm, _, _ = m.dynamics(q[n] - h * qd[n], qd[n])
        assert np.abs((Mp - Mm) / (2 * h) - (C + C.T)).max() < 1e-6
        tau = m.inverse_dynamics(q[n], qd[n], qdd[n])
        assert np.abs(tau - (M @ qdd[n] + C @ qd[n] + g)).max() < 1e-10


def test_params_and_file():
    m = Model()
    f = Model(os.path.join(SOURCE_DIR, "model", "lwr4.json"))
    for k in ("q_min", "q_max", "qd_max", "tau_max", "tool_tip_in_flange", "gravity_vector"):
        assert np.allclose(getattr(m, k), getattr(f, k), rtol=0, atol=1e-15), k
    d = lwrctl.model.read_params_file()
    assert len(d["dh"]) == 7 and len(d["links"]) == 7
    assert d["links"][0]["inertia_about_com"].shape == (3, 3)
    assert np.allclose(d["gravity"], [0, 0, -9.81])


def test_threads_share_a_model(rng):
    """Batches release the GIL and every call has its own workspace: concurrent batches on
    one Model give the serial results."""
    import threading
    m = Model()
    q, qd, _ = random_states(rng, 2000, m)
    serial = m.dynamics(q, qd)
    results = [None] * 4

    def work(i):
        results[i] = m.dynamics(q, qd)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        for a, b in zip(r, serial):
            assert np.array_equal(a, b)
