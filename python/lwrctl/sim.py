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
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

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


def _non_finite(value: Any, where: str) -> Optional[Tuple[str, float]]:
    """The path ("q0[2]") and value of the first NaN or infinity in a scenario dict, or None."""
    if isinstance(value, float) and not np.isfinite(value):
        return where, value
    children: List[Tuple[str, Any]] = []
    if isinstance(value, dict):
        children = [(f"{where}.{k}" if where else str(k), v) for k, v in value.items()]
    elif isinstance(value, (list, tuple)):
        children = [(f"{where}[{i}]", v) for i, v in enumerate(value)]
    for path, v in children:
        found = _non_finite(v, path)
        if found is not None:
            return found
    return None


# A scenario dict is written under this fixed name: its "name" is not yet validated (a
# name with "/" or ".." must not become a path) when the file is written.
_DICT_FILE = "scenario.json"


def _dict_label(scenario: Dict[str, Any]) -> str:
    """How messages name a dict scenario (instead of its temporary file)."""
    name = scenario.get("name")
    return f"scenario dict {name!r}" if isinstance(name, str) else "scenario dict"


def _scenario_file(scenario, tmp: str) -> str:
    if isinstance(scenario, dict):
        try:
            text = json.dumps(scenario, allow_nan=False)
        except ValueError:
            # JSON has no NaN or infinity: the C++ reader would see a syntax error in a
            # temporary file.
            found = _non_finite(scenario, "")
            if found is None:
                raise
            raise ScenarioError(f"{_dict_label(scenario)}: field '{found[0]}': {found[1]!r} is not "
                                "a finite number (JSON has no NaN or infinity)") from None
        path = os.path.join(tmp, _DICT_FILE)
        with open(path, "w") as f:
            f.write(text)
        return path
    return os.fspath(scenario)


def _sequence_of_str(value: Union[str, Sequence[str]], name: str) -> List[str]:
    """A str is one entry (not its characters); else every entry must be a str."""
    if isinstance(value, (str, os.PathLike)):
        return [os.fspath(value)]
    try:
        items = list(value)
    except TypeError:
        raise TypeError(f"{name}: expected a str or a sequence of str, got {type(value).__name__}") from None
    for v in items:
        if not isinstance(v, (str, os.PathLike)):
            raise TypeError(f"{name}: expected a str or a sequence of str, got an entry of type "
                            f"{type(v).__name__}")
    return [os.fspath(v) for v in items]


def run(scenario: Union[str, os.PathLike, Dict[str, Any]], observer: bool = True,
        duration: Optional[float] = None, out_dir: Optional[Union[str, os.PathLike]] = None,
        transport: str = "direct", torque_object: Optional[str] = None,
        bus_layout: Optional[str] = None, drive_fault_at: Optional[float] = None,
        feedback_loss_at: Optional[float] = None, feedback_loss_cycles: Optional[int] = None,
        max_steps: int = 1_000_000) -> RunResult:
    """Runs one scenario (sim::run_scenario; the GIL is released during the run).

    scenario: "case1" / "case2" / "case3" / "impact_link4", a path, or a dict in the same
    JSON format (finite numbers only). observer=False is the paper's run without the observer
    compensation (eq. 23-25 without -Lambda^-1 Jbar^#T r). out_dir keeps the run's files (CSV,
    summary.json); else they go to a temporary folder. transport is "direct" or "canopen":
    "canopen" runs through the in-process CANopen bus (bus.log in out_dir) with torque_object
    "fine" (default) / "per-mille" and bus_layout "two-fd" (default) / "one-fd" /
    "one-classic"; there drive_fault_at (joint 4's drive faults from then on) and
    feedback_loss_at with feedback_loss_cycles (joint 4's feedback PDO lost for that many
    cycles) inject bus faults (RunOptions of sim_host/include/lwrctl/sim/runner.hpp). These
    options need transport="canopen", and a fault time must be > 0 and before the end of the
    run, as `lwrctl-sim run` checks them (sim::apply_run_request): else ValueError naming the
    argument. max_steps bounds the run (RunLimits). Raises ScenarioError (a ValueError naming
    the field) for an invalid scenario.
    """
    with tempfile.TemporaryDirectory(prefix="lwrctl-sim-") as tmp:
        file = _scenario_file(scenario, tmp)
        run_dir = os.fspath(out_dir) if out_dir is not None else os.path.join(tmp, "run")
        try:
            summary = json.loads(_sim.run_scenario(file, observer, duration, run_dir, transport,
                                                   torque_object, bus_layout, drive_fault_at,
                                                   feedback_loss_at, feedback_loss_cycles,
                                                   max_steps))
        except ScenarioError as e:
            if isinstance(scenario, dict) and file in str(e):
                raise ScenarioError(str(e).replace(file, _dict_label(scenario))) from None
            raise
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


def demo(cases: Union[str, Sequence[str]] = ("case1", "case2", "case3"),
         duration: Optional[float] = None, out_dir: Optional[Union[str, os.PathLike]] = None,
         transports: Union[str, Sequence[str]] = ("direct",)) -> DemoResult:
    """The demo of scripts/demo (sim::run_demo): every case with and without the observer.

    cases: scenario names or files (a str is one case); two of one scenario name are refused
    (their folders would overwrite each other). transports: "direct" and/or "canopen".
    """
    case_list = _sequence_of_str(cases, "cases")
    transport_list = _sequence_of_str(transports, "transports")
    with tempfile.TemporaryDirectory(prefix="lwrctl-demo-") as tmp:
        d = os.fspath(out_dir) if out_dir is not None else tmp
        table, runs = _sim.run_demo(d, case_list, duration, transport_list)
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
