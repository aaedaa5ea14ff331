"""``trajectories.png`` and ``rssi.png``: a finished mission at a glance.

:func:`plot_trajectories` draws the scene (the arena's floor and walls, its obstacles by
name), every robot's true path coloured by its chain phase (:class:`Phase`, from the
``chain`` machine's state changes: the phase of a sample is the destination of the bot's
last change at or before it, and before the first change the source of that change), a
hollow circle where each robot started and a filled square with its name where it ended,
the base (a star), and the final chain: every up link between the final poses (static
field at least ``link_dbm``, as :mod:`swarm.experiments.mission_metrics` counts them) as a
dashed line labelled with its dBm. An arena more than three times as wide as it is high
(the corridor) gets two panels: the true scale, and the same with its width compressed
so that the lateral motion shows.

:func:`plot_rssi` draws one panel per robot: every reading it took over time (small
rasterised dots, coloured by sender; above ``MAX_POINTS`` readings an even subsample, said
in the panel's title), and its chain state changes as vertical lines coloured by the phase
entered (named when a panel has at most ``MAX_LABELS`` of them).

Guaranteed: drawn from the record alone (ground truth and what the bots logged), so the same
record gives the same picture; matplotlib is imported only when drawing, on the Agg
canvas of :class:`matplotlib.figure.Figure`. Not guaranteed: that a state change shorter
than a trace period colours any of the path.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarm.arrays import FloatArray
from swarm.errors import ConfigError
from swarm.experiments.coverage import DEFAULT_LINK_DBM, link_series_dbm
from swarm.experiments.mission_record import MissionRecord, Reading, StateChange
from swarm.sim.scene import Circle, Rectangle

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "MAX_LABELS",
    "MAX_POINTS",
    "PHASE_COLOURS",
    "Phase",
    "final_links",
    "mark_state_changes",
    "phase_of",
    "phases_at",
    "phases_of",
    "plot_rssi",
    "plot_rssi_panels",
    "plot_trajectories",
    "save_figure",
]

MAX_POINTS = 40_000
MAX_LABELS = 30
CHAIN_MACHINE = "chain"


class Phase(enum.Enum):
    """What a bot was doing, as the chain machine said."""

    UNKNOWN = "no chain state"
    WAITING = "waiting"
    ASCENDING = "walker: ascending"
    REQUESTING = "walker: requesting"
    DESCENDING = "walker: descending"
    RELEASING = "walker: releasing"
    SENTRY = "sentry"


PHASE_COLOURS = {
    Phase.UNKNOWN: "#bbbbbb",
    Phase.WAITING: "#7f7f7f",
    Phase.ASCENDING: "#1f77b4",
    Phase.REQUESTING: "#9467bd",
    Phase.DESCENDING: "#ff7f0e",
    Phase.RELEASING: "#2ca02c",
    Phase.SENTRY: "#222222",
}

_SENTRY_STATES = {"SENTRY", "STANDING", "BEACONING", "RELAYING"}


def phase_of(state: str) -> Phase:
    """The phase of a chain state named either innermost (``ASCENDING``, ``STANDING``) or
    with its parent (``WALKER_ASCENDING``, ``SENTRY_STANDING``); unknown names: UNKNOWN."""
    name = state.upper().removeprefix("WALKER_").removeprefix("SENTRY_")
    if name in _SENTRY_STATES or state.upper().startswith("SENTRY"):
        return Phase.SENTRY
    return Phase.__members__.get(name, Phase.UNKNOWN)


def phases_at(
    record: MissionRecord, bot: str, times_s: FloatArray, machine: str = CHAIN_MACHINE
) -> list[Phase]:
    """The phase of ``bot`` at each of ``times_s`` (see the module docstring)."""
    return phases_of(record.states, bot, times_s, machine)


def phases_of(
    states: Sequence[StateChange], bot: str, times_s: FloatArray, machine: str = CHAIN_MACHINE
) -> list[Phase]:
    """:func:`phases_at` over any time-ordered list of state changes."""
    changes = [s for s in states if s.bot == bot and s.machine == machine]
    if not changes:
        return [Phase.UNKNOWN] * len(times_s)
    phases = [phase_of(changes[0].source), *(phase_of(s.dest) for s in changes)]
    index = np.searchsorted([s.time_s for s in changes], times_s, side="right")
    return [phases[int(i)] for i in index]


def final_links(
    record: MissionRecord, link_dbm: float = DEFAULT_LINK_DBM
) -> list[tuple[int, int, float]]:
    """``(i, j, dBm)`` for every up link ``i < j`` between the final poses."""
    pos = np.asarray(record.final_positions_m, dtype=np.float64)
    head = np.asarray(record.final_headings_rad, dtype=np.float64)
    power = link_series_dbm(record.channel, pos[None], head[None], record.radio_channel)[0]
    n = power.shape[0]
    return [
        (i, j, float(power[i, j]))
        for i in range(n)
        for j in range(i + 1, n)
        if power[i, j] >= link_dbm
    ]


def plot_trajectories(
    record: MissionRecord, path: Path, link_dbm: float = DEFAULT_LINK_DBM
) -> Path:
    """Write ``trajectories.png`` (or any format matplotlib knows by suffix) to ``path``."""
    from matplotlib.figure import Figure

    scene = record.scene
    links = final_links(record, link_dbm)
    wide = scene.width_m > 3.0 * scene.height_m
    if wide:
        fig = Figure(figsize=(16.0, 6.8), layout="constrained")
        axes = fig.subplots(2, 1, height_ratios=(1.0, 3.2))
        _world(axes[0], record, links, labels=False)
        axes[0].set_aspect("equal")
        axes[0].set_title("true scale")
        _world(axes[1], record, links, labels=True)
        stretch = (scene.width_m / scene.height_m) * (4.5 / 15.5)
        axes[1].set_title(f"lateral scale stretched about × {stretch:.0f}")
        legend_ax = axes[1]
    else:
        fig = Figure(figsize=(10.5, 9.0), layout="constrained")
        legend_ax = fig.subplots()
        _world(legend_ax, record, links, labels=True)
        legend_ax.set_aspect("equal")
    _legend(fig, record)
    fig.suptitle(
        f"{len(record.names)} bots, {record.end_s:.0f} s of sim time; "
        f"final up links ≥ {link_dbm:g} dBm (static field)"
    )
    return save_figure(fig, path)


def _world(
    ax: Axes, record: MissionRecord, links: list[tuple[int, int, float]], *, labels: bool
) -> None:
    _scene(ax, record)
    for i, name in enumerate(record.names):
        _path(ax, record, i, name)
    final = np.asarray(record.final_positions_m, dtype=np.float64)
    for i, j, dbm in links:
        (xa, ya), (xb, yb) = final[i], final[j]
        ax.plot([xa, xb], [ya, yb], color="tab:green", ls="--", lw=1.4, zorder=4)
        if labels:
            ax.annotate(
                f"{dbm:.0f} dBm",
                ((xa + xb) / 2, (ya + yb) / 2),
                color="tab:green",
                fontsize=8,
                ha="center",
                va="bottom",
                zorder=6,
            )
    for i, name in enumerate(record.names):
        ax.plot(*final[i], "s", color="black", markersize=6, zorder=5)
        if labels:
            ax.annotate(
                name,
                final[i],
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=9,
                fontweight="bold",
                zorder=6,
            )
    ax.plot(*record.base_m, "*", color="red", markersize=14, zorder=6)
    ax.set(xlabel="x (m)", ylabel="y (m)")


def _scene(ax: Axes, record: MissionRecord) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Rectangle as RectanglePatch

    scene = record.scene
    margin_x, margin_y = 0.02 * scene.width_m, 0.08 * scene.height_m
    ax.add_patch(
        RectanglePatch(
            (0.0, 0.0), scene.width_m, scene.height_m, fc="#f4f1ea", ec="black", lw=2.0, zorder=0
        )
    )
    for obstacle in scene.obstacles:
        if isinstance(obstacle, Rectangle):
            width = obstacle.x_max_m - obstacle.x_min_m
            height = obstacle.y_max_m - obstacle.y_min_m
            ax.add_patch(
                RectanglePatch(
                    (obstacle.x_min_m, obstacle.y_min_m),
                    width,
                    height,
                    fc="#8c564b",
                    ec="none",
                    zorder=1,
                )
            )
            centre = (obstacle.x_min_m + width / 2, obstacle.y_max_m)
        elif isinstance(obstacle, Circle):
            ax.add_patch(
                CirclePatch(
                    (obstacle.x_m, obstacle.y_m),
                    obstacle.radius_m,
                    fc="#8c564b",
                    ec="none",
                    zorder=1,
                )
            )
            centre = (obstacle.x_m, obstacle.y_m + obstacle.radius_m)
        ax.annotate(obstacle.name, centre, fontsize=7, color="#8c564b", ha="center", va="bottom")
    ax.set(xlim=(-margin_x, scene.width_m + margin_x), ylim=(-margin_y, scene.height_m + margin_y))


def _path(ax: Axes, record: MissionRecord, i: int, name: str) -> None:
    from matplotlib.collections import LineCollection

    xy = np.asarray(record.trace_positions_m, dtype=np.float64)
    if xy.ndim != 3 or xy.shape[0] == 0:
        return
    xy = np.concatenate([xy[:, i], np.asarray(record.final_positions_m)[i : i + 1]])
    phases = phases_at(record, name, np.asarray(record.trace_times_s))
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    moved = np.any(segments[:, 0] != segments[:, 1], axis=1)
    colours = [PHASE_COLOURS[p] for p, m in zip(phases, moved, strict=True) if m]
    ax.add_collection(LineCollection(list(segments[moved]), colors=colours, lw=2.0, zorder=3))
    ax.plot(*xy[0], "o", mfc="none", mec="black", markersize=7, zorder=5)


def _legend(fig: Figure, record: MissionRecord) -> None:
    from matplotlib.lines import Line2D

    seen = {p for name in record.names for p in phases_at(record, name, record.trace_times_s)}
    handles = [
        Line2D([], [], color=PHASE_COLOURS[p], lw=2.5, label=p.value) for p in Phase if p in seen
    ]
    handles += [
        Line2D([], [], marker="o", mfc="none", mec="black", ls="none", label="start"),
        Line2D([], [], marker="s", color="black", ls="none", label="end"),
        Line2D([], [], marker="*", color="red", ls="none", markersize=12, label="base"),
        Line2D([], [], color="tab:green", ls="--", label="final up link"),
    ]
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncols=min(len(handles), 6))


def plot_rssi(record: MissionRecord, path: Path) -> Path:
    """Write ``rssi.png`` (or any format matplotlib knows by suffix) to ``path``."""
    return plot_rssi_panels(
        path,
        names=record.names,
        readings=record.readings,
        states=record.states,
        senders=dict(zip(record.addresses, record.names, strict=True)),
        end_s=record.end_s,
        anchor=record.anchor,
    )


def plot_rssi_panels(
    path: Path,
    *,
    names: Sequence[str],
    readings: Sequence[Reading],
    states: Sequence[StateChange],
    senders: Mapping[int, str],
    end_s: float,
    anchor: str = "",
    clock: str = "sim time",
) -> Path:
    """:func:`plot_rssi` from its parts: one panel per name in ``names``, a colour per
    sender address (``senders`` names them, in its order; others are shown in hex)."""
    from matplotlib.figure import Figure

    n = len(names)
    fig = Figure(figsize=(14.0, 1.2 + 2.3 * n), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    minutes = end_s > 600.0
    scale = 60.0 if minutes else 1.0
    for ax, name in zip(axes, names, strict=True):
        heard = [r for r in readings if r.bot == name]
        title = f"{name}{' (anchor)' if name == anchor else ''}"
        _readings(ax, heard, title, senders, scale)
        changes = [s for s in states if s.bot == name and s.machine == CHAIN_MACHINE]
        mark_state_changes(ax, changes, scale)
        ax.set_ylabel("RSSI (dBm)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(f"{clock} ({'min' if minutes else 's'})")
    axes[-1].set_xlim(0.0, max(end_s, 1.0) / scale)
    fig.suptitle("What each bot heard, by sender; vertical lines: its chain's state changes")
    return save_figure(fig, path)


def _readings(
    ax: Axes, heard: Sequence[Reading], title: str, senders: Mapping[int, str], scale: float
) -> None:
    step = max(1, -(-len(heard) // MAX_POINTS))
    kept = heard[::step]
    note = f", 1 in {step} of {len(heard)} readings" if step > 1 else f", {len(heard)} readings"
    ax.set_title(f"{title}{note}", fontsize=9, loc="left")
    order = list(senders) + sorted({r.sender for r in kept} - set(senders))
    for k, address in enumerate(order):
        mine = [r for r in kept if r.sender == address]
        if mine:
            ax.scatter(
                [r.time_s / scale for r in mine],
                [r.rssi_dbm for r in mine],
                s=2.0,
                color=f"C{k % 10}",
                label=f"from {senders.get(address, f'0x{address:04X}')}",
                rasterized=True,
                linewidths=0,
            )
    if kept:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, markerscale=4)


def mark_state_changes(ax: Axes, changes: Sequence[StateChange], scale: float) -> None:
    """Vertical lines at ``changes``, coloured by the phase entered (named if few)."""
    for change in changes:
        colour = PHASE_COLOURS[phase_of(change.dest)]
        ax.axvline(change.time_s / scale, color=colour, lw=0.8, alpha=0.8)
        if len(changes) <= MAX_LABELS:
            ax.annotate(
                change.dest.lower(),
                (change.time_s / scale, 1.0),
                xycoords=("data", "axes fraction"),
                rotation=90,
                fontsize=6,
                color=colour,
                ha="right",
                va="top",
            )


def save_figure(fig: Figure, path: Path) -> Path:
    """Save ``fig`` at the pictures' resolution; a write failure is a ConfigError."""
    try:
        fig.savefig(path, dpi=95)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    return path
