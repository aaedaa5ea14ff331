"""A finished mission's figures, from ground truth: how far, how wide, how long connected.

:func:`mission_metrics` reads a :class:`~swarm.experiments.mission_record.MissionRecord`'s
truth (the trace, the final poses, the scene and the channel), never what the bots heard.
A link is up when the channel's static field between two bots is at least ``link_dbm``
(:mod:`swarm.experiments.coverage`). The figures, under the names ``summary.json`` uses
(issue 8):

- ``reach_m``: the largest distance from the base of a bot joined to the anchor over up
  links, at the final poses;
- ``ideal_reach_m``: ``(N - 1) · link_distance_m``, the reach of an ideal straight chain;
- ``coverage_ratio``: ``reach_m / ideal_reach_m`` (0 for a single bot);
- ``spread_area_m2``: the free floor, on a 0.25 m grid, where at least one bot's static
  field is at least ``link_dbm``, at the final poses;
- ``connected_fraction``: the share of sim time during which every bot is joined to the
  anchor; ``swarm_connected_fraction``: the share during which the bots other than the
  anchor form one connected group, the anchor in it or not (paths may pass through it).
  Every bot joined to the anchor implies that, so it is never below ``connected_fraction``
  (with all bots counted, "one group" would be the same as "joined to the anchor").

The time shares are taken over the trace's samples followed by the final poses at
``end_s``: each sample holds until the next one (the last, the final poses, holds for no
time). A record without trace samples, or whose samples span no time, gets 1.0 or 0.0 from
its final poses alone.

Cost: each pair's static field is evaluated only at the samples where one of its two bots
moved or turned, in one vectorised call per pair
(:func:`~swarm.experiments.coverage.link_series_dbm`), and connectivity is searched only
where an up link changed. Measured with ``.venv/bin/python bench/mission_metrics.py``
(one walker always moving, the others still; 2 shared cores): 4 bots and 14,400 samples
(2 h at 0.5 s), 1.2 to 1.6 s for the two shares, nearly all of it the channel's field
features (about 30 µs per evaluated link and sample); 6 bots, 2.0 s; 1,000 samples,
0.04 s. A sample where nobody moved costs no field evaluation.

Guaranteed: a pure function of the record and ``link_dbm`` (the channel's static fields
are fixed by its seed). Not guaranteed: that the sampling sees a link that was up or down
for less than one trace period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.arrays import BoolArray, FloatArray
from swarm.errors import UsageError
from swarm.experiments.coverage import (
    DEFAULT_LINK_DBM,
    connected_to,
    link_distance_m,
    link_series_dbm,
    reach_m,
    spread_area_m2,
)
from swarm.experiments.mission_record import MissionRecord

__all__ = [
    "SPREAD_CELL_M",
    "MissionMetrics",
    "connection_fractions",
    "final_links_up",
    "mission_metrics",
]

SPREAD_CELL_M = 0.25
"""The grid of ``spread_area_m2`` (issue 8)."""


@dataclass(frozen=True, slots=True)
class MissionMetrics:
    """A mission's ground-truth figures; see the module docstring."""

    link_dbm: float
    reach_m: float
    ideal_reach_m: float
    coverage_ratio: float
    connected_fraction: float
    swarm_connected_fraction: float
    spread_area_m2: float
    final_positions_m: tuple[tuple[str, float, float], ...]
    """``(bot, x_m, y_m)`` per robot, in the record's order."""
    base_m: tuple[float, float]

    def as_json(self) -> dict[str, Any]:
        """The figures under ``summary.json``'s keys, with ``final_positions`` and ``base``."""
        return {
            "link_dbm": self.link_dbm,
            "reach_m": self.reach_m,
            "ideal_reach_m": self.ideal_reach_m,
            "coverage_ratio": self.coverage_ratio,
            "connected_fraction": self.connected_fraction,
            "swarm_connected_fraction": self.swarm_connected_fraction,
            "spread_area_m2": self.spread_area_m2,
            "final_positions": {bot: [x, y] for bot, x, y in self.final_positions_m},
            "base": list(self.base_m),
        }


