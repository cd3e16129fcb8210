"""lwrctl.sim: scenario runs (file, name and dict), the demo table, the collision study,
and that a run releases the GIL."""
import json
import os
import threading
import time

import numpy as np
import pytest

from lwrctl import sim
from conftest import SOURCE_DIR


def test_run_by_name_and_by_dict_are_the_same_run():
    a = sim.run("case2", duration=0.3)
    assert a.summary["result"]["status"] == "ok"
    t = a.time
    assert t.ndim == 1 and len(t) > 100 and t.dtype == np.float64
    assert all(len(v) == len(t) for v in a.series.values())
    with open(os.path.join(SOURCE_DIR, "sim_host", "scenarios", "case2.json")) as f:
        scenario = json.load(f)
    b = sim.run(scenario, duration=0.3)
    assert a.series.keys() == b.series.keys()
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k]), k


def test_without_observer_differs():
    a = sim.run("case3", duration=0.2)
    b = sim.run("case3", duration=0.2, observer=False)
    assert b.summary["result"]["status"] == "ok"
    assert any(not np.array_equal(a.series[k], b.series[k]) for k in a.series if k != "t")


def test_invalid_scenario_names_the_field():
    with open(os.path.join(SOURCE_DIR, "sim_host", "scenarios", "case1.json")) as f:
        scenario = json.load(f)
    scenario["dt"] = 1e-8
    with pytest.raises(sim.ScenarioError, match="dt") as e:
        sim.run(scenario)
    assert isinstance(e.value, ValueError)
    with pytest.raises(sim.ScenarioError):
        sim.run("/nonexistent/scenario.json")


def test_run_releases_the_gil():
    """The main thread runs while the worker is inside the C++ run (it could not if the GIL were held)."""
    from lwrctl._lwrctl import sim as _sim
    span = {}
    ticks = []

    def worker():
        span["t0"] = time.perf_counter()
        span["summary"] = json.loads(_sim.run_scenario(sim.scenario_path("case1"), True, 10.0))
        span["t1"] = time.perf_counter()

    th = threading.Thread(target=worker)
    th.start()
    while th.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.0005)
    th.join()
    assert span["summary"]["result"]["status"] == "ok"
    inside = [t for t in ticks if span["t0"] < t < span["t1"]]
    assert span["t1"] - span["t0"] > 0.02
    assert len(inside) >= 10, (len(inside), span["t1"] - span["t0"])


def test_demo_table():
    d = sim.demo(cases=["case3"], duration=0.3)
    assert "case3" in d.table.lower() or "case iii" in d.table.lower()
    assert len(d.runs) == 2
    assert {r["case"] for r in d.rows} == {"case3"}
    assert {"task", "interval", "ratio (without/with)"} <= set(d.rows[0])


def test_collision_study_small():
    s = sim.collision_study(count=2, pushes=0, seed=3, window=0.4, false_alarms=False)
    assert s.data["count"] == 2 and len(s.data["impacts"]) == 2
    first = s.tables[0]
    assert first[0] == {"figure": "impacts run (reflex and no reaction each)", "value": "2"}


@pytest.mark.parametrize("args", [[], ["--no-observer"], ["--transport", "canopen"]])
def test_same_run_as_the_cli(tmp_path, args):
    """lwrctl.sim.run and `lwrctl-sim run` write the same timeseries.csv, byte for byte."""
    import subprocess
    cli_dir = tmp_path / "cli"
    subprocess.run([os.environ["LWRCTL_SIM"], "run", "case1", "--duration", "0.4", "--no-plots", "--out",
                    str(cli_dir), *args], check=True, capture_output=True)
    py_dir = tmp_path / "py"
    r = sim.run("case1", duration=0.4, out_dir=py_dir, observer="--no-observer" not in args,
                transport="canopen" if "canopen" in args else "direct")
    assert r.summary["result"]["status"] == "ok"
    assert (py_dir / "timeseries.csv").read_bytes() == (cli_dir / "timeseries.csv").read_bytes()
    with open(cli_dir / "summary.json") as f:
        cli_summary = json.load(f)
    strip = lambda s: {k: v for k, v in s.items() if k not in ("wall_time_s",)}
    assert strip(cli_summary)["result"] == strip(r.summary)["result"]
    assert strip(cli_summary)["windows"] == strip(r.summary)["windows"]


def case(name):
    with open(os.path.join(SOURCE_DIR, "sim_host", "scenarios", name + ".json")) as f:
        return json.load(f)


