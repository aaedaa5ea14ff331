"""The RSSI survey: the paper's RSSI-versus-distance experiment (§III.A, Fig. 3).

One transmitter beacons; one receiver stops at a series of distances from it, first
stepping toward it and then away, and at each stop takes ``samples`` consecutive
readings from that sender. The station that does the physical part (a simulated
world, or two real radios and an operator) is behind :class:`SurveyStation`; this
module plans the stops, runs them, and writes the results:

- ``survey.csv``: ``distance_m,direction,max,min,mean,median,mode,std``, one row per
  stop, ``direction`` being ``approach``, ``away`` or ``stationary``;
- ``readings.csv``: ``distance_m,direction,reading_index,rssi_dbm,t_s``, every reading
  in time order;
- ``survey.png``: max, mean and min against distance, as in Fig. 3.

Guaranteed: the files are written only from readings the station returned; a stop
whose window timed out is recorded with the readings it got and reported, never
padded. Numbers are written with fixed precision, so the same readings give
byte-identical files. :func:`linearity` quantifies the paper's finding (the maximum
of 30 is roughly linear in distance up to 1.5 m and noisy beyond).
"""

from __future__ import annotations

import csv
import enum
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from swarm.actors.sampler import Window
from swarm.errors import ConfigError
from swarm.rssi.stats import WindowStats

__all__ = [
    "Direction",
    "Linearity",
    "Stop",
    "StopResult",
    "SurveyPlan",
    "SurveyStation",
    "format_table",
    "linearity",
    "plot_survey",
    "run_survey",
    "write_outputs",
]


class Direction(enum.Enum):
    APPROACH = "approach"
    AWAY = "away"
    STATIONARY = "stationary"


@dataclass(frozen=True, slots=True)
class Stop:
    distance_m: float
    direction: Direction


@dataclass(frozen=True, slots=True)
class SurveyPlan:
    """Which stops to make and how many readings to take at each."""

    from_m: float = 0.2
    to_m: float = 2.0
    step_m: float = 0.2
    samples: int = 30
    stationary_m: float | None = None
    windows: int = 1

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ConfigError(f"--samples must be at least 1, got {self.samples}")
        if self.stationary_m is not None:
            if not self.stationary_m > 0:
                raise ConfigError(f"--stationary must be a distance > 0, got {self.stationary_m}")
            if self.windows < 1:
                raise ConfigError(f"--windows must be at least 1, got {self.windows}")
            return
        if not 0 < self.from_m < self.to_m:
            raise ConfigError(f"need 0 < --from < --to, got {self.from_m} and {self.to_m}")
        if not 0 < self.step_m <= self.to_m - self.from_m:
            raise ConfigError(
                f"--step must be > 0 and at most --to minus --from, got {self.step_m}"
            )

    def stops(self) -> list[Stop]:
        """Approach from the far end to the near end, then away back out."""
        if self.stationary_m is not None:
            return [Stop(self.stationary_m, Direction.STATIONARY)] * self.windows
        count = math.floor((self.to_m - self.from_m) / self.step_m + 1e-9) + 1
        distances = [round(self.from_m + i * self.step_m, 6) for i in range(count)]
        approach = [Stop(d, Direction.APPROACH) for d in reversed(distances)]
        away = [Stop(d, Direction.AWAY) for d in distances]
        return approach + away


class SurveyStation(Protocol):
    """The physical side of a survey: a receiver that can be put at a distance."""

    async def move_to(self, distance_m: float) -> None:
        """Put the receiver ``distance_m`` from the transmitter and let it settle."""
        ...

    async def window(self, samples: int) -> Window:
        """Take ``samples`` consecutive fresh readings from the transmitter."""
        ...


@dataclass(frozen=True, slots=True)
class StopResult:
    stop: Stop
    window: Window

    @property
    def stats(self) -> WindowStats | None:
        return self.window.stats() if self.window.readings else None


async def run_survey(
    plan: SurveyPlan,
    station: SurveyStation,
    progress: Callable[[int, int, StopResult], None] | None = None,
) -> list[StopResult]:
    """Make every stop of ``plan`` in order; call ``progress(done, total, result)``."""
    stops = plan.stops()
    results = []
    for i, stop in enumerate(stops, start=1):
        await station.move_to(stop.distance_m)
        result = StopResult(stop, await station.window(plan.samples))
        results.append(result)
        if progress is not None:
            progress(i, len(stops), result)
    return results


_SUMMARY_HEADER = ["distance_m", "direction", "max", "min", "mean", "median", "mode", "std"]
_READINGS_HEADER = ["distance_m", "direction", "reading_index", "rssi_dbm", "t_s"]


