"""Sweep throughput: runs per second against jobs, on the local pool and on a LocalCluster.

The runs are those of a sweep of ``--runs`` seeds (1..N) of ``ours`` at 1 m, each a whole
ascent trial (calibration, then the approach; :mod:`swarm.experiments.ascent`), run through
:func:`swarm.experiments.trials.run_trials` as ``python -m swarm sweep`` runs them:

- ``pool``: :class:`~swarm.experiments.trials.Pool` of ``jobs`` processes (1 job is
  :class:`~swarm.experiments.trials.Serial`, in this process); the pool's start-up is timed;
- ``cluster``: a Dask ``LocalCluster`` on loopback of ``jobs`` single-threaded worker
  processes, started before the clock starts (as a cluster is, before a sweep is sent to
  it), reached through :func:`swarm.experiments.cluster.connect` (needs the ``cluster``
  extra).

Prints one JSON line per case, ``{"backend", "jobs", "runs", "wall_s", "runs_per_s",
"same_rows"}``; ``same_rows`` says that the case's rows equal the first case's (they must:
the runs are seeded and pure).

Run: ``.venv/bin/python bench/sweep_scaling.py [--runs 8] [--jobs 1 2]
[--backend pool cluster]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator

from swarm.experiments.ascent import failed_run, run_trial
from swarm.experiments.ascent_results import result_row
from swarm.experiments.sweep import SweepFile, sweep_runs
from swarm.experiments.trials import Executor, local, run_trials


@contextlib.contextmanager
def executor(backend: str, jobs: int) -> Iterator[Executor]:
    if backend == "pool":
        yield local(jobs)
        return
    import distributed

    from swarm.experiments.cluster import connect

    with (
        distributed.LocalCluster(
            n_workers=jobs,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        connect(str(cluster.scheduler_address)) as client,
    ):
        yield client


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--backend", nargs="+", default=["pool", "cluster"])
    args = parser.parse_args()
    sweep = SweepFile.model_validate(
        {"experiment": "ascent", "algorithm": "ours", "seeds": {"count": args.runs}}
    )
    setups = [run.setup for run in sweep_runs(sweep)]
    first: list[list[str]] | None = None
    for backend in args.backend:
        for jobs in args.jobs:
            with executor(backend, jobs) as runner:
                started = time.perf_counter()
                results = run_trials(run_trial, setups, executor=runner, on_error=failed_run)
                wall_s = time.perf_counter() - started
            rows = [result_row(r.result) for r in results]
            first = rows if first is None else first
            line = {
                "backend": backend,
                "jobs": jobs,
                "runs": len(rows),
                "wall_s": round(wall_s, 1),
                "runs_per_s": round(len(rows) / wall_s, 3),
                "same_rows": rows == first,
            }
            print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
