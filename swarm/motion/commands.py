"""The motions a behaviour asks the motor actor for, and the report of how each ended.

Pure values. A :class:`Drive` goes a distance, or for a duration, at a speed (negative
distance or speed: backwards), along an arc of constant curvature (0: straight). A
:class:`Turn` turns on the spot by an angle (positive: counter-clockwise, to the left) at
a rate. Units are in the field names; angles are radians.

What a bot knows of where it is comes from these commands (dead reckoning from what it
commanded), never from the world: a :class:`MotionReport` says what was commanded, how
much of it ran (``fraction``) and when.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable
from dataclasses import dataclass

from swarm.errors import UsageError

__all__ = ["Drive", "Motion", "MotionDone", "MotionReport", "MotionStatus", "Turn"]


def _finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise UsageError(f"{name} must be a finite number, got {value!r}")


def _answer_after(value: float | None) -> None:
    if value is not None:
        _finite("answer_after_s", value)
        if value < 0:
            raise UsageError(f"a motion's answer_after_s must be >= 0, got {value}")


@dataclass(frozen=True, slots=True)
class Drive:
    """Drive ``distance_m`` (or for ``duration_s``) at ``speed_m_s`` along an arc.

    Exactly one of ``distance_m`` and ``duration_s`` is given. The sign of the distance
    (or, with a duration, of the speed) is the direction; ``speed_m_s`` is a magnitude
    when a distance is given. ``curvature_1_m`` is 1/radius, positive to the left.
    """

    speed_m_s: float
    distance_m: float | None = None
    duration_s: float | None = None
    curvature_1_m: float = 0.0
    answer_after_s: float | None = None
    """How soon after the stop the motion is answered (None: when the robot is at rest,
    the motor actor's settle time; never later than that). A behaviour that reads while
    moving need not wait for the wheels to coast to rest."""

    def __post_init__(self) -> None:
        if (self.distance_m is None) == (self.duration_s is None):
            raise UsageError("a Drive needs exactly one of distance_m and duration_s")
        _answer_after(self.answer_after_s)
        _finite("speed_m_s", self.speed_m_s)
        _finite("curvature_1_m", self.curvature_1_m)
        if self.distance_m is not None:
            _finite("distance_m", self.distance_m)
            if not self.speed_m_s > 0:
                raise UsageError(f"a Drive by distance needs a speed > 0, got {self.speed_m_s}")
        if self.duration_s is not None:
            _finite("duration_s", self.duration_s)
            if self.duration_s < 0:
                raise UsageError(f"a Drive's duration must be >= 0, got {self.duration_s}")

    @property
    def velocity_m_s(self) -> float:
        """The signed speed along the path."""
        if self.distance_m is not None:
            return math.copysign(self.speed_m_s, self.distance_m)
        return self.speed_m_s

    @property
    def planned_s(self) -> float:
        """How long the motion lasts as commanded."""
        if self.duration_s is not None:
            return self.duration_s
        assert self.distance_m is not None
        return abs(self.distance_m) / self.speed_m_s

    @property
    def planned_m(self) -> float:
        """The signed distance as commanded."""
        return self.velocity_m_s * self.planned_s


@dataclass(frozen=True, slots=True)
class Turn:
    """Turn on the spot by ``angle_rad`` (positive: left) at ``rate_rad_s`` (> 0)."""

    angle_rad: float
    rate_rad_s: float = math.radians(164.0)
    answer_after_s: float | None = None
    """As :attr:`Drive.answer_after_s`."""

    def __post_init__(self) -> None:
        _answer_after(self.answer_after_s)
        _finite("angle_rad", self.angle_rad)
        _finite("rate_rad_s", self.rate_rad_s)
        if not self.rate_rad_s > 0:
            raise UsageError(f"a Turn needs a rate > 0, got {self.rate_rad_s}")

    @property
    def planned_s(self) -> float:
        return abs(self.angle_rad) / self.rate_rad_s


Motion = Drive | Turn


class MotionStatus(enum.Enum):
    """How a motion ended."""

    DONE = "done"
    """It ran as commanded, and the robot has settled."""
    STOPPED = "stopped"
    """A stop was asked for before it was done."""
    PREEMPTED = "preempted"
    """A newer motion replaced it."""
    LEASE_EXPIRED = "lease_expired"
    """Its lease was not renewed in time: the watchdog stopped the robot."""
    FAILED = "failed"
    """The motor port failed (a LinkError); the robot may not have moved as commanded."""


@dataclass(frozen=True, slots=True)
class MotionReport:
    """How motion ``motion_id`` ended: what was commanded, how much of it ran, and when.

    ``fraction`` is the share of the commanded motion that ran before the stop (1 when
    DONE); ``started_s`` and ``stopped_s`` are when the motors were started and stopped,
    ``settled_s`` when the report was made (after the settle time).
    """

    motion_id: int
    motion: Motion
    status: MotionStatus
    started_s: float
    stopped_s: float
    settled_s: float
    fraction: float


@dataclass(frozen=True, slots=True)
class MotionDone:
    """The motor actor's answer to a move: the request's ``tag`` and how the motion ended."""

    tag: Hashable
    report: MotionReport
