"""``replay``'s pictures, drawn from a :class:`~swarm.experiments.log_read.Replay`.

- :func:`plot_replay_trajectories`: every bot's logged poses as a path coloured by its chain
  phase (as in ``sim``'s ``trajectories.png``, :mod:`swarm.experiments.mission_plot`), a
  hollow circle where its first pose is and a filled square with its name at its last.
  No scene is drawn (a log holds none), so the axes are the poses' own extent; a spread more
  than three times as wide as high is drawn with unequal scales, said in the title.
- :func:`plot_replay_rssi`: ``sim``'s RSSI panels
  (:func:`~swarm.experiments.mission_plot.plot_rssi_panels`) over the log's readings.
- :func:`plot_timeline`: per bot a lane of two panels on one time axis: its motor commands
  (left and right duty as steps, the time it was commanded to move shaded) and, one row per
  machine, the state it was in as coloured spans (the chain machine in its phase colours,
  others by state name), named where the span is wide enough, with a tick at each change.

Guaranteed: drawn from the replay alone, the same replay gives the same picture; matplotlib
is imported only when drawing. Not guaranteed: that a span shorter than a pixel shows, or
that every span is named (at most ``MAX_SPAN_LABELS`` per row, only those wider than
``LABEL_MIN_SHARE`` of the axis).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarm.errors import UsageError
from swarm.experiments.log_read import Pose, Replay
from swarm.experiments.mission_plot import (
    CHAIN_MACHINE,
    PHASE_COLOURS,
    Phase,
    phase_of,
    phases_of,
    plot_rssi_panels,
    save_figure,
)
from swarm.experiments.mission_record import MotorCommandSent, StateChange

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "LABEL_MIN_SHARE",
    "MAX_SPAN_LABELS",
    "machine_spans",
    "plot_replay_rssi",
    "plot_replay_trajectories",
    "plot_timeline",
    "sender_names",
]

MAX_SPAN_LABELS = 40
LABEL_MIN_SHARE = 0.025
_STATE_PALETTE = 20


def sender_names(bots: Sequence[str], known: Mapping[int, str] | None = None) -> dict[int, str]:
    """Bot names by radio address: ``known`` first, then every bot whose name is its address
    (``01`` is 1, as ``sim`` names them) or ``bot<address>`` (``run``'s default label)."""
    names = dict(known or {})
    for bot in bots:
        digits = bot.removeprefix("bot")
        if digits.isdigit() and int(digits) not in names:
            names[int(digits)] = bot
    return dict(sorted(names.items()))


def plot_replay_rssi(replay: Replay, path: Path, senders: Mapping[int, str]) -> Path:
    """Write ``rssi.png`` for the bots that heard anything or changed state."""
    names = sorted({r.bot for r in replay.readings} | {s.bot for s in replay.states})
    if not names:
        raise UsageError("no readings and no state changes to draw")
    return plot_rssi_panels(
        path,
        names=names,
        readings=replay.readings,
        states=replay.states,
        senders=senders,
        end_s=replay.end_s,
        clock="wall-clock time from the first event" if replay.wall_clock else "time",
    )


def plot_replay_trajectories(replay: Replay, path: Path) -> Path:
    """Write ``trajectories.png``; a replay without poses is a UsageError (check first)."""
    from matplotlib.figure import Figure

    if not replay.poses:
        raise UsageError("no poses to draw")
    xy = np.array([(p.x_m, p.y_m) for p in replay.poses])
    width, height = np.ptp(xy, axis=0) + 1e-9
    wide = width > 3.0 * height
    fig = Figure(figsize=(14.0, 5.5) if wide else (10.0, 9.0), layout="constrained")
    ax = fig.subplots()
    bots = sorted({p.bot for p in replay.poses})
    seen: set[Phase] = set()
    for bot in bots:
        seen |= _path(ax, [p for p in replay.poses if p.bot == bot], replay.states)
    if not wide:
        ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)")
    ax.grid(alpha=0.3)
    _phase_legend(fig, seen)
    scale = "; lateral scale stretched" if wide else ""
    fig.suptitle(f"{len(bots)} bots' logged poses over {replay.end_s:.0f} s{scale}")
    return save_figure(fig, path)


