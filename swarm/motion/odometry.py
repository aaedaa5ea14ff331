"""Dead reckoning: where a bot believes it is, from what it commanded.

A bot has no way to see where it is; it knows what it asked its motors for and how much
of each motion ran (a :class:`~swarm.motion.commands.MotionReport`). A
:class:`PoseEstimate` is the pose that follows from those, in the bot's own frame: it
starts at the origin with heading 0 (along +x; angles counter-clockwise, radians).

- A drive of signed length ``s = fraction * planned_m`` along an arc of curvature ``c``
  turns the heading by ``c * s`` and moves the bot along the exact arc (a straight line
  when ``c`` is 0); a turn on the spot changes only the heading.
- Every motion counts with the share of it that ran, however it ended (done, stopped,
  preempted, lease expired, failed), so a motion cut short moves the estimate as far as
  the motor actor believes the robot went.

The uncertainty is a rough, isotropic figure, not a covariance: ``heading_sd_rad`` grows
as a random walk with the distance driven and the angle turned, plus a share of each
turn (the calibration's turn error); ``position_sd_m`` grows with a share of each
distance (the speed calibration's error), with the distance driven times the heading
uncertainty at its start, and with the heading random walk along the leg. The default
:class:`OdometryNoise` is the simulated floor (:class:`swarm.sim.scene.Floor`) and the
spread left after calibration (docs/motion.md); these are estimates.

*Within* a motion, :func:`motion_share` says how much of it had run by a given time, for
motors that follow their command with a first-order lag (the simulated robot's,
:mod:`swarm.sim.robot`): from the report's ``started_s`` and ``stopped_s`` alone. The lag
changes when the robot moves, not how far: the distance lost spinning up is made up
coasting, so the endpoint above needs no lag. Fitting RSSI against the heading during a
spin needs the timing (at 6 rad/s a lag of 0.08 s is 0.48 rad).

Not modelled: wheel slip, a robot held back by a wall (the estimate keeps going), and a
drive by duration that the battery or top speed made slower than commanded. Pure: no
I/O, no clock, no randomness (numpy for arrays of times).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from swarm.arrays import wrap_angle
from swarm.errors import UsageError
from swarm.motion.commands import Drive, Motion, MotionReport, Turn

__all__ = [
    "ORIGIN",
    "OdometryNoise",
    "PoseEstimate",
    "dead_reckon",
    "displacement",
    "motion_share",
]

_STRAIGHT = 1e-9  # below this turn (rad) an arc is a straight line


@dataclass(frozen=True, slots=True)
class OdometryNoise:
    """How fast the uncertainty of a dead-reckoned pose grows (estimates; see module)."""

    distance_sd_fraction: float = 0.02
    """Error of a driven distance, as a share of it (speed calibration)."""
    heading_sd_rad_per_sqrt_m: float = 0.05
    """Heading random walk per square root of metre driven (the floor)."""
    turn_sd_fraction: float = 0.02
    """Error of a turn, as a share of its angle (turn calibration)."""
    turn_sd_rad_per_sqrt_rad: float = 0.05
    """Heading random walk per square root of radian turned (the floor)."""

    def __post_init__(self) -> None:
        for name in (
            "distance_sd_fraction",
            "heading_sd_rad_per_sqrt_m",
            "turn_sd_fraction",
            "turn_sd_rad_per_sqrt_rad",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UsageError(f"OdometryNoise.{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True, slots=True)
class PoseEstimate:
    """A dead-reckoned pose in the bot's own frame, with a rough uncertainty."""

    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    """In [-pi, pi)."""
    position_sd_m: float = 0.0
    heading_sd_rad: float = 0.0
    travelled_m: float = 0.0
    """Path length driven (turns on the spot add nothing)."""
    turned_rad: float = 0.0
    """Total heading change, unwrapped (left positive)."""

    def advance(
        self, motion: Motion, fraction: float = 1.0, noise: OdometryNoise | None = None
    ) -> PoseEstimate:
        """The estimate after ``fraction`` (0..1) of ``motion`` ran."""
        if not 0.0 <= fraction <= 1.0:
            raise UsageError(f"a motion's fraction must be within 0..1, got {fraction}")
        n = noise if noise is not None else OdometryNoise()
        forward, left, turn = displacement(motion, fraction)
        cos_h, sin_h = math.cos(self.heading_rad), math.sin(self.heading_rad)
        path = 0.0 if isinstance(motion, Turn) else abs(_path_m(motion, fraction))
        heading_var = (
            self.heading_sd_rad**2
            + n.heading_sd_rad_per_sqrt_m**2 * path
            + n.turn_sd_rad_per_sqrt_rad**2 * abs(turn)
            + (n.turn_sd_fraction * turn) ** 2
        )
        position_var = (
            self.position_sd_m**2
            + (n.distance_sd_fraction * path) ** 2
            + (path * self.heading_sd_rad) ** 2
            + n.heading_sd_rad_per_sqrt_m**2 * path**3 / 3.0
        )
        return PoseEstimate(
            self.x_m + forward * cos_h - left * sin_h,
            self.y_m + forward * sin_h + left * cos_h,
            wrap_angle(self.heading_rad + turn),
            math.sqrt(position_var),
            math.sqrt(heading_var),
            self.travelled_m + path,
            self.turned_rad + turn,
        )

    def integrate(self, report: MotionReport, noise: OdometryNoise | None = None) -> PoseEstimate:
        """The estimate after the motion that ``report`` tells of."""
        return self.advance(report.motion, min(max(report.fraction, 0.0), 1.0), noise)

    def relative(self, x_m: float, y_m: float) -> tuple[float, float]:
        """``(distance_m, bearing_rad)`` of the point (x_m, y_m) of this frame: how far,
        and how much to turn left (in [-pi, pi)) to face it."""
        dx, dy = x_m - self.x_m, y_m - self.y_m
        return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - self.heading_rad)

    def reset_uncertainty(self) -> PoseEstimate:
        """The same pose, known exactly (after an external fix)."""
        return replace(self, position_sd_m=0.0, heading_sd_rad=0.0)


