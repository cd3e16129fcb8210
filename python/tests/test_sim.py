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