@pytest.mark.parametrize("kwargs, argument, text", [
    ({"transport": "foo"}, "transport", "expected direct or canopen, got 'foo'"),
    ({"transport": "socketcan-plant"}, "transport", "expected direct or canopen"),
    ({"drive_fault_at": 0.02}, "drive_fault_at", 'needs transport="canopen"'),
    ({"torque_object": "fine"}, "torque_object", 'needs transport="canopen"'),
    ({"bus_layout": "one-fd"}, "bus_layout", 'needs transport="canopen"'),
    ({"feedback_loss_at": 0.02, "feedback_loss_cycles": 3}, "feedback_loss_at", 'needs transport="canopen"'),
    ({"transport": "canopen", "torque_object": "mnm"}, "torque_object", "expected fine or per-mille"),
    ({"transport": "canopen", "bus_layout": "three-fd"}, "bus_layout", "expected two-fd, one-fd or one-classic"),
    ({"transport": "canopen", "drive_fault_at": 5.0}, "drive_fault_at", "not before the end of the run (0.05 s)"),
    ({"transport": "canopen", "drive_fault_at": 0.05}, "drive_fault_at", "not before the end of the run"),
    ({"transport": "canopen", "drive_fault_at": -1.0}, "drive_fault_at", "expected a number > 0 s"),
    ({"transport": "canopen", "drive_fault_at": float("nan")}, "drive_fault_at", "expected a number > 0 s"),
    ({"transport": "canopen", "feedback_loss_at": 0.02, "feedback_loss_cycles": -5}, "feedback_loss_cycles",
     "expected a whole number from 1"),
    ({"transport": "canopen", "feedback_loss_at": 0.02, "feedback_loss_cycles": 0}, "feedback_loss_cycles",
     "expected a whole number from 1"),
    ({"transport": "canopen", "feedback_loss_cycles": 3}, "feedback_loss_cycles", "needs feedback_loss_at"),
    ({"transport": "canopen", "feedback_loss_at": 0.02}, "feedback_loss_at", "needs feedback_loss_cycles"),
    ({"transport": "canopen", "feedback_loss_at": 1.0, "feedback_loss_cycles": 3}, "feedback_loss_at",
     "not before the end of the run"),
])
def test_run_checks_the_options_as_the_cli(tmp_path, kwargs, argument, text):
    """The rules of `lwrctl-sim run` (sim::apply_run_request), naming the Python argument."""
    with pytest.raises(ValueError) as e:
        sim.run("case3", duration=0.05, out_dir=tmp_path / "o", **kwargs)
    assert str(e.value).startswith(argument), str(e.value)
    assert text in str(e.value), str(e.value)
    assert not (tmp_path / "o").exists()  # refused before the run


def test_cli_gives_the_same_messages(tmp_path):
    import subprocess
    for args, text in [(["--drive-fault-at", "0.02"], "--drive-fault-at needs --transport canopen"),
                       (["--transport", "canopen", "--drive-fault-at", "5"],
                        "--drive-fault-at: 5 s is not before the end of the run (0.05 s)")]:
        r = subprocess.run([os.environ["LWRCTL_SIM"], "run", "case3", "--duration", "0.05", "--no-plots",
                            "--out", str(tmp_path / "o"), *args], capture_output=True, text=True)
        assert r.returncode == 2 and text in r.stderr, (r.returncode, r.stderr)
    with pytest.raises(ValueError, match='drive_fault_at: 5 s is not before the end of the run \\(0.05 s\\)'):
        sim.run("case3", duration=0.05, transport="canopen", drive_fault_at=5.0)


def test_canopen_options_still_run(tmp_path):
    r = sim.run("case3", duration=0.05, transport="canopen", torque_object="per-mille", bus_layout="one-fd",
                feedback_loss_at=0.02, feedback_loss_cycles=2, out_dir=tmp_path)
    assert r.summary["transport"] == "canopen"
    assert r.summary["torque_object"] == "per-mille" and r.summary["bus_layout"] == "one-fd"


@pytest.mark.parametrize("name", ["../../x/escaped", "a/b", "/abs/escaped"])
def test_dict_name_is_no_path(tmp_path, name, monkeypatch):
    """The dict is written under a fixed name in the temporary folder: its name, whatever it
    is, never becomes a path (it was: escaped.json outside the folder, FileNotFoundError)."""
    import tempfile
    base = tmp_path / "tmp"
    base.mkdir()
    (tmp_path / "x").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(base))
    d = case("case3")
    d["name"] = name
    try:
        sim.run(d, duration=0.05)
    except sim.ScenarioError as e:
        assert "name" in str(e)  # the reader may refuse the name: a ScenarioError, no OSError
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*.json"))
    assert written == [], written
    assert not os.path.exists("/abs/escaped.json")


