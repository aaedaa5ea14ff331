"""``python -m swarm sweep``: a grid of seeded experiment runs from one file."""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator, Sized
from pathlib import Path
from typing import Any

from swarm.cli.argtypes import integer_in, non_empty_path
from swarm.cli.console import Column, Table, print_table, progress
from swarm.cli.outputs import check_writable
from swarm.errors import ConfigError
from swarm.experiments.ascent_results import TrialResult
from swarm.experiments.sweep import (
    SimSweepFile,
    cell_summaries,
    load_sweep,
    read_results,
    read_sim_results,
    run_sim_sweep,
    run_sweep,
    sim_runs,
    sweep_runs,
)
from swarm.experiments.sweep_plot import plot_sim_sweep, plot_sweep, sim_cell_labels
from swarm.experiments.sweep_sim import SIM_CELL_COLUMNS, SimCell, SimResult, sim_summaries
from swarm.experiments.trials import Executor, default_jobs, local

__all__ = ["register", "run"]

_DESCRIPTION = """\
Run every point of a grid of experiment settings over a range of seeds, on a pool of
worker processes or on a Dask cluster. The sweep file (TOML or JSON) names the experiment
and its grid: a list is an axis, a scalar is fixed, seeds is a range. For example:

    experiment = "ascent"
    algorithm = ["paper", "ours"]
    distance = [1.0, 3.0]
    antenna_gain_dbi = 0.0
    timeout_s = 1200.0
    seeds = { start = 1, count = 100 }

Each run is one ascent trial (see `ascent --help`). Its row goes to DIR/results.csv
as soon as it finishes, so an interrupted sweep keeps its finished runs, and --resume
skips the runs already there. At the end it prints, per point of the grid, the runs,
the success and false-arrival rates and the median and 90th percentile time to true
success, and writes them to DIR/summary.json (--json prints them), and draws the
distributions per point (time to true success, final distance, rates) in
DIR/distributions.png. The same file gives the same rows, whatever --jobs or --cluster
and however often it was resumed (in the order the runs finished).

--cluster tcp://HOST:8786 sends the runs to a running Dask scheduler instead of the local
pool (`pip install 'swarm[cluster]'`; start it with `dask scheduler`, and on each machine
`dask worker tcp://HOST:8786`, with swarm installed at the same version).

fidelity = "frames" (the default) or "bytes" sets how the radios are simulated, and a
list of both compares them.

experiment = "sim" runs whole missions (see `sim --help`) instead; its axes are the sim
command's options, each a scalar or a list (until is --until, in s of sim time):

    experiment = "sim"
    scene = "corridor"
    bots = [3, 4]
    mission = ["explore", "leapfrog"]
    algorithm = ["paper", "ours"]
    link_dbm = -80.0
    fidelity = "frames"
    hop_m = 1.0
    until = 7200.0
    seeds = { start = 1, count = 20 }

Each run is one mission; its row in DIR/results.csv is the cell's columns, then the
mission's figures of its summary.json (completed, sim_time_s, wall_s, reach_m,
ideal_reach_m, coverage_ratio, connected_fraction, swarm_connected_fraction,
spread_area_m2, collisions, commands_submitted, commands_failed, violations and ascents
as counts, ascent_success_rate) and error. It prints per point of the grid the runs, the
share that completed and the medians of coverage ratio, connected fraction, sim time,
spread area and reach, and DIR/distributions.png draws coverage ratio, connected
fraction and sim time to completion per point. Rows are the same whatever --jobs,
--cluster or --resume, but for wall_s.
"""


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "sweep",
        help="run a grid of seeded experiments from a sweep file, on a process pool or a cluster",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add("file", type=non_empty_path, metavar="SWEEP", help="the sweep file (.toml or .json)")
    add(
        "--out",
        type=non_empty_path,
        default=Path("out/sweep"),
        metavar="DIR",
        help="output directory (default: out/sweep)",
    )
    add(
        "--jobs",
        type=integer_in(1, 512),
        default=None,
        help="worker processes of the local pool (default: one per core)",
    )
    add("--resume", action="store_true", help="skip the runs DIR/results.csv already holds")
    add(
        "--cluster",
        metavar="URL",
        default=None,
        help="run on the Dask scheduler at tcp://HOST:PORT instead of the local pool",
    )
    add("--json", action="store_true", help="print the per-cell summary as JSON")
    parser.set_defaults(func=run)


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator[Executor]:
    if args.cluster is None:
        yield local(args.jobs if args.jobs is not None else default_jobs())
        return
    if args.jobs is not None:
        raise ConfigError("--jobs: the cluster's workers set the parallelism; drop --jobs")
    from swarm.experiments.cluster import check_address, connect

    check_address(args.cluster)
    with connect(args.cluster, quiet=True) as cluster:
        yield cluster


