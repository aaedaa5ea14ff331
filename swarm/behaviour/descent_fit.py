"""The estimates of our descent: RSSI regressed on dead-reckoned position.

A bot that drives a straight leg while a sender beacons gets a reading every beacon, each
with its time. :func:`leg_positions` places each reading where dead reckoning says the
bot was at that time (the motion's share that ran, spread over its start and stop times;
before the start at the start, after the stop at the end). A :class:`Trace` keeps one
sender's placed readings, and :func:`local_fit` fits a plane, ``rssi = level + g · (p -
here)``, to those within a radius of ``here``:

- robustly (Huber weights, iterated), so a deep multipath fade (10 to 20 dB for a few
  centimetres) or a burst of temporal fading does not drag it;
- with a small ridge on the gradient, so readings along one straight line give the
  gradient along that line and none across it (instead of an arbitrary one);
- ``level_dbm`` is the fit's value at ``here``: the local mean level, the multipath
  averaged out over every cycle inside the radius.

Guaranteed: pure (numpy only); a fit needs ``min_readings`` readings inside the radius,
else it is None. Not guaranteed: that dead reckoning is right (a robot held by a wall
keeps going in its own estimate, :mod:`swarm.motion.odometry`), or that the field is
planar over the radius; the fit is a local average, not a model of the channel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm.arrays import wrap_angle
from swarm.motion.commands import MotionReport
from swarm.motion.odometry import PoseEstimate, displacement

__all__ = ["LocalFit", "Trace", "choose_turn", "leg_positions", "local_fit", "mean_fit"]

Floats = npt.NDArray[np.float64]

_HUBER_K = 1.345
_ITERATIONS = 8
_RIDGE_M2 = 0.01
"""The gradient's ridge, as a squared spread of positions (10 cm)."""
_LINE_SD_M = 0.1
"""Positions spread less than this across their main direction lie on one line."""


def leg_positions(
    times_s: Sequence[float], report: MotionReport, start: PoseEstimate
) -> tuple[Floats, Floats]:
    """Where dead reckoning puts the bot at each of ``times_s`` during ``report``'s motion."""
    span = report.stopped_s - report.started_s
    xs, ys = np.empty(len(times_s)), np.empty(len(times_s))
    cos_h, sin_h = math.cos(start.heading_rad), math.sin(start.heading_rad)
    for i, t in enumerate(times_s):
        share = 1.0 if span <= 0 else min(max((t - report.started_s) / span, 0.0), 1.0)
        forward, left, _ = displacement(report.motion, share * min(max(report.fraction, 0), 1))
        xs[i] = start.x_m + forward * cos_h - left * sin_h
        ys[i] = start.y_m + forward * sin_h + left * cos_h
    return xs, ys


class Trace:
    """One sender's readings at their dead-reckoned positions, the newest ``keep``."""

    def __init__(self, keep: int) -> None:
        self.keep = keep
        self.x_m: Floats = np.empty(0)
        self.y_m: Floats = np.empty(0)
        self.rssi_dbm: Floats = np.empty(0)

    def __len__(self) -> int:
        return len(self.rssi_dbm)

    def add(self, x_m: Floats, y_m: Floats, rssi_dbm: Sequence[int]) -> None:
        self.x_m = np.concatenate([self.x_m, x_m])[-self.keep :]
        self.y_m = np.concatenate([self.y_m, y_m])[-self.keep :]
        self.rssi_dbm = np.concatenate([self.rssi_dbm, np.asarray(rssi_dbm, float)])[-self.keep :]


@dataclass(frozen=True, slots=True)
class LocalFit:
    """A plane fitted to readings around a place: its level there and its gradient."""

    level_dbm: float
    gradient_db_m: tuple[float, float]
    """dB per metre along x and y of the bot's frame."""
    readings: int
    on_a_line: bool
    """True when the readings lie along one line: no gradient across it is known."""
    at_a_point: bool = False
    """True when the readings lie at one place: no gradient is known."""

    def along(self, heading_rad: float) -> float:
        """The gradient along ``heading_rad``, dB per metre."""
        gx, gy = self.gradient_db_m
        return gx * math.cos(heading_rad) + gy * math.sin(heading_rad)


def local_fit(
    trace: Trace, here: tuple[float, float], radius_m: float, min_readings: int
) -> LocalFit | None:
    """The robust plane fit of ``trace``'s readings within ``radius_m`` of ``here``."""
    dx, dy = trace.x_m - here[0], trace.y_m - here[1]
    inside = dx * dx + dy * dy <= radius_m * radius_m
    n = int(inside.sum())
    if n < min_readings:
        return None
    a = np.column_stack([np.ones(n), dx[inside], dy[inside]])
    r = trace.rssi_dbm[inside]
    ridge = math.sqrt(_RIDGE_M2 * n)
    prior = np.array([[0.0, ridge, 0.0], [0.0, 0.0, ridge]])
    w = np.ones(n)
    coef = np.zeros(3)
    for _ in range(_ITERATIONS):
        sw = np.sqrt(w)
        design = np.vstack([a * sw[:, None], prior])
        target = np.concatenate([r * sw, np.zeros(2)])
        coef = np.linalg.lstsq(design, target, rcond=None)[0]
        res = r - a @ coef
        scale = 1.4826 * float(np.median(np.abs(res - np.median(res))))
        cut = _HUBER_K * max(scale, 0.5)
        w = np.minimum(1.0, cut / np.maximum(np.abs(res), 1e-9))
    spread = np.linalg.eigvalsh(np.cov(np.vstack([dx[inside], dy[inside]])))
    minor, major = (math.sqrt(max(float(v), 0.0)) for v in spread)
    gradient = (float(coef[1]), float(coef[2]))
    return LocalFit(float(coef[0]), gradient, n, minor < _LINE_SD_M, major < _LINE_SD_M)


def mean_fit(fits: Sequence[LocalFit | None]) -> LocalFit | None:
    """The mean level and gradient of several senders' fits (None if any is None)."""
    known = [f for f in fits if f is not None]
    if not known or len(known) != len(fits):
        return None
    return LocalFit(
        float(np.mean([f.level_dbm for f in known])),
        (
            float(np.mean([f.gradient_db_m[0] for f in known])),
            float(np.mean([f.gradient_db_m[1] for f in known])),
        ),
        min(f.readings for f in known),
        all(f.on_a_line for f in known),
        all(f.at_a_point for f in known),
    )


def choose_turn(
    fit: LocalFit | None, heading_rad: float, keep_slope_db_m: float, left: bool
) -> float | None:
    """How far to turn (radians, left positive) for the next leg; None: keep the heading.

    Keep it while the neighbours' gradient along it is below ``keep_slope_db_m``, or
    unknown (no fit, or every reading at one place). Otherwise turn down the gradient;
    when the readings lie on one line, so the gradient across it is unknown, turn a
    right angle instead (``left`` or right), to learn it on the next leg.
    """
    if fit is None or fit.at_a_point or fit.along(heading_rad) < keep_slope_db_m:
        return None
    if fit.on_a_line:
        return math.pi / 2 if left else -math.pi / 2
    gx, gy = fit.gradient_db_m
    return wrap_angle(math.atan2(-gy, -gx) - heading_rad)