def _path(ax: Axes, poses: Sequence[Pose], states: Sequence[StateChange]) -> set[Phase]:
    from matplotlib.collections import LineCollection

    xy = np.array([(p.x_m, p.y_m) for p in poses])
    times = np.array([p.time_s for p in poses])
    phases = phases_of(states, poses[0].bot, times[:-1])
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    moved = np.any(segments[:, 0] != segments[:, 1], axis=1)
    colours = [PHASE_COLOURS[p] for p, m in zip(phases, moved, strict=True) if m]
    ax.add_collection(LineCollection(list(segments[moved]), colors=colours, lw=2.0, zorder=3))
    ax.plot(*xy[0], "o", mfc="none", mec="black", markersize=7, zorder=5)
    ax.plot(*xy[-1], "s", color="black", markersize=6, zorder=5)
    ax.annotate(poses[0].bot, xy[-1], xytext=(4, 4), textcoords="offset points", fontsize=9)
    ax.update_datalim(xy)
    ax.autoscale_view()
    return {p for p, m in zip(phases, moved, strict=True) if m}


def _phase_legend(fig: object, seen: set[Phase]) -> None:
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    assert isinstance(fig, Figure)
    handles = [
        Line2D([], [], color=PHASE_COLOURS[p], lw=2.5, label=p.value) for p in Phase if p in seen
    ]
    handles += [
        Line2D([], [], marker="o", mfc="none", mec="black", ls="none", label="first pose"),
        Line2D([], [], marker="s", color="black", ls="none", label="last pose"),
    ]
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncols=min(len(handles), 6))


def machine_spans(changes: Sequence[StateChange], end_s: float) -> list[tuple[float, float, str]]:
    """``(start_s, end_s, state)`` of one machine's changes (time-ordered): the source of
    the first change from 0, then each destination until the next change or ``end_s``."""
    if not changes:
        return []
    starts = [0.0, *(c.time_s for c in changes)]
    states = [changes[0].source, *(c.dest for c in changes)]
    ends = [*(c.time_s for c in changes), max(end_s, changes[-1].time_s)]
    return [(a, b, s) for a, b, s in zip(starts, ends, states, strict=True) if b > a]


def plot_timeline(replay: Replay, path: Path) -> Path:
    """Write ``timeline.png``: one lane per bot of the replay."""
    from matplotlib.figure import Figure

    bots = replay.bots
    machines = {b: sorted({s.machine for s in replay.states if s.bot == b}) for b in bots}
    ratios: list[float] = []
    for bot in bots:
        ratios += [1.0, 0.35 + 0.32 * max(1, len(machines[bot]))]
    fig = Figure(figsize=(15.0, 0.9 + 0.85 * sum(ratios)), layout="constrained")
    axes = fig.subplots(len(ratios), 1, sharex=True, height_ratios=ratios, squeeze=False)[:, 0]
    minutes = replay.end_s > 600.0
    scale = 60.0 if minutes else 1.0
    for k, bot in enumerate(bots):
        motor_ax, state_ax = axes[2 * k], axes[2 * k + 1]
        _duties(motor_ax, [c for c in replay.motor_commands if c.bot == bot], replay.end_s, scale)
        motor_ax.set_title(bot, fontsize=10, loc="left", fontweight="bold")
        changes = [s for s in replay.states if s.bot == bot]
        _states(state_ax, changes, machines[bot], replay.end_s, scale)
    axes[-1].set_xlim(0.0, max(replay.end_s, 1e-3) / scale)
    clock = "wall-clock time from the first event" if replay.wall_clock else "time"
    axes[-1].set_xlabel(f"{clock} ({'min' if minutes else 's'})")
    fig.suptitle("What each bot did: motor duty (shaded: commanded to move), machine states")
    return save_figure(fig, path)


