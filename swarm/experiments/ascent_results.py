"""The results of the ``ascent`` experiment: one row per trial, the summary, the files.

A trial either ends with the walker's own arrival report or at the timeout. It is judged by
the true distance between the robots' centres at its end, never by the walker's RSSI test:

- ``success``: the walker reported arrival and ended within ``success_radius_m`` (0.3 m);
- ``false_arrival``: it reported arrival farther away;
- a trial without a report is a timeout.

Summary statistics (:func:`summarize`), for ``trials`` trials with a timeout ``T``:

- ``median_s``, ``p90_s``: the time to *true* success; a trial that did not succeed counts
  as ``T``, so they are ``T`` when fewer than half (a tenth) of the trials succeeded;
- ``median_reported_s``: the time to the walker's own report, right or wrong; a trial
  without a report counts as ``T`` (this is what the seed paper measured);
- ``reported_rate``, ``success_rate``, ``false_arrival_rate``, ``timeout_rate``.

Guaranteed: the files are written from the results alone, with fixed precision, so the
same results give byte-identical ``results.csv`` and summary JSON (``wall_s`` aside).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarm.errors import ConfigError

__all__ = [
    "HEADER",
    "SUCCESS_RADIUS_M",
    "TrialResult",
    "parse_row",
    "percentile",
    "result_row",
    "results_csv",
    "summarize",
    "write_results",
]

SUCCESS_RADIUS_M = 0.3
"""A reported arrival this close to the target (centres) is a success."""

HEADER = (
    "trial",
    "seed",
    "algorithm",
    "duration_s",
    "reported_arrival",
    "final_distance_m",
    "success",
    "false_arrival",
    "path_length_m",
    "collisions",
    "error",
)
"""The columns of ``results.csv``."""


@dataclass(frozen=True, slots=True)
class TrialResult:
    """One trial: how long it ran, whether the walker reported arrival, where it ended.

    ``duration_s`` is the time of the walker's report, or the timeout without one.
    ``error`` is set (and the rest is empty) when the trial itself failed to run.
    """

    trial: int
    seed: int
    algorithm: str
    duration_s: float
    reported_arrival: bool
    final_distance_m: float
    path_length_m: float
    collisions: int
    error: str = ""

    @property
    def success(self) -> bool:
        return self.reported_arrival and self.final_distance_m <= SUCCESS_RADIUS_M

    @property
    def false_arrival(self) -> bool:
        return self.reported_arrival and self.final_distance_m > SUCCESS_RADIUS_M

    @classmethod
    def failed(cls, trial: int, seed: int, algorithm: str, error: str) -> TrialResult:
        return cls(trial, seed, algorithm, math.nan, False, math.nan, math.nan, 0, error)


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values``, linearly interpolated; NaN if empty."""
    if not values:
        return math.nan
    return float(np.quantile(np.asarray(values, dtype=np.float64), q))


def summarize(
    results: Sequence[TrialResult], *, timeout_s: float, distance_m: float, wall_s: float
) -> dict[str, object]:
    """The summary object ``ascent --json`` prints (fields in the module docstring)."""
    if not results:
        raise ConfigError("no trials to summarize")
    n = len(results)
    ran = [r for r in results if not r.error]
    to_success = [r.duration_s if r.success else timeout_s for r in results]
    to_report = [r.duration_s if r.reported_arrival else timeout_s for r in results]
    return {
        "algorithm": results[0].algorithm,
        "trials": n,
        "distance_m": distance_m,
        "median_s": _round(percentile(to_success, 0.5)),
        "p90_s": _round(percentile(to_success, 0.9)),
        "median_reported_s": _round(percentile(to_report, 0.5)),
        "reported_rate": _round(sum(r.reported_arrival for r in results) / n),
        "success_rate": _round(sum(r.success for r in results) / n),
        "false_arrival_rate": _round(sum(r.false_arrival for r in results) / n),
        "timeout_rate": _round(sum(not r.reported_arrival for r in ran) / n),
        "errors": n - len(ran),
        "median_final_distance_m": _round(percentile([r.final_distance_m for r in ran], 0.5)),
        "wall_s": round(wall_s, 1),
    }


def _round(value: float) -> float | None:
    return None if math.isnan(value) else round(value, 4)


def _cell(value: float) -> str:
    return "" if math.isnan(value) else f"{value:.4f}"


def result_row(r: TrialResult) -> list[str]:
    """One trial's cells of ``results.csv``, in :data:`HEADER` order."""
    return [
        str(r.trial),
        str(r.seed),
        r.algorithm,
        _cell(r.duration_s),
        str(int(r.reported_arrival)),
        _cell(r.final_distance_m),
        str(int(r.success)),
        str(int(r.false_arrival)),
        _cell(r.path_length_m),
        str(r.collisions),
        r.error,
    ]


def parse_row(row: Mapping[str, str]) -> TrialResult:
    """The trial a ``results.csv`` row (by column name) holds; the inverse of
    :func:`result_row`. Raises ``KeyError`` or ``ValueError`` for a row that is none."""
    return TrialResult(
        trial=int(row["trial"]),
        seed=int(row["seed"]),
        algorithm=row["algorithm"],
        duration_s=_number(row["duration_s"]),
        reported_arrival=row["reported_arrival"] == "1",
        final_distance_m=_number(row["final_distance_m"]),
        path_length_m=_number(row["path_length_m"]),
        collisions=int(row["collisions"]),
        error=row["error"],
    )


def _number(text: str) -> float:
    return math.nan if text == "" else float(text)


def results_csv(results: Sequence[TrialResult]) -> str:
    """``results.csv``: one row per trial, in trial order."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(HEADER)
    for r in sorted(results, key=lambda r: r.trial):
        writer.writerow(result_row(r))
    return out.getvalue()


def write_results(out_dir: Path, results: Sequence[TrialResult]) -> Path:
    """Write ``out_dir/results.csv``; return its path."""
    path = out_dir / "results.csv"
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(results_csv(results))
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    return path
