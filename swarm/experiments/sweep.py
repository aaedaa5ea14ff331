"""Sweeps: a grid of seeded experiment runs from one file, results row by row.

A sweep file (TOML or JSON) names the experiment (``ascent``, :class:`SweepFile`, or
``sim``, :class:`SimSweepFile`) and its grid. A list is an axis of the grid; a scalar is
fixed; ``seeds`` is a range::

    experiment = "ascent"
    algorithm = ["paper", "ours"]
    distance = [1.0, 3.0]
    seeds = { start = 1, count = 100 }

    experiment = "sim"
    mission = ["explore", "leapfrog"]
    bots = 4
    link_dbm = [-80.0, -70.0]
    seeds = { start = 1, count = 20 }

Each point of the grid (a *cell*) times each seed is one run, numbered by its place in
the grid (the ``trial`` column): for ``ascent`` (:class:`SweepRun`) an ascent trial
(:mod:`swarm.experiments.ascent`) of that seed, for ``sim`` (:class:`SimRun`) a whole
mission (:func:`~swarm.experiments.mission.run_mission`, :mod:`swarm.experiments.sweep_sim`)
of that seed. Runs go to an executor
(:class:`swarm.experiments.trials.Executor`): this process, a local process pool, or a
Dask cluster (:mod:`swarm.experiments.cluster`), all driven by the same
:func:`swarm.experiments.trials.run_trials`; each finished run is appended to
``results.csv`` at once, so an interrupted sweep keeps what it finished, and
``--resume`` skips the (cell, seed) pairs already there. :func:`plot_sweep` and
:func:`plot_sim_sweep` (:mod:`swarm.experiments.sweep_plot`) draw the distributions per
cell.

Guaranteed: a run is a pure function of its cell and seed, so the rows do not depend on
the executor, on ``jobs`` or on resuming (they are written in the order runs finish: sort
by ``trial`` to compare two files), but for a sim row's ``wall_s``; a run that fails (it
raised, or the cluster lost it) is a row with its ``error``, and the sweep goes on. A bad
file is one ``ConfigError`` naming the file and the field (a field of the other
experiment is an unknown field), and so is a cell the experiment refuses (an unknown
scene, a leapfrog of 2 bots), before anything runs. Resuming into a ``results.csv`` of
another experiment is refused.

Not guaranteed: a sim cell's ``scene`` path is read from the current directory (as
``sim --scene``), on each worker of a cluster.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, TypeVar

from pydantic import ConfigDict, Field

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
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
from swarm.experiments.mission import MissionConfig, mission_scene
from swarm.experiments.sweep_sim import (
    SIM_CELL_COLUMNS,
    SIM_HEADER,
    SimCell,
    SimResult,
    SimSetup,
    failed_sim_run,
    parse_sim_row,
    run_sim_trial,
    sim_result_row,
)
from swarm.experiments.trials import Executor, run_trials
from swarm.sim.scene import resolve_scene
from swarm.sim.simworld import Fidelity as RadioFidelity

__all__ = [
    "AXES",
    "SIM_AXES",
    "Fidelity",
    "SimRun",
    "SimSweepFile",
    "SweepFile",
    "SweepRun",
    "ascent_config",
    "cell_summaries",
    "load_sweep",
    "mission_config",
    "read_done",
    "read_results",
    "read_sim_results",
    "run_sim_sweep",
    "run_sweep",
    "sim_runs",
    "sweep_runs",
]

Fidelity = Literal["bytes", "frames"]
"""The radio fidelities a sweep may name (a cell's ``fidelity``; :func:`ascent_config`
and :func:`mission_config` pass it on)."""

_Distance = Annotated[float, Field(gt=0)]
_Seed = Annotated[int, Field(ge=0, le=2**32 - 1)]
_Algorithm = Literal["paper", "ours"]


class _Seeds(FileSchema):
    start: _Seed = 1
    count: Annotated[int, Field(ge=1, le=100_000)]


class SweepFile(FileSchema):
    """The schema of an ``ascent`` sweep file (see the module docstring)."""

    experiment: Literal["ascent"]
    algorithm: _Algorithm | list[_Algorithm] = "ours"
    distance: _Distance | list[_Distance] = 1.0
    antenna_gain_dbi: float | list[float] = 0.0
    fidelity: Fidelity | list[Fidelity] = "frames"
    timeout_s: Annotated[float, Field(gt=0)] = 1200.0
    seeds: _Seeds


_Scene = Annotated[str, Field(min_length=1)]
_Bots = Annotated[int, Field(ge=2, le=32)]
_Mission = Literal["explore", "leapfrog"]
_LinkDbm = Annotated[float, Field(ge=-100, le=-30)]
_Hop = Annotated[float, Field(ge=0.3, le=20)]
_Until = Annotated[float, Field(gt=0)]
_MISSION = MissionConfig()


class SimSweepFile(FileSchema):
    """The schema of a ``sim`` sweep file: the options of ``python -m swarm sim``
    (``until`` is its ``--until``, in seconds of sim time), defaults as there."""

    experiment: Literal["sim"]
    scene: _Scene | list[_Scene] = _MISSION.scene
    bots: _Bots | list[_Bots] = _MISSION.bots
    mission: _Mission | list[_Mission] = "explore"
    algorithm: _Algorithm | list[_Algorithm] = "ours"
    link_dbm: _LinkDbm | list[_LinkDbm] = _MISSION.link_dbm
    fidelity: Fidelity | list[Fidelity] = "frames"
    hop_m: _Hop | list[_Hop] = _MISSION.hop_m
    until: _Until | list[_Until] = _MISSION.until_s
    seeds: _Seeds


class _Experiment(FileSchema):
    """Only a sweep file's ``experiment``, to choose the schema."""

    model_config = ConfigDict(extra="ignore", frozen=True, strict=True, allow_inf_nan=False)
    experiment: Literal["ascent", "sim"]


