"""Every refused call raises StatusError with the C++ status name (and the field);
wrong shapes and dtypes raise ValueError."""
import numpy as np
import pytest

import lwrctl
from lwrctl.controller import CaseI, CaseII, CaseIII, StatusError
from lwrctl.model import Frame, Model


def refused(ctrl, cfg):
    with pytest.raises(StatusError) as e:
        ctrl.configure(cfg)
    return e.value


def test_invalid_gain_names_field():
    cfg = CaseIII.Config()
    cfg.tasks[0].gains.kp = np.array([-1.0, 625.0, 625.0])
    e = refused(CaseIII(), cfg)
    assert e.status == "kInvalidGain"
    assert e.fields == ["tasks[0].gains.kp"]
    assert "kInvalidGain" in str(e) and "tasks[0].gains.kp" in str(e)
    assert isinstance(e, ValueError)


def test_gain_out_of_range():
    cfg = CaseIII.Config()
    cfg.tasks[1].gains.kd = np.array([500.0, 500.0, 0.0])  # kd dt = 0.5 > 0.2
    e = refused(CaseIII(), cfg)
    assert e.status == "kGainOutOfRange"
    assert "tasks[1].gains.kd" in e.fields


def test_observer_unstable():
    cfg = CaseII.Config()
    cfg.observer.gain = np.full(7, 5000.0)  # K dt = 5 > 2 (trapezoid)
    e = refused(CaseII(), cfg)
    assert e.status == "kObserverUnstable"
    assert e.fields == ["observer.gain"]


def test_target_out_of_range():
    cfg = CaseIII.Config()
    cfg.tasks[0].target.x_d = np.array([3.0, 0.0, 0.0])
    e = refused(CaseIII(), cfg)
    assert e.status == "kTargetOutOfRange" and e.fields == ["tasks[0].target.x_d"]


def test_invalid_target_rotation():
    cfg = CaseII.Config()
    cfg.tasks[0].target.R_d = 2.0 * np.eye(3)
    e = refused(CaseII(), cfg)
    assert e.status == "kInvalidTarget" and e.fields == ["tasks[0].target.R_d"]


def test_invalid_partition():
    cfg = CaseI.Config()
    cfg.basis.ott_columns = [0x01, 0x3B]
    e = refused(CaseI(), cfg)
    assert e.status == "kInvalidPartition" and e.fields == ["basis.ott_columns"]


def test_invalid_safety_limit():
    cfg = CaseI.Config()
    cfg.safety.dt_max = 1.0
    e = refused(CaseI(), cfg)
    assert e.status == "kInvalidSafetyLimit" and e.fields == ["safety.dt_max"]


def test_cross_field_check_names_both():
    cfg = CaseIII.Config()
    cfg.null_space.stiffness = np.full(7, 1000.0)  # needs damping >= 4 dt k = 4
    e = refused(CaseIII(), cfg)
    assert e.status == "kGainOutOfRange"
    assert "null_space.stiffness" in e.fields


def test_start_errors():
    ctrl = CaseIII()
    with pytest.raises(StatusError) as e:
        ctrl.start(np.zeros(7))
    assert e.value.status == "kNotConfigured"
    ctrl.configure(CaseIII.Config())
    with pytest.raises(StatusError) as e:
        ctrl.start(np.full(7, np.nan))
    assert e.value.status == "kInvalidInput"
    with pytest.raises(StatusError) as e:
        ctrl.start(np.zeros(7))  # stretched arm: the tasks are singular
    assert e.value.status == "kSingularStart"


def test_set_targets_errors():
    ctrl = CaseIII()
    cfg = CaseIII.Config()
    ctrl.configure(cfg)
    targets = [t.target for t in cfg.tasks]
    targets[1].x_d = np.array([np.inf, 0.0, 0.0])
    with pytest.raises(StatusError) as e:
        ctrl.set_targets(targets)
    assert e.value.status == "kInvalidTarget" and e.value.fields == ["targets[1]"]
    with pytest.raises(ValueError):
        ctrl.set_targets(targets[:1])
    with pytest.raises(StatusError) as e:
        ctrl.set_null_space_target(np.full(7, 3.0))
    assert e.value.status == "kTargetOutOfRange"


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((7, 1)), np.zeros(7, dtype=np.int64),
                                 np.zeros(7, dtype=np.float32), np.zeros(7, dtype=complex), "abc", None,
                                 [1, 2, 3, 4, 5, 6, 7]])
