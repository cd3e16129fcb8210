"""lwrctl.sim: scenario runs (file, name and dict), the demo table, the collision study,
and that a run releases the GIL."""
import json
import os
import threading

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
    scenario["duration"] = 0.3
    b = sim.run(scenario)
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
    done = threading.Event()
    result = {}

    def worker():
        result["r"] = sim.run("case1", duration=0.5)
        done.set()

    th = threading.Thread(target=worker)
    th.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
        done.wait(0.001)
    th.join()
    assert result["r"].summary["result"]["status"] == "ok"
    assert ticks > 20  # the main thread kept running during the run


def test_demo_table():
    d = sim.demo(cases=["case3"], duration=0.3)
    assert "case3" in d.table.lower() or "case iii" in d.table.lower()
    assert len(d.runs) == 2


def test_collision_study_small():
    s = sim.collision_study(count=2, pushes=0, seed=3, window=0.4, false_alarms=False)
    assert isinstance(s.table, str) and len(s.table) > 0
    assert isinstance(s.data, dict)
