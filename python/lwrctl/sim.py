"""lwrctl.sim: scenarios on the Bullet plant (sim_host, docs/results.md), as numpy.

run() takes a scenario name ("case1"), a file, or a dict in the JSON format of
sim_host/scenarios/*.json, runs sim::run_scenario without the GIL and returns the
summary (summary.json as a dict) and the time series (timeseries.csv as one float64
array per column). demo() is the table of scripts/demo; collision_study() the study of
docs/collisions.md with its table and its per-impact data.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from ._lwrctl import sim as _sim
from ._lwrctl.sim import OutputError, ScenarioError, scenario_path

__all__ = ["run", "RunResult", "demo", "DemoResult", "collision_study", "StudyResult",
           "read_timeseries", "markdown_tables", "scenario_path", "ScenarioError", "OutputError"]


@dataclass
class RunResult:
    """One run: the summary (summary.json) and the time series (timeseries.csv by column)."""
    summary: Dict[str, Any]
    series: Dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        return self.series["t"]


def markdown_tables(text: str) -> List[List[Dict[str, str]]]:
    """The markdown tables of a text (the demo's or the study's table) as rows: one dict per
    row, header cell -> cell text."""
    tables: List[List[Dict[str, str]]] = []
    header: Optional[List[str]] = None
    for line in text.splitlines() + [""]:
        line = line.strip()
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if header is None:
            header = cells
            tables.append([])
        elif all(set(c) <= set("-: ") for c in cells):
            continue
        else:
            tables[-1].append(dict(zip(header, cells)))
    return tables


def read_timeseries(path: Union[str, os.PathLike]) -> Dict[str, np.ndarray]:
    """timeseries.csv of a run as {column: float64 array}."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
    return {name: data[:, i].copy() for i, name in enumerate(header)}


def _scenario_file(scenario, tmp: str) -> str:
    if isinstance(scenario, dict):
        path = os.path.join(tmp, str(scenario.get("name", "scenario")) + ".json")
        with open(path, "w") as f:
            json.dump(scenario, f)
        return path
    return os.fspath(scenario)


def run(scenario: Union[str, os.PathLike, Dict[str, Any]], observer: bool = True,
        duration: Optional[float] = None, out_dir: Optional[Union[str, os.PathLike]] = None,
        transport: str = "direct", torque_object: str = "fine", bus_layout: str = "two-fd",
        drive_fault_at: Optional[float] = None, feedback_loss_at: Optional[float] = None,
        feedback_loss_cycles: int = 0, max_steps: int = 1_000_000) -> RunResult:
    """Runs one scenario (sim::run_scenario; the GIL is released during the run).

    scenario: "case1" / "case2" / "case3" / "impact_link4", a path, or a dict in the same
    JSON format. observer=False is the paper's run without the observer compensation
    (eq. 23-25 without -Lambda^-1 Jbar^#T r). out_dir keeps the run's files (CSV,
    summary.json); else they go to a temporary folder. transport="canopen" runs through the
    in-process CANopen bus (bus.log in out_dir) with torque_object "fine" / "per-mille" and
    bus_layout "two-fd" / "one-fd" / "one-classic"; there drive_fault_at (joint 4's drive
    faults from then on) and feedback_loss_at / feedback_loss_cycles (joint 4's feedback
    PDO lost) inject bus faults (RunOptions of sim_host/include/lwrctl/sim/runner.hpp).
    max_steps bounds the run (RunLimits). Raises ScenarioError (a ValueError naming the
    field) for an invalid scenario.
    """
    with tempfile.TemporaryDirectory(prefix="lwrctl-sim-") as tmp:
        file = _scenario_file(scenario, tmp)
        run_dir = os.fspath(out_dir) if out_dir is not None else os.path.join(tmp, "run")
        summary = json.loads(_sim.run_scenario(file, observer, duration, run_dir, transport,
                                               torque_object, bus_layout, drive_fault_at,
                                               feedback_loss_at, feedback_loss_cycles, max_steps))
        csv = os.path.join(run_dir, "timeseries.csv")
        series = read_timeseries(csv) if os.path.exists(csv) else {}
    return RunResult(summary=summary, series=series)


@dataclass
class DemoResult:
    table: str                   # markdown, as scripts/demo prints it
    runs: List[Dict[str, Any]]   # the summaries, with and without the observer per case

    @property
    def rows(self) -> List[Dict[str, str]]:
        """The table's rows (case, task, interval, RMS errors, ratio) as dicts."""
        tables = markdown_tables(self.table)
        return tables[0] if tables else []


def demo(cases: Sequence[str] = ("case1", "case2", "case3"), duration: Optional[float] = None,
         out_dir: Optional[Union[str, os.PathLike]] = None,
         transports: Sequence[str] = ("direct",)) -> DemoResult:
    """The demo of scripts/demo (sim::run_demo): every case with and without the observer."""
    with tempfile.TemporaryDirectory(prefix="lwrctl-demo-") as tmp:
        d = os.fspath(out_dir) if out_dir is not None else tmp
        table, runs = _sim.run_demo(d, list(cases), duration, list(transports))
    return DemoResult(table=table, runs=[json.loads(r) for r in runs])


@dataclass
class StudyResult:
    table: str             # markdown (docs/collisions.md)
    data: Dict[str, Any]   # every impact and the aggregates (study.json)

    @property
    def tables(self) -> List[List[Dict[str, str]]]:
        """The study's tables (impacts, pushing bodies, false alarms) as rows of dicts."""
        return markdown_tables(self.table)


def collision_study(count: int = 200, pushes: int = 60, seed: int = 1, window: float = 0.8,
                    false_alarms: bool = True, case_duration: float = 15.0,
                    out_dir: Optional[Union[str, os.PathLike]] = None) -> StudyResult:
    """The randomized collision study (sim::run_collision_study, docs/collisions.md)."""
    table, data = _sim.run_collision_study(count, pushes, seed, window, false_alarms, case_duration,
                                           os.fspath(out_dir) if out_dir is not None else "")
    return StudyResult(table=table, data=json.loads(data))
