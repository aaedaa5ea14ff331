"""How far and how wide a swarm reaches, from ground truth: the metrics of a mission.

Every function here reads the true poses and the channel's *static* field, never a bot's
readings: these are the judge's figures, computed after a run (issue 8's ``sim`` reports
them). A **link is up** when the static received power between two bots (mean path loss,
antennas, shadowing and the standing-wave field; no temporal fading, no noise) is at least
``link_dbm``. The static part is reciprocal, so a link is up both ways or neither.

- :func:`link_matrix_dbm`: the static power of every pair of bots.
- :func:`link_series_dbm`: the same, symmetric, along a trace of poses, evaluated only
  where a bot of the pair moved.
- :func:`connected_to`: the bots joined to one bot over up links (breadth first).
- :func:`reach_m`: the largest distance from the base of a bot joined to the anchor.
- :func:`link_distance_m`: where the mean path loss alone reaches ``link_dbm``, so that
  ``(N - 1) · link_distance_m`` is the reach of an ideal straight chain of N bots.
- :func:`spread_area_m2`: the area of the arena, on a grid, where at least one bot's static
  field is at least ``link_dbm``.

Guaranteed: pure functions of their arguments (the channel's fields are fixed by its seed).
Not guaranteed: anything about what the bots could measure, which includes fading.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from swarm.arrays import BoolArray, FloatArray
from swarm.errors import UsageError
from swarm.sim.channel import Channel
from swarm.sim.scene import Geometry, Scene

__all__ = [
    "DEFAULT_LINK_DBM",
    "connected_to",
    "link_distance_m",
    "link_matrix_dbm",
    "link_series_dbm",
    "reach_m",
    "spread_area_m2",
]

DEFAULT_LINK_DBM = -80.0
"""The minimal-connection level of the missions (issue 8: ``--link-dbm``)."""


def link_matrix_dbm(
    channel: Channel, positions_m: FloatArray, headings_rad: FloatArray, radio_channel: int
) -> FloatArray:
    """``(N, N)`` static received power from bot ``i`` to bot ``j``; the diagonal is ``-inf``."""
    pos = np.asarray(positions_m, dtype=np.float64)
    head = np.asarray(headings_rad, dtype=np.float64)
    n = pos.shape[0]
    out = np.full((n, n), -np.inf)
    for i in range(n):
        others = np.flatnonzero(np.arange(n) != i)
        if others.size:
            out[i, others] = channel.field_dbm(
                pos[i], float(head[i]), pos[others], radio_channel, rx_heading_rad=head[others]
            )
    return out


def link_series_dbm(
    channel: Channel, positions_m: FloatArray, headings_rad: FloatArray, radio_channel: int
) -> FloatArray:
    """``(T, N, N)`` static power between every pair of bots at each of ``T`` poses
    (``positions_m`` ``(T, N, 2)``, ``headings_rad`` ``(T, N)``); the diagonal is ``-inf``.

    Each pair ``i < j`` is evaluated from ``i`` to ``j`` and written both ways (the static
    field is reciprocal to rounding, so the result is symmetric), and only at the samples
    where ``i`` or ``j`` moved or turned since the sample before: in between it holds. One
    vectorised call per pair, so a long trace in which few bots move costs little.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    head = np.asarray(headings_rad, dtype=np.float64)
    t, n = head.shape
    if pos.shape != (t, n, 2):
        raise UsageError(f"positions of {t} samples of {n} bots are ({t}, {n}, 2), got {pos.shape}")
    changed = np.ones((t, n), dtype=np.bool_)
    changed[1:] = np.any(np.diff(pos, axis=0) != 0.0, axis=2) | (np.diff(head, axis=0) != 0.0)
    out = np.full((t, n, n), -np.inf)
    for i in range(n):
        for j in range(i + 1, n):
            at = np.flatnonzero(changed[:, i] | changed[:, j])
            power = channel.field_dbm(
                pos[at, i], head[at, i], pos[at, j], radio_channel, rx_heading_rad=head[at, j]
            )
            held = power[np.searchsorted(at, np.arange(t), side="right") - 1]
            out[:, i, j] = out[:, j, i] = held
    return out


def connected_to(up: BoolArray, start: int) -> set[int]:
    """The bots joined to ``start`` over up links (``start`` included)."""
    links = np.asarray(up, dtype=np.bool_)
    if links.ndim != 2 or links.shape[0] != links.shape[1]:
        raise UsageError(f"an up-link matrix is square, got shape {links.shape}")
    seen = {start}
    queue = deque([start])
    while queue:
        for j in np.flatnonzero(links[queue.popleft()]):
            if int(j) not in seen:
                seen.add(int(j))
                queue.append(int(j))
    return seen


def reach_m(
    positions_m: FloatArray, base_m: tuple[float, float], up: BoolArray, anchor: int
) -> float:
    """The largest distance from ``base_m`` of a bot joined to ``anchor`` (0 if it is alone)."""
    pos = np.asarray(positions_m, dtype=np.float64)
    joined = sorted(connected_to(up, anchor))
    distances = np.hypot(pos[joined, 0] - base_m[0], pos[joined, 1] - base_m[1])
    return float(distances.max())


def link_distance_m(
    channel: Channel, link_dbm: float, radio_channel: int, *, max_m: float = 1000.0
) -> float:
    """The distance at which the channel's mean path loss alone reaches ``link_dbm``.

    The mean falls monotonically with distance beyond the two-ray model's last ripple,
    which lies well inside a metre for the Zumy's antenna height; the answer is found by
    bisection to a millimetre between 0.5 m and ``max_m``.
    """
    low, high = 0.5, max_m
    if channel.mean_dbm(np.array([low]), radio_channel, 0.0)[0] < link_dbm:
        raise UsageError(f"the mean power is below {link_dbm} dBm already at {low} m")
    if channel.mean_dbm(np.array([high]), radio_channel, 0.0)[0] >= link_dbm:
        raise UsageError(f"the mean power is still at least {link_dbm} dBm at {high} m")
    while high - low > 1e-3:
        mid = 0.5 * (low + high)
        if channel.mean_dbm(np.array([mid]), radio_channel, 0.0)[0] >= link_dbm:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def spread_area_m2(
    channel: Channel,
    scene: Scene,
    positions_m: FloatArray,
    headings_rad: FloatArray,
    radio_channel: int,
    link_dbm: float,
    *,
    cell_m: float = 0.25,
) -> float:
    """The area, counted on a ``cell_m`` grid of the arena's free floor, where at least one
    bot's static field (toward a receiver facing it) is at least ``link_dbm``."""
    if not cell_m > 0:
        raise UsageError(f"cell_m must be > 0, got {cell_m}")
    xs = np.arange(cell_m / 2, scene.width_m, cell_m)
    ys = np.arange(cell_m / 2, scene.height_m, cell_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2)
    free = grid[~Geometry(scene).blocked(grid, np.zeros(grid.shape[0]))]
    pos = np.asarray(positions_m, dtype=np.float64)
    head = np.asarray(headings_rad, dtype=np.float64)
    covered = np.zeros(free.shape[0], dtype=np.bool_)
    for i in range(pos.shape[0]):
        covered |= channel.field_dbm(pos[i], float(head[i]), free, radio_channel) >= link_dbm
    return float(np.count_nonzero(covered) * cell_m * cell_m)
