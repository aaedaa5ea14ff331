"""Seeded trials, run in this process, on a pool of worker processes, or on a cluster.

An experiment is a list of picklable trial descriptions and a picklable top-level function
that runs one trial and returns a picklable result. An :class:`Executor` runs them and
yields ``(index, result)`` pairs as the trials finish: :class:`Serial` in this process,
:class:`Pool` on local worker processes, and the Dask executor of
:mod:`swarm.experiments.cluster` on a distributed cluster. :func:`run_trials` drives any of
them and returns the results *in the order of the descriptions*, whatever order they
finished in, calling ``progress`` as each one ends; the sweep drives them the same way.

Guaranteed: the results do not depend on the executor or on ``jobs`` (each trial is a pure
function of its description: it builds its own world from its own seed). A trial that
raises does not stop the others: its result is made by ``on_error`` from the description
and the error text. An executor yields each index exactly once.

A worker process of the local pool that dies outright (a crash of the interpreter, not an
exception) breaks the pool: the trials that were running then are run again, each alone on
a fresh worker, and the one that takes its worker down again is a failed result (on a
cluster, Dask's own retries do the same); the others go on. So a trial that crashes its
process runs up to twice, and one whose crash does not repeat gives its result.

Not guaranteed: the order in which trials finish, with more than one job. The local pool
keeps at most ``jobs`` trials submitted, so that it knows which were running.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Protocol, TypeVar

from swarm.errors import UsageError

__all__ = ["Executor", "Pool", "Serial", "default_jobs", "guarded", "local", "run_trials"]

D = TypeVar("D")
R = TypeVar("R")


class Executor(Protocol):
    """Something that runs trials and yields ``(index, result)`` as each one finishes."""

    def map_unordered(
        self, trial: Callable[[D], R], setups: Sequence[D], on_error: Callable[[D, str], R]
    ) -> Iterator[tuple[int, R]]: ...


@dataclass(frozen=True, slots=True)
class Serial:
    """Every trial in this process, one after the other, in order."""

    def map_unordered(
        self, trial: Callable[[D], R], setups: Sequence[D], on_error: Callable[[D, str], R]
    ) -> Iterator[tuple[int, R]]:
        for index, setup in enumerate(setups):
            yield index, guarded(trial, setup, on_error)


@dataclass(frozen=True, slots=True)
class Pool:
    """The trials on ``jobs`` local worker processes (forkserver)."""

    jobs: int

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise UsageError(f"jobs must be at least 1, not {self.jobs}")

    def map_unordered(
        self, trial: Callable[[D], R], setups: Sequence[D], on_error: Callable[[D, str], R]
    ) -> Iterator[tuple[int, R]]:
        todo = list(range(len(setups)))
        while todo:
            suspects = yield from self._run(trial, setups, on_error, todo, self.jobs)
            for index in suspects:  # one of them took its worker down: run each alone
                alone = yield from self._run(trial, setups, on_error, [index], 1)
                if alone:
                    yield index, on_error(setups[index], _DIED)

    @staticmethod
    def _run(
        trial: Callable[[D], R],
        setups: Sequence[D],
        on_error: Callable[[D, str], R],
        todo: list[int],
        jobs: int,
    ) -> Generator[tuple[int, R], None, list[int]]:
        """Run ``todo`` (taking from its front, at most ``jobs`` at a time) on one pool.

        Returns the runs that were in flight when a worker died (the pool is then gone;
        what was never started stays in ``todo``), or none once ``todo`` is done.
        """
        context = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=context) as pool:
            running: dict[Future[R], int] = {}
            try:
                while todo or running:
                    while todo and len(running) < jobs:
                        index = todo.pop(0)
                        running[pool.submit(guarded, trial, setups[index], on_error)] = index
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in finished:
                        index = running.pop(future)
                        try:
                            result = future.result()
                        except BrokenProcessPool:
                            return sorted([index, *running.values()])
                        yield index, result
            finally:
                for future in running:
                    future.cancel()
        return []


_DIED = "the worker process died while running this trial (a crash, not an exception)"


def local(jobs: int) -> Executor:
    """:class:`Serial` for one job, else a :class:`Pool` of ``jobs`` processes."""
    if jobs < 1:
        raise UsageError(f"jobs must be at least 1, not {jobs}")
    return Serial() if jobs == 1 else Pool(jobs)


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
    executor: Executor | None = None,
    on_error: Callable[[D, str], R],
    progress: Callable[[int, R], None] | None = None,
) -> list[R]:
    """``[trial(s) for s in setups]``, on ``executor`` (else :func:`local` of ``jobs``);
    see the module docstring."""
    runner = executor if executor is not None else local(jobs)
    results: list[R | None] = [None] * len(setups)
    done = 0
    for index, result in runner.map_unordered(trial, setups, on_error):
        if results[index] is not None:
            raise UsageError(f"the executor gave trial {index} twice")
        results[index] = result
        done += 1
        if progress is not None:
            progress(done, result)
    if done != len(setups):
        raise UsageError(f"the executor gave {done} results for {len(setups)} trials")
    return [r for r in results if r is not None]


def guarded(trial: Callable[[D], R], setup: D, on_error: Callable[[D, str], R]) -> R:
    """``trial(setup)``, or ``on_error(setup, text)`` if it raises (what the workers run)."""
    try:
        return trial(setup)
    except Exception as exc:  # a failed trial is a result, recorded, and the others go on
        return on_error(setup, f"{type(exc).__name__}: {exc}")