def _duties(ax: Axes, commands: Sequence[MotorCommandSent], end_s: float, scale: float) -> None:
    ax.set_ylim(-1.1, 1.1)
    ax.set_ylabel("duty", fontsize=8)
    ax.axhline(0.0, color="#999999", lw=0.5)
    if not commands:
        ax.text(0.5, 0.5, "no motor commands", transform=ax.transAxes, ha="center", fontsize=8)
        return
    times = np.array([c.time_s for c in commands] + [end_s]) / scale
    left = np.array([c.left for c in commands])
    right = np.array([c.right for c in commands])
    moving = (left != 0.0) | (right != 0.0)
    _shade(ax, times, moving)
    changed = np.r_[True, (np.diff(left) != 0.0) | (np.diff(right) != 0.0), True]
    steps_t = times[changed]
    for duty, colour, style, label in (
        (left, "tab:blue", "-", "left"),
        (right, "tab:red", "--", "right"),
    ):
        values = np.r_[duty, duty[-1]][changed]
        ax.plot(
            steps_t, values, drawstyle="steps-post", color=colour, lw=1.0, ls=style, label=label
        )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)


def _shade(ax: Axes, times: np.ndarray, moving: np.ndarray) -> None:
    """Shade the runs of commands that were not a stop."""
    edges = np.flatnonzero(np.diff(np.r_[False, moving, False].astype(np.int8)))
    bars = [(times[a], times[b] - times[a]) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    ax.broken_barh(bars, (-1.1, 2.2), color="#d9ead3", zorder=0)


def _states(
    ax: Axes, changes: Sequence[StateChange], machines: Sequence[str], end_s: float, scale: float
) -> None:
    ax.set_yticks(range(len(machines)), machines, fontsize=8)
    ax.set_ylim(-0.6, max(len(machines), 1) - 0.4)
    ax.invert_yaxis()
    if not machines:
        ax.set_yticks([])
        ax.text(0.5, 0.5, "no state changes", transform=ax.transAxes, ha="center", fontsize=8)
        return
    for row, machine in enumerate(machines):
        mine = [c for c in changes if c.machine == machine]
        spans = machine_spans(mine, end_s)
        colours = _state_colours(machine, [s for _, _, s in spans])
        bars = [(a / scale, (b - a) / scale) for a, b, _ in spans]
        ax.broken_barh(bars, (row - 0.38, 0.76), facecolors=[colours[s] for *_, s in spans])
        ax.vlines([c.time_s / scale for c in mine], row - 0.45, row + 0.45, color="black", lw=0.4)
        _label_spans(ax, row, spans, colours, end_s, scale)


def _state_colours(machine: str, states: Sequence[str]) -> dict[str, str]:
    if machine == CHAIN_MACHINE:
        return {s: PHASE_COLOURS[phase_of(s)] for s in states}
    from matplotlib import colormaps

    palette = colormaps["tab20"]
    names = sorted(set(states))
    return {s: _hex(palette(k % _STATE_PALETTE)) for k, s in enumerate(names)}


def _hex(rgba: tuple[float, float, float, float]) -> str:
    return "#" + "".join(f"{round(v * 255):02x}" for v in rgba[:3])


def _label_spans(
    ax: Axes,
    row: int,
    spans: Sequence[tuple[float, float, str]],
    colours: Mapping[str, str],
    end_s: float,
    scale: float,
) -> None:
    wide = [s for s in spans if s[1] - s[0] >= LABEL_MIN_SHARE * max(end_s, 1e-9)]
    for start, stop, state in wide[:MAX_SPAN_LABELS]:
        ink = "white" if _dark(colours[state]) else "black"
        ax.text(
            (start + stop) / 2 / scale,
            row,
            state.lower(),
            ha="center",
            va="center",
            fontsize=6,
            color=ink,
            clip_on=True,
        )


def _dark(colour: str) -> bool:
    r, g, b = (int(colour[k : k + 2], 16) for k in (1, 3, 5))
    return 0.299 * r + 0.587 * g + 0.114 * b < 110
