"""``distributions.png``: per point of a sweep's grid, how its runs were distributed.

Three panels share the cells along the x axis, labelled by the axes that vary between them.
For an ``ascent`` sweep (:func:`plot_sweep`):

- **time to true success**: a box (quartiles, whiskers at 1.5 IQR) and every run's point,
  over the runs that succeeded (the axis ends a little above the slowest); the note of
  each cell says how many of its runs that is, and a cell without a success says so;
- **final distance**: the same over every run that ran (a failed run has no distance), with
  the 0.3 m success radius;
- **rates**: the shares of success, false arrival and failed runs per cell.

For a ``sim`` sweep (:func:`plot_sim_sweep`), the same box and points of each cell's
**coverage ratio** and **connected fraction** (every run that ran; the note says how many
of the cell's runs that is), and of the **sim time to completion** of the runs that
completed (the note says how many did).

Guaranteed: it is drawn from the rows alone (the points' horizontal jitter is seeded), so
the same rows give the same picture; a sweep whose runs all failed still gets the picture,
its panels saying that no run succeeded or ran. matplotlib is imported only when drawing.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarm.errors import ConfigError
from swarm.experiments.ascent_results import SUCCESS_RADIUS_M, TrialResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from swarm.experiments.sweep import Cell
    from swarm.experiments.sweep_sim import SimCell, SimResult

__all__ = ["cell_labels", "plot_sim_sweep", "plot_sweep", "sim_cell_labels"]

_AXIS_NAMES = ("", "{:g} m", "{:g} dBi", "{}")


def cell_labels(cells: Sequence[Cell]) -> list[str]:
    """A short label per cell, naming only the axes whose values differ between cells
    (the algorithm always)."""
    varying = [k for k in range(4) if k == 0 or len({c[k] for c in cells}) > 1]
    return [" ".join(_format(k, c[k]) for k in varying) for c in cells]


def _format(axis: int, value: object) -> str:
    return str(value) if axis == 0 else _AXIS_NAMES[axis].format(value)


_SIM_AXIS_NAMES = ("{}", "{} bots", "{}", "{}", "{:g} dBm", "{}", "hop {:g} m", "until {:g} s")
_SIM_ALWAYS = (2, 3)
"""The mission and the algorithm, named in every sim cell's label."""


def sim_cell_labels(cells: Sequence[SimCell]) -> list[str]:
    """A short label per sim cell, naming the mission, the algorithm and the other axes
    whose values differ between cells."""
    n = len(_SIM_AXIS_NAMES)
    varying = [k for k in range(n) if k in _SIM_ALWAYS or len({c[k] for c in cells}) > 1]
    return [" ".join(_SIM_AXIS_NAMES[k].format(c[k]) for k in varying) for c in cells]


def plot_sweep(
    out: Path, pairs: Iterable[tuple[Cell, TrialResult]], *, timeout_s: float, title: str
) -> Path:
    """Write the picture of a sweep's rows to ``out`` (PNG, SVG or PDF); return ``out``."""
    from matplotlib.figure import Figure

    cells: dict[Cell, list[TrialResult]] = {}
    for cell, result in pairs:
        cells.setdefault(cell, []).append(result)
    groups = list(cells.values())
    labels = cell_labels(list(cells))
    fig = Figure(figsize=(max(7.5, 1.1 * len(groups) + 2.5), 10.0), layout="constrained")
    time_ax, distance_ax, rate_ax = fig.subplots(3, 1, sharex=True)
    successes = [[r.duration_s for r in g if r.success] for g in groups]
    _spread(time_ax, successes, [len(g) for g in groups], "succeeded")
    top_s = max((max(t) for t in successes if t), default=timeout_s)
    time_ax.set(
        ylabel="time to true success (s)",
        ylim=(0.0, min(top_s * 1.3, timeout_s * 1.05)),
        title=f"Time to true success, of the runs that succeeded (timeout {timeout_s:g} s)",
    )
    distances = [[r.final_distance_m for r in g if not r.error] for g in groups]
    _spread(distance_ax, distances, [len(g) for g in groups], "ran")
    distance_ax.axhline(SUCCESS_RADIUS_M, color="tab:green", ls="--")
    top_m = max((max(d) for d in distances if d), default=1.0)
    distance_ax.set(
        ylabel="final distance (m)",
        ylim=(0.0, max(top_m, SUCCESS_RADIUS_M) * 1.2),
        title=f"Final distance, of the runs that ran (dashed: {SUCCESS_RADIUS_M:g} m success)",
    )
    _rates(rate_ax, groups)
    rate_ax.set_xticks(range(len(groups)), labels, rotation=30 if len(groups) > 6 else 0)
    fig.suptitle(title)
    return _save(fig, out)