def test_wrong_shapes_and_dtypes_raise_value_error(bad):
    m = Model()
    with pytest.raises(ValueError, match="q: expected"):
        m.fk(bad)
    with pytest.raises(ValueError, match="qd: expected"):
        m.dynamics(np.zeros(7), bad)
    ctrl = CaseII()
    ctrl.configure(CaseII.Config())
    with pytest.raises(ValueError, match="q0: expected"):
        ctrl.start(bad)
    with pytest.raises(ValueError, match="q: expected"):
        ctrl.step(bad, np.zeros(7))
    with pytest.raises(ValueError, match="f_tip: expected"):
        ctrl.step(np.zeros(7), np.zeros(7), bad if bad is not None else np.zeros(2))


def test_batch_shape_errors():
    m = Model()
    with pytest.raises(ValueError, match=r"q: expected shape \(N, 7\)"):
        m.fk(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="same shape"):
        m.dynamics(np.zeros((3, 7)), np.zeros((4, 7)))
    with pytest.raises(ValueError, match="offset"):
        m.jacobian(np.zeros(7), Frame.TOOL, np.zeros(2))
    with pytest.raises(ValueError, match="frame"):
        m.jacobian(np.zeros(7), 9)
    cfg = CaseII.Config()
    with pytest.raises(ValueError):
        cfg.null_space.q_d = np.zeros(3)
    with pytest.raises(ValueError):
        cfg.tasks[0].target.R_d = np.eye(4)
    with pytest.raises(ValueError):
        CaseII().step(np.zeros(7), np.zeros(7), np.zeros(3), 1e-3, joints_fresh=300)


def test_model_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{\"name\": 1}")
    with pytest.raises(RuntimeError, match="bad.json"):
        Model(str(bad))


def test_layouts_empty_batches_and_non_finite_inputs():
    m = Model()
    rng = np.random.default_rng(2)
    q = np.asfortranarray(rng.uniform(-1, 1, (5, 7)))
    assert np.array_equal(m.fk(q), m.fk(np.ascontiguousarray(q)))
    strided = rng.uniform(-1, 1, (5, 14))[:, ::2]
    assert np.array_equal(m.dynamics(strided, strided)[0], m.dynamics(strided.copy(), strided.copy())[0])
    assert m.fk(np.zeros((0, 7))).shape == (0, 8, 4, 4)
    ctrl = CaseI()
    cfg = CaseI.Config()
    ctrl.configure(cfg)
    ctrl.start(cfg.null_space.q_d)
    out = ctrl.step(np.full(7, np.nan), np.zeros(7), dt=-1.0)  # the firmware's input guard
    assert out.mode == "kSafeHold" and "kInputNonFinite" in out.status_flags
    assert np.isfinite(out.tau).all()


def test_estimator_fields_are_named():
    """The velocity estimator's settings (issue 18) are fields of SensorModel, and a refused
    one is named (the field list is firmware/config_fields.hpp, shared with the board's
    controller file)."""
    cfg = CaseII.Config()
    assert cfg.sensing.estimator is False
    assert cfg.sensing.estimator_position is True
    cfg.sensing.estimator = True
    cfg.sensing.estimator_process_scale = 0.5
    ctrl = CaseII()
    ctrl.configure(cfg)  # in range
    cfg.sensing.estimator_process_scale = 1000.0
    e = refused(ctrl, cfg)
    assert e.status == "kInvalidSafetyLimit"
    assert e.fields == ["sensing.estimator_process_scale"]
    # With the estimator on, a joint without unmodelled torque is refused: both fields.
    cfg.sensing.estimator_process_scale = 1.0
    t = cfg.sensing.unmodelled_torque
    t[3] = 0.0
    cfg.sensing.unmodelled_torque = t
    e = refused(ctrl, cfg)
    assert set(e.fields) == {"sensing.estimator", "sensing.unmodelled_torque"}