def run(args: argparse.Namespace) -> int:
    sweep = load_sweep(args.file)
    out: Path = args.out
    if isinstance(sweep, SimSweepFile):
        return _run_sim(args, sweep, out)
    runs = sweep_runs(sweep, str(args.file))
    check_writable("--out", [out / "summary.json", out / "distributions.png"])
    started = time.perf_counter()
    with _executor(args) as executor, progress("sweep: runs", len(runs)) as bar:

        def note(count: int, total: int, result: TrialResult) -> None:
            verdict = "error" if result.error else "success" if result.success else "no success"
            bar.update(
                len(runs) - total + count, f"seed {result.seed} {result.algorithm}: {verdict}"
            )

        new = run_sweep(runs, out, executor=executor, resume=args.resume, progress=note)
    cells = {run.cell for run in runs}
    rows = [(c, r) for c, r in read_results(out / "results.csv") if c in cells]
    summaries = cell_summaries(rows, sweep.timeout_s)
    title = f"sweep {Path(args.file).name}: {len(rows)} runs"
    picture = plot_sweep(out / "distributions.png", rows, timeout_s=sweep.timeout_s, title=title)
    payload = _payload(rows, new, started, summaries)
    return _report(args, out, payload, _table(summaries), picture)


def _run_sim(args: argparse.Namespace, sweep: SimSweepFile, out: Path) -> int:
    runs = sim_runs(sweep, str(args.file))
    check_writable("--out", [out / "summary.json", out / "distributions.png"])
    started = time.perf_counter()
    with _executor(args) as executor, progress("sweep: missions", len(runs)) as bar:
        by_trial = {run.setup.trial: run for run in runs}

        def note(count: int, total: int, result: SimResult) -> None:
            config = by_trial[result.trial].setup.config
            verdict = (
                "error" if result.error else "completed" if result.completed else "not completed"
            )
            what = f"{config.mission.value} {config.algorithm.value} {config.bots} bots"
            bar.update(len(runs) - total + count, f"seed {result.seed} {what}: {verdict}")

        new = run_sim_sweep(runs, out, executor=executor, resume=args.resume, progress=note)
    cells = {run.cell for run in runs}
    rows = [(c, r) for c, r in read_sim_results(out / "results.csv") if c in cells]
    summaries = sim_summaries(rows)
    title = f"sweep {Path(args.file).name}: {len(rows)} missions"
    picture = plot_sim_sweep(out / "distributions.png", rows, title=title)
    payload = _payload(rows, new, started, summaries)
    return _report(args, out, payload, _sim_table(summaries), picture)


def _payload(
    rows: Sized, new: Sized, started: float, summaries: list[dict[str, object]]
) -> dict[str, object]:
    return {
        "runs": len(rows),
        "new_runs": len(new),
        "wall_s": round(time.perf_counter() - started, 1),
        "cells": summaries,
    }


def _report(
    args: argparse.Namespace, out: Path, payload: dict[str, object], table: Table, picture: Path
) -> int:
    path = out / "summary.json"
    try:
        path.write_text(json.dumps(payload, indent=1) + "\n")
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    if args.json:
        print(json.dumps(payload))
    else:
        print_table(table)
        print(f"wrote {out / 'results.csv'}, {path} and {picture}")
    return 0


_SIM_COLUMNS = (
    ("runs", "runs"),
    ("completed_rate", "completed"),
    ("median_coverage_ratio", "coverage"),
    ("median_connected_fraction", "connected"),
    ("median_sim_time_s", "sim_time_s"),
    ("median_spread_area_m2", "spread_m2"),
    ("median_reach_m", "reach_m"),
    ("errors", "errors"),
)


def _sim_table(cells: list[dict[str, object]]) -> Table:
    labels = sim_cell_labels([_sim_cell(c) for c in cells])
    rows = tuple(
        (label, *(_cell(c[key], key) for key, _ in _SIM_COLUMNS))
        for label, c in zip(labels, cells, strict=True)
    )
    columns = (Column("cell", "left"), *(Column(header) for _, header in _SIM_COLUMNS))
    notes = ("coverage, connected, sim_time_s, spread_m2, reach_m: medians over the runs that ran",)
    return Table(columns, rows, title="sweep: per point of the grid", notes=notes)


def _sim_cell(summary: dict[str, object]) -> SimCell:
    scene, bots, mission, algorithm, link_dbm, fidelity, hop_m, until_s = (
        summary[key] for key in SIM_CELL_COLUMNS
    )
    return (
        str(scene),
        int(str(bots)),
        str(mission),
        str(algorithm),
        float(str(link_dbm)),
        str(fidelity),
        float(str(hop_m)),
        float(str(until_s)),
    )


def _table(cells: list[dict[str, object]]) -> Table:
    columns = ["algorithm", "distance_m", "antenna_gain_dbi", "runs", "success_rate"]
    columns += ["false_arrival_rate", "median_s", "p90_s", "errors"]
    rows = tuple(tuple(_cell(c[k], k) for k in columns) for c in cells)
    return Table(tuple(Column(k) for k in columns), rows, title="sweep: per point of the grid")


def _cell(value: object, key: str) -> str:
    if value is None:
        return "n/a"
    if key.endswith("_rate") and isinstance(value, float):
        return f"{value:.0%}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