AXES = ("algorithm", "distance", "antenna_gain_dbi", "fidelity")
"""The fields of an ascent sweep file that may be lists (the grid's axes), in column order."""

SIM_AXES = ("scene", "bots", "mission", "algorithm", "link_dbm", "fidelity", "hop_m", "until")
"""The fields of a sim sweep file that may be lists, in column order
(:data:`~swarm.experiments.sweep_sim.SIM_CELL_COLUMNS`)."""

Cell = tuple[str, float, float, str]
"""One point of an ascent grid: (algorithm, distance, antenna_gain_dbi, fidelity)."""


@dataclass(frozen=True, slots=True)
class SweepRun:
    """One run of an ascent sweep: its cell and the ascent trial it is."""

    cell: Cell
    setup: AscentSetup

    @property
    def key(self) -> tuple[Cell, int]:
        return self.cell, self.setup.seed


@dataclass(frozen=True, slots=True)
class SimRun:
    """One run of a sim sweep: its cell and the mission it is."""

    cell: SimCell
    setup: SimSetup

    @property
    def key(self) -> tuple[SimCell, int]:
        return self.cell, self.setup.seed


def load_sweep(path: str | Path) -> SweepFile | SimSweepFile:
    """Read and check a sweep file, of either experiment."""
    experiment = load_file(path, _Experiment, kind="sweep").experiment
    sweep: SweepFile | SimSweepFile
    if experiment == "ascent":
        sweep = load_file(path, SweepFile, kind="sweep")
    else:
        sweep = load_file(path, SimSweepFile, kind="sweep")
    for axis in AXES if isinstance(sweep, SweepFile) else SIM_AXES:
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
    """Every run of an ascent grid, cell by cell, each cell's seeds in order."""
    if not isinstance(sweep, SweepFile):
        raise UsageError(f"sweep_runs takes an ascent sweep, not {type(sweep).__name__}")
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