# A huge broadcast view (stride 0; 56 TB as a copy): its C-contiguous copy fails at once
# (numpy asks for the whole block and is refused). It runs in a child process under an
# address-space limit, so that neither the crash it was (a null array used: SIGSEGV) nor a
# kernel that overcommits can take the test run down; the child first checks that the copy
# does fail fast there.
_HUGE_VIEW = r"""
import resource, sys
import numpy as np
from lwrctl.model import Model
limit = 8 << 30
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
huge = np.broadcast_to(np.zeros(7), (10**12, 7))
try:
    np.ascontiguousarray(huge)
    sys.exit("numpy copied the view: this environment cannot show the failure")
except MemoryError:
    pass
m = Model()
calls = {
    "fk": lambda: m.fk(huge),
    "dynamics": lambda: m.dynamics(np.zeros((1, 7)), huge),
    "jacobian": lambda: m.jacobian(huge, 0),
}
for label, call in calls.items():
    try:
        call()
        print(label, "no error", sep="\t")
    except Exception as e:
        print(label, type(e).__name__, e, sep="\t")
"""


def test_huge_broadcast_view_raises_memory_error_naming_the_argument():
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", _HUGE_VIEW], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stdout, r.stderr)
    got = {label: (kind, msg) for label, kind, msg in (line.split("\t", 2) for line in r.stdout.splitlines())}
    for label, name in [("fk", "q"), ("dynamics", "qd"), ("jacobian", "q")]:
        kind, msg = got[label]
        assert kind == "MemoryError", (label, kind, msg)
        assert msg.startswith(name + ": ") and "(1000000000000, 7)" in msg, (label, msg)


def test_non_contiguous_inputs_are_copied():
    """The copy path (a strided (7,) view) gives the values of the contiguous array."""
    m = Model()
    q = np.linspace(-1, 1, 14)[::2]
    assert not q.flags.c_contiguous
    assert np.array_equal(m.fk(q), m.fk(q.copy()))
    a, b = CaseII(), CaseII()
    for c in (a, b):
        c.configure(CaseII.Config())
    a.start(q)
    b.start(q.copy())
    assert np.array_equal(a.step(q, q * 0).tau, b.step(q.copy(), np.zeros(7)).tau)


def test_same_fault_in_two_fields_names_both():
    """Either field alone still refuses (a single reset does not change the status): the
    culprit set is both."""
    cfg = CaseIII.Config()
    cfg.tasks[0].gains.kd = np.full(3, 500.0)            # kd dt = 0.5 > 0.2
    cfg.tasks[1].gains.kd = np.array([500.0, 500.0, 0.0])
    e = refused(CaseIII(), cfg)
    assert e.status == "kGainOutOfRange"
    assert e.fields == ["tasks[0].gains.kd", "tasks[1].gains.kd"]
    assert "tasks[0].gains.kd, tasks[1].gains.kd" in str(e)
    # Three fields, one of them with another fault: every faulty field of the status named.
    cfg.null_space.q_d = np.full(7, 0.1)                  # in range: not named
    cfg.observer.gain = np.full(7, 50.0)
    e = refused(CaseIII(), cfg)
    assert e.fields == ["tasks[0].gains.kd", "tasks[1].gains.kd"]


def test_not_configured_names_no_field():
    targets = [CaseIII.Config().tasks[i].target for i in range(CaseIII.num_tasks)]
    with pytest.raises(StatusError) as e:
        CaseIII().set_targets(targets)
    assert e.value.status == "kNotConfigured"
    assert e.value.fields == []
    assert "configure() first" in str(e.value)
    with pytest.raises(StatusError) as e:
        CaseIII().set_null_space_target(np.zeros(7))
    assert e.value.status == "kNotConfigured" and e.value.fields == []


@pytest.mark.parametrize("index", [2, np.int64(2), np.int32(2), np.uint8(2)])
def test_frame_takes_python_and_numpy_integers(index):
    m = Model()
    q = np.linspace(-0.5, 0.5, 7)
    assert np.array_equal(m.jacobian(q, index), m.jacobian(q, Frame.LINK3))
    assert np.array_equal(m.point_position(q, index), m.point_position(q, Frame.LINK3))


@pytest.mark.parametrize("bad", [True, False, np.True_, 2.0, "2", None, 8, -1, 2**70, -2**70,
                                 np.int64(8), np.uint64(2**63)])
def test_frame_refuses_bools_floats_and_out_of_range(bad):
    with pytest.raises((ValueError, TypeError), match="frame") as e:
        Model().jacobian(np.zeros(7), bad)
    if isinstance(bad, (int, np.integer)) and not isinstance(bad, bool):
        assert e.type is ValueError and str(int(bad)) in str(e.value)