@pytest.mark.parametrize("where", ["duration", "dt", "q0"])
def test_non_finite_in_a_dict_names_the_field(where):
    d = case("case3")
    if where == "q0":
        d["q0"][2] = float("nan")
    else:
        d[where] = float("inf")
    with pytest.raises(sim.ScenarioError) as e:
        sim.run(d, duration=0.05)
    field = "q0[2]" if where == "q0" else where
    assert f"scenario dict 'case3': field '{field}'" in str(e.value), str(e.value)
    assert "tmp" not in str(e.value) and "JSON" in str(e.value)


def test_dict_errors_name_the_dict_not_the_temporary_file():
    d = case("case3")
    d["dt"] = 1e-8
    with pytest.raises(sim.ScenarioError) as e:
        sim.run(d, duration=0.05)
    assert str(e.value).startswith("scenario dict 'case3': field 'dt'"), str(e.value)


@pytest.mark.parametrize("duration", [0.0, -1.0, float("nan"), float("inf")])
def test_run_duration_names_the_python_argument(duration):
    with pytest.raises(ValueError) as e:
        sim.run("case3", duration=duration)
    assert str(e.value).startswith("duration"), str(e.value)
    assert "--" not in str(e.value), str(e.value)


def test_run_step_limit_names_the_python_arguments():
    with pytest.raises(ValueError) as e:
        sim.run("case3", duration=1.0, max_steps=10)
    assert str(e.value).startswith("duration 1 s:") and "max_steps raises the limit" in str(e.value), str(e.value)
    assert "--" not in str(e.value)
    for bad in (0, -3, 10**13):
        with pytest.raises(ValueError, match="max_steps: expected a whole number"):
            sim.run("case3", duration=0.05, max_steps=bad)


def test_demo_takes_a_str_as_one_case(tmp_path):
    d = sim.demo("case3", duration=0.05, out_dir=tmp_path)
    assert len(d.runs) == 2 and {r["case"] for r in d.rows} == {"case3"}
    with pytest.raises(TypeError, match="cases"):
        sim.demo([3], duration=0.05, out_dir=tmp_path)


def test_demo_refuses_duplicates_and_bad_options(tmp_path):
    path = sim.scenario_path("case3")
    for kwargs, text in [({"cases": ["case3", "case3"]}, "cases: 'case3' and 'case3' are both scenario"),
                         ({"cases": ["case3", path]}, "their run folders would overwrite each other"),
                         ({"transports": ["foo"]}, "transports: expected direct or canopen, got 'foo'"),
                         ({"transports": ["canopen", "canopen"]}, "transports: 'canopen' twice"),
                         ({"cases": ["case3"], "duration": -1.0}, "duration: expected a number > 0 s")]:
        kwargs.setdefault("duration", 0.05)
        with pytest.raises(ValueError) as e:
            sim.demo(out_dir=tmp_path / "d", **kwargs)
        assert text in str(e.value), (kwargs, str(e.value))
    assert not (tmp_path / "d" / "case3_obs").exists()  # refused before the first run


@pytest.mark.parametrize("option, value", [("window", float("nan")), ("window", -1.0), ("window", 0.0),
                                           ("window", 1e6), ("case_duration", float("nan")),
                                           ("case_duration", 0.0), ("case_duration", float("inf"))])
def test_collision_study_checks_window_and_case_duration(option, value):
    with pytest.raises(ValueError) as e:
        sim.collision_study(count=1, pushes=0, false_alarms=False, **{option: value})
    assert not isinstance(e.value, sim.ScenarioError), str(e.value)
    # The Python argument's name, not the command line's flag.
    assert str(e.value).startswith(option + ":"), str(e.value)


@pytest.mark.parametrize("flag, value", [("--window", "5000"), ("--case-duration", "1e9")])
def test_cli_collisions_checks_window_and_case_duration(tmp_path, flag, value):
    import subprocess
    r = subprocess.run([os.environ["LWRCTL_SIM"], "collisions", "--count", "1", "--pushes", "0", "--no-false-alarms",
                        flag, value,
                        "--out", str(tmp_path / "c")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert flag + ":" in r.stderr, r.stderr
