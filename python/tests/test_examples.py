"""The scripts of examples/python run to the end (exit status 0) and print what they promise."""
import os
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR

EXAMPLES = os.path.join(SOURCE_DIR, "examples", "python")


def run(name, *args, cwd):
    env = dict(os.environ)  # the scripts run elsewhere: PYTHONPATH as absolute paths
    env["PYTHONPATH"] = os.pathsep.join(os.path.abspath(p) for p in env.get("PYTHONPATH", "").split(os.pathsep) if p)
    return subprocess.run([sys.executable, os.path.join(EXAMPLES, name), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, check=True).stdout


def test_model_numbers(tmp_path):
    out = run("model_numbers.py", cwd=tmp_path)
    assert "flange   [-0.53774991" in out and "|dM/dt - (C + C^T)|" in out


def test_case2_loop(tmp_path):
    out = run("case2_loop.py", cwd=tmp_path)
    assert "t=0.999 mode=kTasks" in out


def test_scenario_plot(tmp_path):
    out = run("scenario_plot.py", "case3", str(tmp_path / "e.png"), cwd=tmp_path)
    assert (tmp_path / "e.png").stat().st_size > 10000
    assert "'with observer': 'ok'" in out


def test_bus_states(tmp_path):
    out = run("bus_states.py", cwd=tmp_path)
    assert out.count("-> operation enabled") == 7