def _spread(ax: Axes, values: Sequence[list[float]], runs: Sequence[int], what: str) -> None:
    """A box and the points of each cell's ``values``, and how many of its runs they are."""
    rng = np.random.default_rng(0)
    filled = [(i, v) for i, v in enumerate(values) if v]
    if filled:
        ax.boxplot(
            [v for _, v in filled],
            positions=[i for i, _ in filled],
            widths=0.5,
            showfliers=False,
            medianprops={"color": "tab:red"},
        )
    for i, v in filled:
        ax.plot(i + rng.uniform(-0.15, 0.15, len(v)), v, ".", color="tab:blue", alpha=0.6)
    for i, (v, n) in enumerate(zip(values, runs, strict=True)):
        note = f"{len(v)}/{n} {what}" if v else f"none of {n} {what}"
        ax.text(i, 0.97, note, transform=ax.get_xaxis_transform(), ha="center", va="top")
    ax.set_xlim(-0.6, len(values) - 0.4)
    ax.title.set_fontsize(10)
    ax.grid(axis="y", alpha=0.3)


def _rates(ax: Axes, groups: Sequence[list[TrialResult]]) -> None:
    shares = {
        "success": [sum(r.success for r in g) / len(g) for g in groups],
        "false arrival": [sum(r.false_arrival for r in g) / len(g) for g in groups],
        "failed run": [sum(bool(r.error) for r in g) / len(g) for g in groups],
    }
    colours = ("tab:green", "tab:orange", "tab:grey")
    x = np.arange(len(groups))
    for k, ((name, share), colour) in enumerate(zip(shares.items(), colours, strict=True)):
        ax.bar(x + (k - 1) * 0.25, share, width=0.25, color=colour, label=name)
    ax.set(ylabel="share of runs", ylim=(0.0, 1.05))
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=3, fontsize=8, frameon=False)


def plot_sim_sweep(out: Path, pairs: Iterable[tuple[SimCell, SimResult]], *, title: str) -> Path:
    """Write the picture of a sim sweep's rows to ``out`` (PNG, SVG or PDF); return ``out``."""
    from matplotlib.figure import Figure

    cells: dict[SimCell, list[SimResult]] = {}
    for cell, result in pairs:
        cells.setdefault(cell, []).append(result)
    groups = list(cells.values())
    runs = [len(g) for g in groups]
    fig = Figure(figsize=(max(7.5, 1.1 * len(groups) + 2.5), 10.0), layout="constrained")
    coverage_ax, connected_ax, time_ax = fig.subplots(3, 1, sharex=True)
    coverage = [[r.coverage_ratio for r in g if not r.error] for g in groups]
    _spread(coverage_ax, coverage, runs, "ran")
    top = max((max(v) for v in coverage if v), default=1.0)
    coverage_ax.set(
        ylabel="coverage ratio",
        ylim=(0.0, max(top, 1.0) * 1.15),
        title="Coverage ratio (reach / ideal reach), of the runs that ran",
    )
    connected = [[r.connected_fraction for r in g if not r.error] for g in groups]
    _spread(connected_ax, connected, runs, "ran")
    connected_ax.set(
        ylabel="connected fraction",
        ylim=(0.0, 1.15),
        title="Share of sim time every bot was joined to the anchor, of the runs that ran",
    )
    times = [[r.sim_time_s for r in g if r.completed] for g in groups]
    _spread(time_ax, times, runs, "completed")
    top_s = max((max(v) for v in times if v), default=1.0)
    time_ax.set(
        ylabel="sim time (s)",
        ylim=(0.0, top_s * 1.3),
        title="Sim time to completion, of the runs that completed",
    )
    labels = sim_cell_labels(list(cells))
    time_ax.set_xticks(range(len(groups)), labels, rotation=30 if len(groups) > 4 else 0)
    fig.suptitle(title)
    return _save(fig, out)


def _save(fig: Figure, out: Path) -> Path:
    try:
        fig.savefig(out, dpi=90)
    except OSError as exc:
        raise ConfigError(f"cannot write {out}: {exc.strerror or exc}") from exc
    return out
