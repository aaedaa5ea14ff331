"""The ``sim`` experiment of a sweep: one whole mission per run, one row per mission.

A run (:class:`SimSetup`) is one :func:`~swarm.experiments.mission.run_mission` of its
cell's :class:`~swarm.experiments.mission.MissionConfig` and seed; :func:`run_sim_trial`
turns the mission's :func:`~swarm.experiments.mission_summary.summary` into a
:class:`SimResult`: its scalar figures, the protocol violations and the ascents as
counts, and the share of the ascents that succeeded. The columns of a row
(:data:`SIM_HEADER`) follow the cell's (:data:`SIM_CELL_COLUMNS`) in ``results.csv``.

Guaranteed: a result is a pure function of its setup but for ``wall_s`` (the mission's
own guarantee); the row is written with fixed precision (floats to 4 decimals, an
undefined figure, such as the ascents' success share without ascents, left empty), and
:func:`parse_sim_row` reads it back. A run that failed has its ``error`` and empty
figures (its counts 0). :func:`sim_summaries` gives, per cell, the runs, the share that
completed and the medians of five figures over the runs that ran.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from swarm.experiments.ascent_results import percentile
from swarm.experiments.mission import MissionConfig, run_mission
from swarm.experiments.mission_summary import summary

__all__ = [
    "SIM_CELL_COLUMNS",
    "SIM_HEADER",
    "SIM_MEDIANS",
    "SimCell",
    "SimResult",
    "SimSetup",
    "failed_sim_run",
    "parse_sim_row",
    "run_sim_trial",
    "sim_result",
    "sim_result_row",
    "sim_summaries",
]

SimCell = tuple[str, int, str, str, float, str, float, float]
"""One point of a sim grid: (scene, bots, mission, algorithm, link_dbm, fidelity, hop_m,
until_s)."""

SIM_CELL_COLUMNS = (
    "scene",
    "bots",
    "mission",
    "algorithm",
    "link_dbm",
    "fidelity",
    "hop_m",
    "until_s",
)
"""The cell's columns of a sim sweep's ``results.csv``, in :data:`SimCell` order."""


@dataclass(frozen=True, slots=True)
class SimSetup:
    """One run: its number in the grid, its seed, and the mission (of that seed)."""

    trial: int
    seed: int
    config: MissionConfig


@dataclass(frozen=True, slots=True)
class SimResult:
    """One mission's row (``summary.json``'s scalar fields; see the module docstring)."""

    trial: int
    seed: int
    completed: bool = False
    sim_time_s: float = math.nan
    wall_s: float = math.nan
    reach_m: float = math.nan
    ideal_reach_m: float = math.nan
    coverage_ratio: float = math.nan
    connected_fraction: float = math.nan
    swarm_connected_fraction: float = math.nan
    spread_area_m2: float = math.nan
    collisions: int = 0
    commands_submitted: int = 0
    commands_failed: int = 0
    violations: int = 0
    ascents: int = 0
    ascent_success_rate: float = math.nan
    """The share of the ascents that ended within 0.3 m of their target (empty: none)."""
    error: str = ""


SIM_HEADER = tuple(f.name for f in fields(SimResult))
"""The result's columns of a sim sweep's ``results.csv``."""

_FIGURES = (
    "sim_time_s",
    "wall_s",
    "reach_m",
    "ideal_reach_m",
    "coverage_ratio",
    "connected_fraction",
    "swarm_connected_fraction",
    "spread_area_m2",
)
_COUNTS = ("collisions", "commands_submitted", "commands_failed")


def run_sim_trial(setup: SimSetup) -> SimResult:
    """Run the mission; its result (what the workers run)."""
    return sim_result(setup, summary(run_mission(setup.config)))


def sim_result(setup: SimSetup, data: Mapping[str, Any]) -> SimResult:
    """The row of a mission's ``summary`` ``data``."""
    ascents = list(data["ascents"])
    succeeded = sum(1 for a in ascents if a["success"])
    figures = {key: float(data[key]) for key in _FIGURES}
    counts = {key: int(data[key]) for key in _COUNTS}
    return SimResult(
        setup.trial,
        setup.seed,
        completed=bool(data["completed"]),
        sim_time_s=figures["sim_time_s"],
        wall_s=figures["wall_s"],
        reach_m=figures["reach_m"],
        ideal_reach_m=figures["ideal_reach_m"],
        coverage_ratio=figures["coverage_ratio"],
        connected_fraction=figures["connected_fraction"],
        swarm_connected_fraction=figures["swarm_connected_fraction"],
        spread_area_m2=figures["spread_area_m2"],
        collisions=counts["collisions"],
        commands_submitted=counts["commands_submitted"],
        commands_failed=counts["commands_failed"],
        violations=len(data["violations"]),
        ascents=len(ascents),
        ascent_success_rate=succeeded / len(ascents) if ascents else math.nan,
    )


def failed_sim_run(setup: SimSetup, error: str) -> SimResult:
    """The result of a run that failed (``run_trials``' ``on_error``)."""
    return SimResult(setup.trial, setup.seed, error=error)


def sim_result_row(result: SimResult) -> list[str]:
    """A result's cells of ``results.csv``, in :data:`SIM_HEADER` order."""
    return [_text(getattr(result, name)) for name in SIM_HEADER]


def _text(value: object) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.4f}"
    return str(value)


def parse_sim_row(row: Mapping[str, str]) -> SimResult:
    """The result a row (by column name) holds; the inverse of :func:`sim_result_row`.
    Raises ``KeyError`` or ``ValueError`` for a row that is none."""
    values: dict[str, Any] = {}
    for f in fields(SimResult):
        text = row[f.name]
        if f.type == "bool":
            values[f.name] = _flag(text)
        elif f.type == "float":
            values[f.name] = math.nan if text == "" else float(text)
        elif f.type == "int":
            values[f.name] = int(text)
        else:
            values[f.name] = text
    return SimResult(**values)


def _flag(text: str) -> bool:
    if text not in ("0", "1"):
        raise ValueError(f"not a flag: {text!r}")
    return text == "1"


def sim_summaries(pairs: Iterable[tuple[SimCell, SimResult]]) -> list[dict[str, object]]:
    """Per cell, in order of appearance: its axes, the runs, the share that completed,
    the medians over the runs that ran, and how many failed to run."""
    cells: dict[SimCell, list[SimResult]] = {}
    for cell, result in pairs:
        cells.setdefault(cell, []).append(result)
    out: list[dict[str, object]] = []
    for cell, results in cells.items():
        ran = [r for r in results if not r.error]
        entry: dict[str, object] = dict(zip(SIM_CELL_COLUMNS, cell, strict=True))
        entry["runs"] = len(results)
        entry["completed_rate"] = round(sum(r.completed for r in results) / len(results), 4)
        for key in SIM_MEDIANS:
            value = percentile([v for r in ran if not math.isnan(v := getattr(r, key))], 0.5)
            entry[f"median_{key}"] = None if math.isnan(value) else round(value, 4)
        entry["errors"] = len(results) - len(ran)
        out.append(entry)
    return out


SIM_MEDIANS = (
    "coverage_ratio",
    "connected_fraction",
    "sim_time_s",
    "spread_area_m2",
    "reach_m",
)
"""The figures whose median per cell :func:`sim_summaries` gives (``median_<name>``)."""
