"""A robot's motor calibration: what turns a motion into two PWM duties.

The model (per robot; the seed paper §II.C: motors differ from robot to robot, and a
low battery makes the same command slower):

- **Speed curve.** At duty ``d`` a wheel turns at ``f(d) = v_sat * tanh(k * x / v_sat)``
  metres per second, ``x = max(|d| - deadband_duty, 0)``, signed like ``d``: a stiction
  deadband, a slope ``k`` (``speed_m_s_per_duty``) just above it, and a soft saturation
  at ``v_sat`` (``saturation_speed_m_s``). Two working points fix ``k`` and ``v_sat``
  (:func:`fit_speed_curve`); a very large ``v_sat`` is a straight line.
- **Trim.** The left wheel runs at ``(1 - trim / 2) * f(d)``, the right at
  ``(1 + trim / 2) * f(d)``: positive trim says the left motor is the weaker one, so it
  gets the higher duty. ``f`` is the mean of the two wheels, which is the speed a
  straight drive measures.
- **Turns.** The yaw rate is the difference of the wheel speeds over ``turn_track_m``,
  the track the robot behaves as if it had (skid-steer slip makes it wider than the
  8.5 cm between the tracks, docs/hardware.md §2.3). So a spin at rate ``w`` runs the
  wheels at ``-/+ w * turn_track_m / 2`` and an arc of curvature ``c`` at speed ``v`` at
  ``v -/+ v * c * turn_track_m / 2``.
- **Battery.** Wheel speed is proportional to the battery's voltage. The figures hold at
  ``reference_voltage_v`` (the voltage measured while calibrating); at a measured
  voltage ``V`` the speed asked of the curve is scaled by ``reference_voltage_v / V``,
  kept within ``1 / max_compensation .. max_compensation``. In the curve's straight part
  that is the duty above the deadband scaled by the same factor; scaling the speed keeps
  it exact where the curve bends. With no voltage known there is no compensation.

:meth:`Calibration.duties` turns two wheel speeds into duties in [-1, 1]. A pair that
needs more than full duty is scaled down together (the arc keeps its shape, the robot
goes slower): :attr:`WheelDuties.speed_scale` says by how much.

The defaults are the nominal simulated Zumy on a full battery (docs/hardware.md §2.3,
:mod:`swarm.sim.robot`), so an uncalibrated robot drives as a nominal one would.

Not modelled: a deadband that differs between the wheels, a trim that changes with
speed, and slip that differs between arcs and spins. Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, fields

from swarm.errors import UsageError
from swarm.motion.commands import Drive, Motion, Turn
from swarm.motors import LIPO_2S_FULL_V, MAX_DUTY

__all__ = [
    "FIELD_UNITS",
    "MAX_SATURATION_SPEED_M_S",
    "Calibration",
    "WheelDuties",
    "field_problem",
    "fit_speed_curve",
    "trim_for",
]

MAX_SATURATION_SPEED_M_S = 100.0
"""The largest ``saturation_speed_m_s``: beyond this the curve is a straight line."""

FIELD_UNITS: dict[str, str] = {
    "trim": "left/right balance; positive: the left motor is weaker",
    "deadband_duty": "duty below which a wheel does not turn",
    "speed_m_s_per_duty": "slope of wheel speed against duty above the deadband, m/s",
    "saturation_speed_m_s": "the speed the curve saturates towards, m/s",
    "turn_track_m": "the track width turns behave as if the robot had, m",
    "reference_voltage_v": "battery voltage at which the figures were measured, V",
    "max_compensation": "largest factor the battery compensation scales speeds by",
}
"""Every field, with what it means (the calibration file's comments)."""

_BOUNDS: dict[str, tuple[float, float, bool]] = {
    # name: (low, high, low included); the high bound is always excluded
    "trim": (-0.5, 0.5, False),
    "deadband_duty": (0.0, 0.5, True),
    "speed_m_s_per_duty": (0.0, math.inf, False),
    "saturation_speed_m_s": (0.0, MAX_SATURATION_SPEED_M_S + 1e-9, False),
    "turn_track_m": (0.0, 1.0, False),
    "reference_voltage_v": (0.0, 100.0, False),
    "max_compensation": (1.0, 3.0 + 1e-9, True),
}


def field_problem(name: str, value: object) -> str | None:
    """What is wrong with ``value`` for field ``name`` (None: nothing), in a user's words."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return f"must be a finite number, got {value!r}"
    low, high, low_included = _BOUNDS[name]
    above = value >= low if low_included else value > low
    if above and value < high:
        return None
    left = "[" if low_included else "("
    shown_high = "inf" if math.isinf(high) else f"{high:.4g}"
    shown = str(int(value)) if float(value).is_integer() else repr(value)
    return f"must be within {left}{low:g}, {shown_high}), got {shown}"


@dataclass(frozen=True, slots=True)
class WheelDuties:
    """Duties for the two motors, and the share of the asked speed they deliver."""

    left: float
    right: float
    speed_scale: float = 1.0
    """1, or less when the speed asked for needs more than full duty."""


@dataclass(frozen=True, slots=True)
class Calibration:
    """One robot's motor calibration; see the module docstring."""

    trim: float = 0.0
    deadband_duty: float = 0.02
    speed_m_s_per_duty: float = 0.7548
    saturation_speed_m_s: float = 0.5878
    turn_track_m: float = 0.085
    reference_voltage_v: float = LIPO_2S_FULL_V
    max_compensation: float = 1.3

    def __post_init__(self) -> None:
        for f in fields(self):
            problem = field_problem(f.name, getattr(self, f.name))
            if problem is not None:
                raise UsageError(f"Calibration.{f.name} {problem}")

    # ------------------------------------------------------------ the speed curve

    def speed_at(self, duty: float) -> float:
        """The mean wheel speed at ``duty`` (signed), at the reference voltage."""
        excess = max(abs(duty) - self.deadband_duty, 0.0)
        v_sat = self.saturation_speed_m_s
        return math.copysign(v_sat * math.tanh(self.speed_m_s_per_duty * excess / v_sat), duty)

    @property
    def top_speed_m_s(self) -> float:
        """The mean wheel speed at full duty, at the reference voltage."""
        return self.speed_at(MAX_DUTY)

    def duty_for(self, speed_m_s: float) -> float:
        """The duty at which the mean wheel turns at ``speed_m_s`` (signed); 0 for 0.

        Raises :class:`UsageError` for a speed beyond :attr:`top_speed_m_s`.
        """
        if speed_m_s == 0.0:
            return 0.0
        v_sat = self.saturation_speed_m_s
        ratio = abs(speed_m_s) / v_sat
        if abs(speed_m_s) > self.top_speed_m_s * (1 + 1e-12) or ratio >= 1.0:
            raise UsageError(
                f"{abs(speed_m_s):.3f} m/s is beyond this robot's top speed "
                f"({self.top_speed_m_s:.3f} m/s)"
            )
        duty = self.deadband_duty + v_sat / self.speed_m_s_per_duty * math.atanh(ratio)
        return math.copysign(min(duty, MAX_DUTY), speed_m_s)

    # ------------------------------------------------------------ motions to duties

    def compensation(self, voltage_v: float | None) -> float:
        """The factor speeds are scaled by at battery voltage ``voltage_v``."""
        if voltage_v is None or not voltage_v > 0:
            return 1.0
        ratio = self.reference_voltage_v / voltage_v
        return min(max(ratio, 1.0 / self.max_compensation), self.max_compensation)

    def wheel_speeds(self, motion: Motion) -> tuple[float, float]:
        """The (left, right) ground speeds that run ``motion`` as the robot's model says."""
        half_track = self.turn_track_m / 2.0
        if isinstance(motion, Turn):
            yaw = math.copysign(motion.rate_rad_s, motion.angle_rad)
            return -yaw * half_track, yaw * half_track
        assert isinstance(motion, Drive)
        speed = motion.velocity_m_s
        yaw = speed * motion.curvature_1_m
        return speed - yaw * half_track, speed + yaw * half_track

    def duties(
        self, left_m_s: float, right_m_s: float, voltage_v: float | None = None
    ) -> WheelDuties:
        """Duties that run the wheels at these ground speeds, trimmed and compensated."""
        gain = self.compensation(voltage_v)
        left = left_m_s * gain / (1.0 - self.trim / 2.0)
        right = right_m_s * gain / (1.0 + self.trim / 2.0)
        top = self.top_speed_m_s
        largest = max(abs(left), abs(right))
        scale = 1.0 if largest <= top else top / largest
        return WheelDuties(self.duty_for(left * scale), self.duty_for(right * scale), scale)

    def motion_duties(self, motion: Motion, voltage_v: float | None = None) -> WheelDuties:
        """:meth:`duties` for the wheel speeds of ``motion``."""
        return self.duties(*self.wheel_speeds(motion), voltage_v)


def fit_speed_curve(
    points: Iterable[tuple[float, float]], deadband_duty: float
) -> tuple[float, float]:
    """``(speed_m_s_per_duty, saturation_speed_m_s)`` of the curve through measured
    ``(duty, mean wheel speed)`` points, for a known deadband.

    With one duty the curve is a straight line through that point; with two it passes
    through both (if they bend the right way; else it is the straight line of least
    relative error); with more it is the least-squares fit in relative error.
    Raises :class:`UsageError` for no point, a duty inside the deadband or a speed <= 0.
    """
    pts = [(abs(d) - deadband_duty, abs(v)) for d, v in points]
    if not pts:
        raise UsageError("fitting a speed curve needs at least one measured point")
    for x, v in pts:
        if not (x > 0 and v > 0):
            raise UsageError(f"a speed point must be above the deadband and > 0, got {x}, {v}")
    if len({x for x, _ in pts}) == 1:
        return _slope(pts, 0.0, MAX_SATURATION_SPEED_M_S), MAX_SATURATION_SPEED_M_S
    low, high = math.log(1e-4), math.log(50.0)
    for _ in range(200):  # golden-section search on log(k / v_sat)
        a = high - (high - low) / 1.618033988749895
        b = low + (high - low) / 1.618033988749895
        if _relative_error(pts, math.exp(a)) <= _relative_error(pts, math.exp(b)):
            high = b
        else:
            low = a
    shape = math.exp((low + high) / 2.0)
    v_sat = min(_saturation(pts, shape), MAX_SATURATION_SPEED_M_S)
    slope = _slope(pts, shape, v_sat)
    return slope, v_sat


def _saturation(pts: list[tuple[float, float]], shape: float) -> float:
    """The ``v_sat`` of least squared relative error for ``k / v_sat = shape``."""
    t = [math.tanh(shape * x) / v for x, v in pts]
    return sum(t) / sum(ti * ti for ti in t)


def _slope(pts: list[tuple[float, float]], shape: float, v_sat: float) -> float:
    if v_sat < MAX_SATURATION_SPEED_M_S:
        return shape * v_sat
    ratios = [x / v for x, v in pts]  # capped: the straight line of least relative error
    return sum(ratios) / sum(r * r for r in ratios)


def _relative_error(pts: list[tuple[float, float]], shape: float) -> float:
    v_sat = _saturation(pts, shape)
    return sum((v_sat * math.tanh(shape * x) / v - 1.0) ** 2 for x, v in pts)


def trim_for(imbalance: float, trim: float) -> float:
    """The trim that balances a robot whose wheels, driven with ``trim``, ran with
    ``imbalance = (right - left) / mean`` (from a straight leg's heading change)."""
    if not -2.0 < imbalance < 2.0:
        raise UsageError(f"a wheel imbalance must be within -2..2, got {imbalance}")
    measured = (1.0 + imbalance / 2.0) / (1.0 - imbalance / 2.0)
    commanded = (1.0 + trim / 2.0) / (1.0 - trim / 2.0)
    ratio = measured * commanded  # right gain over left gain of the robot itself
    return 2.0 * (ratio - 1.0) / (ratio + 1.0)
