"""Seeded trials, run one after the other or on a pool of worker processes.

An experiment is a list of picklable trial descriptions and a picklable top-level function
that runs one trial and returns a picklable result. :func:`run_trials` runs them, in this
process (``jobs=1``) or on ``jobs`` worker processes, and returns the results *in the order
of the descriptions*, whatever order they finished in, calling ``progress`` as each one ends.

Guaranteed: the results do not depend on ``jobs`` (each trial is a pure function of its
description: it builds its own world from its own seed). A trial that raises does not stop
the others: its result is made by ``on_error`` from the description and the error text.

Not guaranteed: the order of the ``progress`` calls, with more than one job.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TypeVar

from swarm.errors import UsageError

__all__ = ["default_jobs", "run_trials"]

D = TypeVar("D")
R = TypeVar("R")


def default_jobs() -> int:
    """One job per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


def run_trials(
    trial: Callable[[D], R],
    setups: Sequence[D],
    *,
    jobs: int = 1,
    on_error: Callable[[D, str], R],
    progress: Callable[[int, R], None] | None = None,
) -> list[R]:
    """``[trial(s) for s in setups]``, on ``jobs`` processes; see the module docstring."""
    if jobs < 1:
        raise UsageError(f"jobs must be at least 1, not {jobs}")
    results: list[R | None] = [None] * len(setups)
    done = 0

    def finish(index: int, result: R) -> None:
        nonlocal done
        results[index] = result
        done += 1
        if progress is not None:
            progress(done, result)

    if jobs == 1 or len(setups) <= 1:
        for index, setup in enumerate(setups):
            finish(index, _guarded(trial, setup, on_error))
        return [r for r in results if r is not None]
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=min(jobs, len(setups)), mp_context=context) as pool:
        futures: dict[Future[R], int] = {
            pool.submit(_guarded, trial, setup, on_error): i for i, setup in enumerate(setups)
        }
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                finish(futures[future], future.result())
    return [r for r in results if r is not None]


def _guarded(trial: Callable[[D], R], setup: D, on_error: Callable[[D, str], R]) -> R:
    try:
        return trial(setup)
    except Exception as exc:  # a failed trial is a result, recorded, and the others go on
        return on_error(setup, f"{type(exc).__name__}: {exc}")
