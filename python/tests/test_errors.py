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