def mission_metrics(record: MissionRecord, link_dbm: float = DEFAULT_LINK_DBM) -> MissionMetrics:
    """The figures of ``record`` at the link level ``link_dbm``; see the module docstring."""
    times, up = _up_series(record, link_dbm)
    final_pos, final_head = _final_poses(record)
    n = len(record.names)
    anchor = record.names.index(record.anchor)
    reach = reach_m(final_pos, record.base_m, up[-1], anchor)
    ideal = (n - 1) * link_distance_m(record.channel, link_dbm, record.radio_channel)
    anchored, whole = _shares(times, up, anchor)
    area = spread_area_m2(
        record.channel,
        record.scene,
        final_pos,
        final_head,
        record.radio_channel,
        link_dbm,
        cell_m=SPREAD_CELL_M,
    )
    return MissionMetrics(
        link_dbm=link_dbm,
        reach_m=reach,
        ideal_reach_m=ideal,
        coverage_ratio=reach / ideal if ideal > 0 else 0.0,
        connected_fraction=anchored,
        swarm_connected_fraction=whole,
        spread_area_m2=area,
        final_positions_m=tuple(
            (name, float(x), float(y)) for name, (x, y) in zip(record.names, final_pos, strict=True)
        ),
        base_m=(float(record.base_m[0]), float(record.base_m[1])),
    )


def final_links_up(record: MissionRecord, link_dbm: float = DEFAULT_LINK_DBM) -> BoolArray:
    """``(N, N)``: which links are up between the final poses (symmetric, as the metrics
    count them)."""
    pos, head = _final_poses(record)
    power = link_series_dbm(record.channel, pos[None], head[None], record.radio_channel)[0]
    return np.asarray(power >= link_dbm, dtype=np.bool_)


def connection_fractions(record: MissionRecord, link_dbm: float) -> tuple[float, float]:
    """``(connected_fraction, swarm_connected_fraction)`` of ``record``."""
    times, up = _up_series(record, link_dbm)
    return _shares(times, up, record.names.index(record.anchor))


def _up_series(record: MissionRecord, link_dbm: float) -> tuple[FloatArray, BoolArray]:
    times, pos, head = _series(record)
    power = link_series_dbm(record.channel, pos, head, record.radio_channel)
    return times, np.asarray(power >= link_dbm, dtype=np.bool_)


def _shares(times: FloatArray, up: BoolArray, anchor: int) -> tuple[float, float]:
    """The time shares of the two verdicts; connectivity is searched only where a link
    changed, each verdict holding until the next change."""
    n = up.shape[1]
    others = [i for i in range(n) if i != anchor]
    points = np.ones(times.size, dtype=np.bool_)
    points[1:] = np.any(up[1:] != up[:-1], axis=(1, 2))
    at = np.flatnonzero(points)
    holds_s = np.diff(np.append(times[at], times[-1]))
    held_s = np.zeros(2)
    flags = np.zeros(2)
    for k, hold_s in zip(at, holds_s, strict=True):
        flags = np.array([len(connected_to(up[k], anchor)) == n, _one_group(up[k], others)])
        held_s += flags * hold_s
    span_s = times[-1] - times[0]
    if span_s <= 0:
        return float(flags[0]), float(flags[1])
    return float(held_s[0] / span_s), float(held_s[1] / span_s)


def _one_group(up: BoolArray, bots: list[int]) -> bool:
    """Whether ``bots`` are all joined to each other (through any bot, the anchor too)."""
    return not bots or set(bots) <= connected_to(up, bots[0])


def _final_poses(record: MissionRecord) -> tuple[FloatArray, FloatArray]:
    n = len(record.names)
    pos = np.asarray(record.final_positions_m, dtype=np.float64)
    head = np.asarray(record.final_headings_rad, dtype=np.float64)
    if pos.shape != (n, 2) or head.shape != (n,):
        raise UsageError(
            f"a record of {n} bots has final poses ({n}, 2) and ({n},), got {pos.shape}, "
            f"{head.shape}"
        )
    return pos, head


def _series(record: MissionRecord) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The trace's samples, then the final poses at ``end_s``; checked for shape and order."""
    final_pos, final_head = _final_poses(record)
    times = np.asarray(record.trace_times_s, dtype=np.float64)
    n = len(record.names)
    if times.size == 0:
        return np.array([record.end_s]), final_pos[None], final_head[None]
    pos = np.asarray(record.trace_positions_m, dtype=np.float64)
    head = np.asarray(record.trace_headings_rad, dtype=np.float64)
    if pos.shape != (times.size, n, 2) or head.shape != (times.size, n):
        raise UsageError(f"a trace of {times.size} samples of {n} bots, got {pos.shape}")
    all_times = np.append(times, record.end_s)
    if np.any(np.diff(all_times) < 0):
        raise UsageError("the trace's times (then end_s) must not decrease")
    return (
        all_times,
        np.concatenate([pos, final_pos[None]]),
        np.concatenate([head, final_head[None]]),
    )