def _summary_csv(results: Sequence[StopResult]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(_SUMMARY_HEADER)
    for r in results:
        s = r.stats
        cells = (
            ["", "", "", "", "", ""]
            if s is None
            else [s.max, s.min, f"{s.mean:.3f}", f"{s.median:.1f}", s.mode, f"{s.std:.3f}"]
        )
        writer.writerow([f"{r.stop.distance_m:.3f}", r.stop.direction.value, *cells])
    return out.getvalue()


def _readings_csv(results: Sequence[StopResult]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(_READINGS_HEADER)
    for r in results:
        for i, (dbm, t) in enumerate(zip(r.window.readings, r.window.times_s, strict=True)):
            writer.writerow(
                [f"{r.stop.distance_m:.3f}", r.stop.direction.value, i, dbm, f"{t:.4f}"]
            )
    return out.getvalue()


def write_outputs(out_dir: Path, results: Sequence[StopResult]) -> list[Path]:
    """Write ``survey.csv``, ``readings.csv`` and ``survey.png`` into ``out_dir``."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = [out_dir / "survey.csv", out_dir / "readings.csv", out_dir / "survey.png"]
        paths[0].write_text(_summary_csv(results))
        paths[1].write_text(_readings_csv(results))
    except OSError as exc:
        raise ConfigError(f"cannot write survey results to {out_dir}: {exc.strerror}") from exc
    plot_survey(results, paths[2])
    return paths


def plot_survey(results: Sequence[StopResult], path: Path) -> None:
    """Max, mean and min of each stop against distance (the paper's Fig. 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    styles = {Direction.APPROACH: "-", Direction.AWAY: "--", Direction.STATIONARY: ":"}
    for direction in Direction:
        rows = [r for r in results if r.stop.direction is direction and r.stats is not None]
        if not rows:
            continue
        rows.sort(key=lambda r: r.stop.distance_m)
        d = [r.stop.distance_m for r in rows]
        for value, colour, label in (
            ("max", "C3", "max"),
            ("mean", "C0", "mean"),
            ("min", "C2", "min"),
        ):
            ys = [getattr(r.stats, value) for r in rows]
            ax.plot(
                d,
                ys,
                styles[direction],
                color=colour,
                marker="o",
                ms=3,
                label=f"{label} ({direction.value})",
            )
    ax.axvline(1.5, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("distance between transmitter and receiver (m)")
    ax.set_ylabel("RSSI (dBm)")
    ax.set_title("RSSI against distance, 30 readings per stop")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None, "Creation Time": None})
    plt.close(fig)


@dataclass(frozen=True, slots=True)
class Linearity:
    """Fit of the max of each window against distance, near and far."""

    slope_db_per_m: float
    r_squared_near: float
    residual_std_near_db: float
    residual_std_far_db: float
    split_m: float


def linearity(results: Sequence[StopResult], split_m: float = 1.5) -> Linearity:
    """Least-squares line of max RSSI on distance up to ``split_m``; residuals beyond."""
    pts = [(r.stop.distance_m, float(r.stats.max)) for r in results if r.stats is not None]
    near = [(d, y) for d, y in pts if d <= split_m + 1e-9]
    far = [(d, y) for d, y in pts if d > split_m + 1e-9]
    if len(near) < 3:
        raise ConfigError("linearity needs at least three stops up to the split distance")
    n = len(near)
    mx = sum(d for d, _ in near) / n
    my = sum(y for _, y in near) / n
    sxx = sum((d - mx) ** 2 for d, _ in near)
    slope = sum((d - mx) * (y - my) for d, y in near) / sxx
    icept = my - slope * mx
    resid_near = [y - (icept + slope * d) for d, y in near]
    ss_tot = sum((y - my) ** 2 for _, y in near)
    r2 = 1.0 - sum(e * e for e in resid_near) / ss_tot if ss_tot > 0 else 0.0
    resid_far = [y - (icept + slope * d) for d, y in far]
    return Linearity(slope, r2, _rms(resid_near), _rms(resid_far), split_m)


def _rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else float("nan")


def format_table(results: Sequence[StopResult]) -> str:
    """A fixed-width table of each stop's statistics."""
    lines = [
        f"{'distance':>8} {'direction':>10} {'max':>5} {'min':>5} {'mean':>7} "
        f"{'median':>7} {'mode':>5} {'std':>6}  n"
    ]
    for r in results:
        s = r.stats
        head = f"{r.stop.distance_m:>7.2f}m {r.stop.direction.value:>10}"
        if s is None:
            lines.append(f"{head}   (no readings: the transmitter was not heard)")
            continue
        flag = "" if r.window.complete else "  (timed out)"
        lines.append(
            f"{head} {s.max:>5} {s.min:>5} {s.mean:>7.1f} {s.median:>7.1f} {s.mode:>5} "
            f"{s.std:>6.2f}  {s.count}{flag}"
        )
    return "\n".join(lines)