ORIGIN = PoseEstimate()
"""Where every bot believes it starts."""


def _path_m(motion: Drive, fraction: float) -> float:
    return fraction * motion.planned_m


def displacement(motion: Motion, fraction: float = 1.0) -> tuple[float, float, float]:
    """``(forward_m, left_m, turn_rad)``: where ``fraction`` of ``motion`` takes a bot,
    in the frame it started in (exact for arcs and turns)."""
    if isinstance(motion, Turn):
        return 0.0, 0.0, fraction * motion.angle_rad
    s = _path_m(motion, fraction)
    turn = motion.curvature_1_m * s
    if abs(turn) < _STRAIGHT:
        return s, 0.0, turn
    radius = 1.0 / motion.curvature_1_m
    return radius * math.sin(turn), radius * (1.0 - math.cos(turn)), turn


def dead_reckon(
    reports: Iterable[MotionReport],
    start: PoseEstimate = ORIGIN,
    noise: OdometryNoise | None = None,
) -> PoseEstimate:
    """The estimate after every motion in ``reports``, in order, from ``start``."""
    estimate = start
    for report in reports:
        estimate = estimate.integrate(report, noise)
    return estimate


def motion_share(
    times_s: npt.ArrayLike, started_s: float, stopped_s: float, lag_s: float
) -> npt.NDArray[np.float64]:
    """The share (0..1) of a motion's displacement covered by each of ``times_s``.

    The motors were commanded from ``started_s`` to ``stopped_s`` and follow the command
    with a first-order lag of time constant ``lag_s`` (0: none): the speed relaxes toward
    the command, then coasts down after the stop. The share is 1 only once the coast is
    over (exactly 1 with no lag), and 0 before the start.
    """
    if not (math.isfinite(lag_s) and lag_s >= 0):
        raise UsageError(f"a motor lag must be finite and >= 0, got {lag_s}")
    if not stopped_s >= started_s:
        raise UsageError(f"a motion cannot stop ({stopped_s}) before it starts ({started_s})")
    t = np.asarray(times_s, dtype=np.float64)
    on_s = stopped_s - started_s
    if on_s <= 0:
        return np.asarray(t >= started_s, dtype=np.float64)
    running = np.clip(t - started_s, 0.0, on_s)
    coasting = np.maximum(t - stopped_s, 0.0)
    if lag_s == 0:
        return np.asarray(running / on_s, dtype=np.float64)
    covered = running - lag_s * (1.0 - np.exp(-running / lag_s))
    speed_at_stop = 1.0 - math.exp(-on_s / lag_s)
    covered = covered + lag_s * speed_at_stop * (1.0 - np.exp(-coasting / lag_s))
    return np.asarray(np.clip(covered / on_s, 0.0, 1.0), dtype=np.float64)
