"""A simulated Zumy: per-robot parameters, motor response and battery, as pure functions.

This module holds no state and never reads a clock. :class:`swarm.sim.world.World` keeps
the state of every robot in numpy arrays and calls the vectorised functions here, for
every robot and a whole block of sub-steps at once (:mod:`swarm.sim.substeps`).

Model (every number has its source next to it in :class:`RobotParams`):

- **Drive.** Differential drive from two PWM duties in [-1, 1], as the LCM ``base_cmd``
  message carries them (``left_cmd``, ``right_cmd``). A wheel's steady ground speed is
  ``gain * sign(d) * v_sat * tanh(k * max(|d| - deadband, 0) / v_sat) * V / 8.4 V``: a
  small stiction deadband, a slope ``k`` at low duty and a soft saturation at top speed,
  all proportional to the battery's terminal voltage ``V``. Body speed is the mean of the
  wheels, yaw rate their difference over the track, times a per-robot ``turn_gain``
  (skid-steer slip).
- **Motor lag.** Each wheel follows its target speed with a first-order lag, so a stopped
  robot coasts for a few tens of milliseconds. For a linear lag the distance lost while
  spinning up equals the distance coasted after the stop, so "drive for T seconds" still
  covers ``v * T``.
- **Calibration.** With the nominal parameters on a full battery: 0.133 m/s at 0.20 PWM
  (about 0.13 m/s), 0.50 m/s at full PWM (0.4 to 0.6 m/s, an estimate) and 90° in 0.564 s
  at ±0.18 PWM (about 0.55 s, 164°/s, track 8.5 cm); the figures are those of
  docs/hardware.md §2.3.
  No curve through the origin meets both the 0.13 m/s and the 164°/s figures exactly
  (they imply 0.135 m/s at 0.20 PWM); this one misses each by about 2 %.
- **Mismatch.** Each wheel has its own ``gain``, so a "straight" command curves unless
  trimmed (seed §II.C.1). The authors' one known trim, left 0.22 / right 0.20
  (docs/hardware.md §2.3), balances a left wheel about 10 % weaker than the right.
- **Battery.** A 2-cell LiPo: open-circuit voltage from a typical discharge curve, 8.4 V
  full to 6.6 V empty, minus ``current * internal_resistance``. Charge drains with an
  idle current (ODROID-U3, mbed, XBee) plus a current proportional to each motor's duty.
  A robot on a low battery runs slower with the same command (seed §II.C.2). An empty
  pack (charge 0) cuts out: the wheels stop and the robot no longer reports its voltage.

Not modelled: wheel slip on acceleration, stall current against a wall, motor heating,
the regulator's brown-out curve, and any dependence of turn error on the floor position.
The current and capacity figures are estimates, not measurements of a Zumy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from swarm.arrays import FloatArray
from swarm.errors import UsageError
from swarm.motors import LIPO_2S_FULL_V
from swarm.sim.scene import Floor

__all__ = [
    "CELL_OCV_CURVE",
    "REFERENCE_VOLTAGE_V",
    "Pose",
    "RobotParams",
    "body_motion",
    "displacement",
    "pack_voltage_v",
    "wheel_speed_m_s",
]


REFERENCE_VOLTAGE_V = LIPO_2S_FULL_V
"""Terminal voltage at which the speed calibration holds (a full pack)."""

CELL_OCV_CURVE: tuple[tuple[float, ...], tuple[float, ...]] = (
    (0.00, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00),
    (3.30, 3.55, 3.65, 3.71, 3.74, 3.77, 3.81, 3.85, 3.91, 3.99, 4.08, 4.20),
)
"""(state of charge, open-circuit volts per cell): a typical LiPo discharge curve at low
C-rate (estimate). Two cells in series give 6.6 V empty to 8.4 V full."""


@dataclass(frozen=True, slots=True)
class Pose:
    """Where a robot is: centre in metres, heading in radians (0 = +x, counter-clockwise)."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Everything that makes one simulated Zumy differ from another.

    Defaults are the *nominal* robot: no left/right mismatch, perfect turns, a full
    battery. :meth:`draw` makes a slightly different robot from a seeded generator.
    """

    radius_m: float = 0.05
    """Robots are discs (the Zumo chassis is about 10 x 9 cm)."""
    track_m: float = 0.085
    """Distance between the tracks (docs/hardware.md §2.3)."""
    saturation_speed_m_s: float = 0.5878
    """Asymptote of the tanh speed curve; gives 0.50 m/s at full duty (fitted, see module)."""
    low_duty_gain_m_s: float = 0.7548
    """Slope of speed against duty just above the deadband (fitted, see module)."""
    deadband_duty: float = 0.02
    """Duty below which a wheel does not turn (stiction; estimate: the authors drove as
    low as 0.14 without trouble, docs/hardware.md §6.1)."""
    left_gain: float = 1.0
    """Strength of the left motor relative to nominal (seed §II.C.1)."""
    right_gain: float = 1.0
    """Strength of the right motor relative to nominal (seed §II.C.1)."""
    turn_gain: float = 1.0
    """Yaw rate achieved over the ideal differential-drive yaw rate (skid-steer slip; a
    systematic turn-angle error, seed §II.C)."""
    motor_time_constant_s: float = 0.08
    """First-order lag of a wheel's speed (estimate for a 75:1 gearmotor)."""
    battery_capacity_mah: float = 1000.0
    """Usable capacity of the 2-cell LiPo (estimate)."""
    initial_charge: float = 1.0
    """State of charge at t = 0, from 0 (empty) to 1 (full)."""
    idle_current_a: float = 0.45
    """Current with the motors off: ODROID-U3, mbed, XBee, about 3.3 W (estimate)."""
    motor_current_a: float = 0.6
    """Current of one motor at full duty; scales with |duty| (estimate)."""
    internal_resistance_ohm: float = 0.1
    """Pack resistance: the terminal voltage sags under load (estimate)."""
    voltage_noise_v: float = 0.01
    """Standard deviation of the reported battery voltage (mbed ADC; estimate)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise UsageError(f"RobotParams.{f.name}: must be finite, got {value!r}")
        positive = (
            "radius_m",
            "track_m",
            "saturation_speed_m_s",
            "low_duty_gain_m_s",
            "left_gain",
            "right_gain",
            "turn_gain",
            "motor_time_constant_s",
            "battery_capacity_mah",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise UsageError(f"RobotParams.{name}: must be > 0, got {getattr(self, name)}")
        non_negative = (
            "idle_current_a",
            "motor_current_a",
            "internal_resistance_ohm",
            "voltage_noise_v",
        )
        for name in non_negative:
            if getattr(self, name) < 0:
                raise UsageError(f"RobotParams.{name}: must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.deadband_duty < 1.0:
            raise UsageError(
                f"RobotParams.deadband_duty: must be in [0, 1), got {self.deadband_duty}"
            )
        if not 0.0 <= self.initial_charge <= 1.0:
            raise UsageError(
                f"RobotParams.initial_charge: must be in [0, 1], got {self.initial_charge}"
            )

    @property
    def top_speed_m_s(self) -> float:
        """Highest wheel speed this robot reaches (full duty, full battery, stronger wheel)."""
        gain = max(self.left_gain, self.right_gain)
        return float(gain * self.saturation_speed_m_s)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> RobotParams:
        """A robot that differs a little from nominal, as the seed's robots did.

        - overall motor strength ~ N(1, 0.05), clipped to [0.85, 1.15] (seed §II.C.1:
          "motor strength varies across different robots"; spread an estimate);
        - left/right mismatch m ~ N(0, 0.06), clipped to ±0.15, with left gain
          ``s * (1 + m / 2)`` and right gain ``s * (1 - m / 2)``: the authors' trim
          (docs/hardware.md §2.3, left 0.22 / right 0.20) means m ≈ -0.1 on that bot, 1.7 σ here;
        - turn gain ~ N(1, 0.04), clipped to [0.9, 1.1] (seed §II.C: "achieving perfect
          turn ... is almost impossible"; about 3.6° on a 90° turn);
        - deadband ~ N(0.02, 0.005), clipped to [0, 0.05] (estimate);
        - capacity ~ N(1000, 50) mAh (estimate);
        - initial charge ~ U(0.85, 1.0) (seed §II.C.2: "we always ensure the moving bot is
          high on battery").

        Exactly six draws are taken from ``rng``, in a fixed order.
        """
        strength = float(np.clip(rng.normal(1.0, 0.05), 0.85, 1.15))
        mismatch = float(np.clip(rng.normal(0.0, 0.06), -0.15, 0.15))
        turn_gain = float(np.clip(rng.normal(1.0, 0.04), 0.9, 1.1))
        deadband = float(np.clip(rng.normal(0.02, 0.005), 0.0, 0.05))
        capacity = float(np.clip(rng.normal(1000.0, 50.0), 800.0, 1200.0))
        charge = float(rng.uniform(0.85, 1.0))
        return cls(
            left_gain=strength * (1.0 + mismatch / 2.0),
            right_gain=strength * (1.0 - mismatch / 2.0),
            turn_gain=turn_gain,
            deadband_duty=deadband,
            battery_capacity_mah=capacity,
            initial_charge=charge,
        )


def wheel_speed_m_s(
    duty: FloatArray,
    *,
    gain: FloatArray,
    deadband_duty: FloatArray,
    low_duty_gain_m_s: FloatArray,
    saturation_speed_m_s: FloatArray,
    voltage_v: FloatArray,
) -> FloatArray:
    """Steady ground speed of wheels at ``duty`` (element-wise; all arrays one shape).

    Odd in ``duty``, zero inside the deadband, proportional to ``voltage_v``.
    """
    excess = np.maximum(np.abs(duty) - deadband_duty, 0.0)
    curve = saturation_speed_m_s * np.tanh(low_duty_gain_m_s * excess / saturation_speed_m_s)
    result: FloatArray = np.sign(duty) * gain * curve * (voltage_v / REFERENCE_VOLTAGE_V)
    return result


def body_motion(
    wheel_v_m_s: FloatArray,
    *,
    track_m: FloatArray,
    turn_gain: FloatArray,
    dt_s: float,
    floor: Floor,
    normal: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Differential drive over one sub-step: body speed (...) and heading change (...).

    ``wheel_v_m_s`` is (..., 2), left then right; the other arrays broadcast against
    its leading axes. ``normal`` holds standard normal draws for the floor's heading
    noise (see :class:`swarm.sim.scene.Floor`), one per robot and sub-step.
    """
    speed: FloatArray = np.mean(wheel_v_m_s, axis=-1)
    turn = (wheel_v_m_s[..., 1] - wheel_v_m_s[..., 0]) / track_m * turn_gain * dt_s
    variance = floor.heading_noise_rad_per_sqrt_m**2 * np.abs(
        speed
    ) * dt_s + floor.turn_noise_rad_per_sqrt_rad**2 * np.abs(turn)
    noisy: FloatArray = turn + np.sqrt(variance) * normal
    return speed, noisy


def displacement(
    speed_m_s: FloatArray, heading_rad: FloatArray, turn_rad: FloatArray, dt_s: float
) -> FloatArray:
    """The displacement (..., 2) over one sub-step at ``speed_m_s`` from ``heading_rad``
    while the heading changes by ``turn_rad``: along the mid-step heading."""
    mid = heading_rad + turn_rad / 2.0
    step: FloatArray = (speed_m_s * dt_s)[..., None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1)
    return step


def pack_voltage_v(
    charge: FloatArray, current_a: FloatArray, resistance_ohm: FloatArray
) -> FloatArray:
    """Terminal voltage of a 2-cell pack at state of ``charge`` (0..1) delivering ``current_a``."""
    ocv = 2.0 * np.interp(charge, CELL_OCV_CURVE[0], CELL_OCV_CURVE[1])
    result: FloatArray = ocv - current_a * resistance_ohm
    return result
