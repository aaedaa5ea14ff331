"""Sweeps: a grid of seeded experiment runs from one file, results row by row.

A sweep file (TOML or JSON, :class:`SweepFile`) names the experiment and its grid. A
list is an axis of the grid; a scalar is fixed; ``seeds`` is a range::

    experiment = "ascent"
    algorithm = ["paper", "ours"]
    distance = [1.0, 3.0]
    seeds = { start = 1, count = 100 }

Each point of the grid (a *cell*) times each seed is one run (:class:`SweepRun`): an
ascent trial (:mod:`swarm.experiments.ascent`) of that seed, numbered by its place in the
grid (the ``trial`` column). Runs go to an executor
(:class:`swarm.experiments.trials.Executor`): this process, a local process pool, or a
Dask cluster (:mod:`swarm.experiments.cluster`), all driven by the same
:func:`swarm.experiments.trials.run_trials`; each finished run is appended to
``results.csv`` at once, so an interrupted sweep keeps what it finished, and
``--resume`` skips the (cell, seed) pairs already there. :func:`plot_sweep`
(:mod:`swarm.experiments.sweep_plot`) draws the distributions per cell.

Guaranteed: a run is a pure function of its cell and seed, so the rows do not depend on
the executor, on ``jobs`` or on resuming (they are written in the order runs finish: sort
by ``trial`` to compare two files); a run that fails (it raised, or the cluster lost it)
is a row with its ``error``, and the sweep goes on. A bad file is one ``ConfigError``
naming the file and the field.

Not yet: the ``sim`` experiment (refused with a clear error).
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from swarm.behaviour.algorithms import Algorithm
from swarm.config_file import FileSchema, fail, load_file
from swarm.errors import ConfigError, UsageError
from swarm.experiments.ascent import AscentConfig, AscentRun, AscentSetup, failed_run, run_trial
from swarm.experiments.ascent_results import (
    HEADER,
    TrialResult,
    parse_row,
    result_row,
    summarize,
)
from swarm.experiments.trials import Executor, run_trials
from swarm.sim.simworld import Fidelity as RadioFidelity

__all__ = [
    "AXES",
    "Fidelity",
    "SweepFile",
    "SweepRun",
    "ascent_config",
    "cell_summaries",
    "load_sweep",
    "read_done",
    "read_results",
    "run_sweep",
    "sweep_runs",
]

Fidelity = Literal["bytes", "frames"]
"""The radio fidelities a sweep may name (a cell's ``fidelity``; :func:`ascent_config`
passes it on)."""

_Distance = Annotated[float, Field(gt=0)]
_Seed = Annotated[int, Field(ge=0, le=2**32 - 1)]


class _Seeds(FileSchema):
    start: _Seed = 1
    count: Annotated[int, Field(ge=1, le=100_000)]


class SweepFile(FileSchema):
    """The schema of a sweep file (see the module docstring)."""

    experiment: Literal["ascent"]
    algorithm: Literal["paper", "ours"] | list[Literal["paper", "ours"]] = "ours"
    distance: _Distance | list[_Distance] = 1.0
    antenna_gain_dbi: float | list[float] = 0.0
    fidelity: Fidelity | list[Fidelity] = "frames"
    timeout_s: Annotated[float, Field(gt=0)] = 1200.0
    seeds: _Seeds


AXES = ("algorithm", "distance", "antenna_gain_dbi", "fidelity")
"""The fields of a sweep file that may be lists (the grid's axes), in column order."""

Cell = tuple[str, float, float, str]
"""One point of the grid: (algorithm, distance, antenna_gain_dbi, fidelity)."""


@dataclass(frozen=True, slots=True)
class SweepRun:
    """One run of a sweep: its cell and the ascent trial it is."""

    cell: Cell
    setup: AscentSetup

    @property
    def key(self) -> tuple[Cell, int]:
        return self.cell, self.setup.seed


def load_sweep(path: str | Path) -> SweepFile:
    """Read and check a sweep file."""
    sweep = load_file(path, SweepFile, kind="sweep")
    for axis in AXES:
        value = getattr(sweep, axis)
        if isinstance(value, list) and not value:
            fail(str(path), axis, "must not be an empty list")
    last = sweep.seeds.start + sweep.seeds.count - 1
    if last > 2**32 - 1:
        fail(str(path), "seeds", f"runs past the largest seed (start + count - 1 = {last})")
    return sweep


def _axis(value: object) -> list[object]:
    return list(value) if isinstance(value, list) else [value]


def sweep_runs(sweep: SweepFile, source: str = "<sweep>") -> list[SweepRun]:
    """Every run of the grid, cell by cell, each cell's seeds in order."""
    cells = itertools.product(*(_axis(getattr(sweep, axis)) for axis in AXES))
    runs: list[SweepRun] = []
    for algorithm, distance, gain, fidelity in cells:
        cell: Cell = (str(algorithm), float(str(distance)), float(str(gain)), str(fidelity))
        config = ascent_config(sweep, cell, source)
        for k in range(sweep.seeds.count):
            seed = sweep.seeds.start + k
            runs.append(SweepRun(cell, AscentSetup(len(runs), seed, config)))
    return runs


def ascent_config(sweep: SweepFile, cell: Cell, source: str = "<sweep>") -> AscentConfig:
    """The configuration of every ascent trial of ``cell`` (the one place that maps a
    cell's axes, the fidelity among them, to the experiment's settings)."""
    algorithm, distance_m, gain_dbi, fidelity = cell
    try:
        return AscentConfig(
            Algorithm(algorithm),
            distance_m=distance_m,
            timeout_s=sweep.timeout_s,
            antenna_gain_dbi=gain_dbi,
            fidelity=RadioFidelity(fidelity),
        )
    except UsageError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


_CELL_COLUMNS = ("distance_m", "antenna_gain_dbi", "fidelity")


def _row(run: SweepRun, result: TrialResult) -> list[str]:
    """One line of ``results.csv``: the cell's columns, then the trial's (as ascent's)."""
    _, distance, gain, fidelity = run.cell
    return [f"{distance:g}", f"{gain:g}", fidelity, *result_row(result)]


def read_results(path: Path) -> list[tuple[Cell, TrialResult]]:
    """Every row of a sweep's ``results.csv`` at ``path`` (none if it is absent)."""
    if not path.exists():
        return []
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from exc
    out: list[tuple[Cell, TrialResult]] = []
    for line, row in enumerate(rows, start=2):
        try:
            cell: Cell = (
                row["algorithm"],
                float(row["distance_m"]),
                float(row["antenna_gain_dbi"]),
                row["fidelity"],
            )
            result = parse_row(row)
        except (KeyError, TypeError, ValueError):
            raise ConfigError(f"{path}: line {line}: not a row of a sweep's results") from None
        out.append((cell, result))
    return out


def read_done(path: Path) -> set[tuple[Cell, int]]:
    """The (cell, seed) pairs ``results.csv`` at ``path`` already holds (none if absent)."""
    return {(cell, result.seed) for cell, result in read_results(path)}


def run_sweep(
    runs: Sequence[SweepRun],
    out: Path,
    *,
    executor: Executor,
    resume: bool = False,
    progress: Callable[[int, int, TrialResult], None] | None = None,
) -> list[tuple[SweepRun, TrialResult]]:
    """Run ``runs`` (less those done, with ``resume``) on ``executor``, appending rows to
    ``out/results.csv`` as they finish; return the new (run, result) pairs in grid order."""
    path = out / "results.csv"
    done = read_done(path) if resume else set()
    todo = [run for run in runs if run.key not in done]
    try:
        out.mkdir(parents=True, exist_ok=True)
        fresh = not (resume and path.exists())
        handle = path.open("w" if fresh else "a", newline="")
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    with handle:
        writer = csv.writer(handle, lineterminator="\n")
        if fresh:
            writer.writerow([*_CELL_COLUMNS, *HEADER])
            handle.flush()
        by_trial = {run.setup.trial: run for run in todo}

        def finished(count: int, result: AscentRun) -> None:
            writer.writerow(_row(by_trial[result.result.trial], result.result))
            handle.flush()
            if progress is not None:
                progress(count, len(todo), result.result)

        results = run_trials(
            run_trial,
            [run.setup for run in todo],
            executor=executor,
            on_error=failed_run,
            progress=finished,
        )
    return [(run, r.result) for run, r in zip(todo, results, strict=True)]


def cell_summaries(
    pairs: Iterable[tuple[Cell, TrialResult]], timeout_s: float
) -> list[dict[str, object]]:
    """Per cell: runs, success and false-arrival rates, median and p90 time to success
    (a run that did not succeed counts as the timeout), cells in order of appearance."""
    cells: dict[Cell, list[TrialResult]] = {}
    for cell, result in pairs:
        cells.setdefault(cell, []).append(result)
    out: list[dict[str, object]] = []
    for (algorithm, distance_m, gain_dbi, fidelity), results in cells.items():
        summary = summarize(results, timeout_s=timeout_s, distance_m=distance_m, wall_s=0.0)
        out.append(
            {
                "algorithm": algorithm,
                "distance_m": distance_m,
                "antenna_gain_dbi": gain_dbi,
                "fidelity": fidelity,
                "runs": len(results),
                **{key: summary[key] for key in _CELL_SUMMARY},
            }
        )
    return out


_CELL_SUMMARY = ("success_rate", "false_arrival_rate", "median_s", "p90_s", "errors")
"""What a cell's summary takes from :func:`~swarm.experiments.ascent_results.summarize`."""
