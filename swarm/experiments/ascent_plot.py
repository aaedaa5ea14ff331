"""``ascent.png``: how long the trials took, and a few walkers' paths over the RSSI field.

The left panel is the empirical distribution of the time to the walker's own arrival
report (right or wrong) and of the time to true success, over all trials; trials that
never got there end the curves below 1. The other panels each show one traced trial:
the target's static RSSI field (what a receiver at rest would read on average, before
fading), the walker's true path from its start (circle) to its end (cross), and the
0.3 m success circle.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarm.errors import ConfigError
from swarm.experiments.ascent import AscentRun
from swarm.experiments.ascent_results import SUCCESS_RADIUS_M

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.image import AxesImage

__all__ = ["plot_ascent"]

_VMIN_DBM, _VMAX_DBM = -85.0, -25.0


def plot_ascent(
    out: Path, runs: Sequence[AscentRun], *, title: str, timeout_s: float, traces: int = 3
) -> None:
    """Write the picture of ``runs`` to ``out`` (PNG, SVG or PDF)."""
    from matplotlib.figure import Figure

    traced = [run for run in runs if run.trace is not None][:traces]
    fig = Figure(figsize=(5.2 + 4.4 * len(traced), 4.6), layout="constrained")
    axes = fig.subplots(1, 1 + len(traced), squeeze=False)[0]
    _durations(axes[0], runs, timeout_s)
    image = None
    for ax, run in zip(axes[1:], traced, strict=False):
        image = _trajectory(ax, run)
    if image is not None:
        fig.colorbar(image, ax=list(axes[1:]), shrink=0.85, label="static RSSI of the target (dBm)")
    fig.suptitle(title)
    try:
        fig.savefig(out, dpi=95)
    except OSError as exc:
        raise ConfigError(f"cannot write {out}: {exc.strerror or exc}") from exc


def _ecdf(ax: Axes, values: Sequence[float], n: int, **style: Any) -> None:
    xs = np.sort(np.asarray(values, dtype=np.float64))
    ys = np.arange(1, len(xs) + 1) / n
    ax.step(np.concatenate([[0.0], xs]), np.concatenate([[0.0], ys]), where="post", **style)


def _durations(ax: Axes, runs: Sequence[AscentRun], timeout_s: float) -> None:
    results = [run.result for run in runs]
    n = max(len(results), 1)
    reported = [r.duration_s for r in results if r.reported_arrival]
    succeeded = [r.duration_s for r in results if r.success]
    _ecdf(ax, reported, n, color="tab:orange", label="arrival reported (right or wrong)")
    _ecdf(ax, succeeded, n, color="tab:green", lw=2.0, label="true success (≤ 0.3 m)")
    ax.axvline(timeout_s, color="grey", ls=":", label=f"timeout {timeout_s:g} s")
    ax.set(
        xlabel="time since the start (s)",
        ylabel="share of trials",
        ylim=(0.0, 1.02),
        xlim=(0.0, timeout_s * 1.02),
        title=f"Time to arrival, {len(results)} trials",
    )
    if timeout_s > 120:
        ax.set_xscale("symlog", linthresh=60.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)


def _trajectory(ax: Axes, run: AscentRun) -> AxesImage:
    from matplotlib.patches import Circle

    trace = run.trace
    assert trace is not None
    r = run.result
    image = ax.imshow(
        trace.field_dbm,
        extent=trace.field_extent,
        origin="lower",
        cmap="viridis",
        vmin=_VMIN_DBM,
        vmax=_VMAX_DBM,
    )
    tx, ty = trace.target_xy
    ax.add_patch(Circle((tx, ty), SUCCESS_RADIUS_M, fill=False, ec="white", ls="--", lw=1.0))
    ax.plot([tx], [ty], marker="*", color="red", markersize=14, label="target")
    path = trace.walker_xy
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color="white", lw=1.2, label="walker (truth)")
        ax.plot(path[0, 0], path[0, 1], "o", color="white", mfc="none", markersize=8)
        ax.plot(path[-1, 0], path[-1, 1], "x", color="white", markersize=8)
    verdict = "success" if r.success else "false arrival" if r.false_arrival else "no report"
    ax.set(
        title=f"trial {r.trial} (seed {r.seed}): {verdict}, {r.duration_s:.0f} s, "
        f"ends {r.final_distance_m:.2f} m away",
        xlabel="x (m)",
        ylabel="y (m)",
    )
    ax.title.set_fontsize(9)
    ax.legend(loc="lower left", fontsize=7)
    return image