def sim_runs(sweep: SimSweepFile, source: str = "<sweep>") -> list[SimRun]:
    """Every run of a sim grid, cell by cell, each cell's seeds in order; a cell that
    cannot be a mission (see :func:`mission_config`) is a ``ConfigError``."""
    runs: list[SimRun] = []
    for values in itertools.product(*(_axis(getattr(sweep, axis)) for axis in SIM_AXES)):
        scene, bots, mission, algorithm, link_dbm, fidelity, hop_m, until_s = map(str, values)
        cell: SimCell = (
            scene,
            int(bots),
            mission,
            algorithm,
            float(link_dbm),
            fidelity,
            float(hop_m),
            float(until_s),
        )
        config = mission_config(cell, sweep.seeds.start, source)
        for k in range(sweep.seeds.count):
            seed = sweep.seeds.start + k
            setup = SimSetup(len(runs), seed, dataclasses.replace(config, seed=seed))
            runs.append(SimRun(cell, setup))
    return runs


def mission_config(cell: SimCell, seed: int, source: str = "<sweep>") -> MissionConfig:
    """The mission of ``cell`` and ``seed`` (the one place that maps a sim cell's axes to
    the mission's settings), its scene placed once to find a bad one before running."""
    scene, bots, mission, algorithm, link_dbm, fidelity, hop_m, until_s = cell
    if mission == Mission.LEAPFROG and bots < 3:
        fail(source, "bots", f"leapfrog needs at least 3 bots, got {bots}")
    try:
        config = MissionConfig(
            scene=scene,
            bots=bots,
            mission=Mission(mission),
            algorithm=Algorithm(algorithm),
            seed=seed,
            link_dbm=link_dbm,
            until_s=until_s,
            fidelity=RadioFidelity(fidelity),
            hop_m=hop_m,
        )
    except UsageError as exc:
        raise ConfigError(f"{source}: {exc}") from exc
    try:
        slots = len(resolve_scene(scene).robots)
    except ConfigError as exc:
        fail(source, "scene", str(exc))
    if config.mission is Mission.EXPLORE and slots < bots:
        fail(source, "bots", f"{bots} bots, but the scene {scene} has {slots} start slots")
    try:
        mission_scene(config)
    except ConfigError as exc:
        fail(source, "scene", str(exc))
    return config


_CELL_COLUMNS = ("distance_m", "antenna_gain_dbi", "fidelity")


def _row(run: SweepRun, result: TrialResult) -> list[str]:
    """One line of ``results.csv``: the cell's columns, then the trial's (as ascent's)."""
    _, distance, gain, fidelity = run.cell
    return [f"{distance:g}", f"{gain:g}", fidelity, *result_row(result)]


def _sim_row(run: SimRun, result: SimResult) -> list[str]:
    """One line of a sim sweep's ``results.csv``: the cell's columns (floats exactly, so
    that a resume finds them), then the mission's."""
    scene, bots, mission, algorithm, link_dbm, fidelity, hop_m, until_s = run.cell
    exact = [repr(link_dbm), fidelity, repr(hop_m), repr(until_s)]
    return [scene, str(bots), mission, algorithm, *exact, *sim_result_row(result)]


def _read_rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    try:
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from exc


def _not_a_row(path: Path, line: int) -> ConfigError:
    return ConfigError(f"{path}: line {line}: not a row of a sweep's results")


def read_results(path: Path) -> list[tuple[Cell, TrialResult]]:
    """Every row of an ascent sweep's ``results.csv`` at ``path`` (none if it is absent)."""
    out: list[tuple[Cell, TrialResult]] = []
    for line, row in enumerate(_read_rows(path), start=2):
        try:
            cell: Cell = (
                row["algorithm"],
                float(row["distance_m"]),
                float(row["antenna_gain_dbi"]),
                row["fidelity"],
            )
            result = parse_row(row)
        except (KeyError, TypeError, ValueError):
            raise _not_a_row(path, line) from None
        out.append((cell, result))
    return out


def read_sim_results(path: Path) -> list[tuple[SimCell, SimResult]]:
    """Every row of a sim sweep's ``results.csv`` at ``path`` (none if it is absent)."""
    out: list[tuple[SimCell, SimResult]] = []
    for line, row in enumerate(_read_rows(path), start=2):
        try:
            cell: SimCell = (
                row["scene"],
                int(row["bots"]),
                row["mission"],
                row["algorithm"],
                float(row["link_dbm"]),
                row["fidelity"],
                float(row["hop_m"]),
                float(row["until_s"]),
            )
            result = parse_sim_row(row)
        except (KeyError, TypeError, ValueError):
            raise _not_a_row(path, line) from None
        out.append((cell, result))
    return out


def read_done(path: Path) -> set[tuple[Cell, int]]:
    """The (cell, seed) pairs an ascent ``results.csv`` at ``path`` holds (none if absent)."""
    return {(cell, result.seed) for cell, result in read_results(path)}


D = TypeVar("D")
R = TypeVar("R")


def _append_runs(
    path: Path,
    header: Sequence[str],
    resume: bool,
    executor: Executor,
    trial: Callable[[D], R],
    setups: Sequence[D],
    on_error: Callable[[D, str], R],
    row: Callable[[R], list[str]],
    progress: Callable[[int, int, R], None] | None,
) -> list[R]:
    """Run ``setups``, appending each result's ``row`` to ``path`` as it finishes (a new
    file with ``header``, unless resuming one that has the same header)."""
    fresh = not (resume and path.exists())
    if not fresh:
        _check_header(path, header)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = path.open("w" if fresh else "a", newline="")
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    with handle:
        writer = csv.writer(handle, lineterminator="\n")
        if fresh:
            writer.writerow(header)
            handle.flush()

        def finished(count: int, result: R) -> None:
            writer.writerow(row(result))
            handle.flush()
            if progress is not None:
                progress(count, len(setups), result)

        return run_trials(trial, setups, executor=executor, on_error=on_error, progress=finished)


def _check_header(path: Path, header: Sequence[str]) -> None:
    try:
        with path.open(newline="") as f:
            first = next(csv.reader(f), [])
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from exc
    if first != list(header):
        raise ConfigError(
            f"{path}: its columns are not this sweep's experiment's; "
            "resume into the directory of a sweep of the same experiment"
        )


def run_sweep(
    runs: Sequence[SweepRun],
    out: Path,
    *,
    executor: Executor,
    resume: bool = False,
    progress: Callable[[int, int, TrialResult], None] | None = None,
) -> list[tuple[SweepRun, TrialResult]]:
    """Run the ascent ``runs`` (less those done, with ``resume``) on ``executor``, appending
    rows to ``out/results.csv`` as they finish; return the new (run, result) pairs in grid
    order."""
    path = out / "results.csv"
    done = read_done(path) if resume else set()
    todo = [run for run in runs if run.key not in done]
    by_trial = {run.setup.trial: run for run in todo}

    def row(result: AscentRun) -> list[str]:
        return _row(by_trial[result.result.trial], result.result)

    def note(count: int, total: int, result: AscentRun) -> None:
        if progress is not None:
            progress(count, total, result.result)

    header = [*_CELL_COLUMNS, *HEADER]
    setups = [run.setup for run in todo]
    results = _append_runs(path, header, resume, executor, run_trial, setups, failed_run, row, note)
    return [(run, r.result) for run, r in zip(todo, results, strict=True)]


def run_sim_sweep(
    runs: Sequence[SimRun],
    out: Path,
    *,
    executor: Executor,
    resume: bool = False,
    progress: Callable[[int, int, SimResult], None] | None = None,
) -> list[tuple[SimRun, SimResult]]:
    """:func:`run_sweep` for the missions of a sim sweep."""
    path = out / "results.csv"
    done = {(cell, r.seed) for cell, r in read_sim_results(path)} if resume else set()
    todo = [run for run in runs if run.key not in done]
    by_trial = {run.setup.trial: run for run in todo}

    def row(result: SimResult) -> list[str]:
        return _sim_row(by_trial[result.trial], result)

    header = [*SIM_CELL_COLUMNS, *SIM_HEADER]
    setups = [run.setup for run in todo]
    results = _append_runs(
        path, header, resume, executor, run_sim_trial, setups, failed_sim_run, row, progress
    )
    return list(zip(todo, results, strict=True))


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
