"""The motor port: how bot code drives a Zumy's two motors, on hardware or in simulation.

A :class:`MotorPort` is the only way bot code moves a robot. Two implementations share
this interface and one contract test suite (``tests/sim/test_motor_port.py``):

- hardware: :class:`swarm.lcm_motor_port.LcmMotorPort` publishes ``fearing.base_cmd`` on
  ``<bot>/base_cmd`` and listens to ``<bot>/carrier_state`` for the battery voltage
  (docs/hardware.md §2.2); the contract suite runs it over ``memq://``;
- simulation: :class:`swarm.sim.motor_port.SimMotorPort` sets the wheel commands of one
  robot in a :class:`swarm.sim.world.World`.

What the interface guarantees:

- ``set_pwm(left, right)`` takes PWM duties in [-1, 1], as ``base_cmd`` carries them.
  A value outside that range, NaN or infinite raises :class:`~swarm.errors.UsageError`
  and sends nothing. It is a ``UsageError`` because the value comes from our own code at
  run time: it is misuse of the interface, not a bad file (a loader that reads trims
  from a file raises ``ConfigError`` naming the file and field) and not a protocol
  error (no radio protocol is involved).
- A command stays in force until the next one. The robot has **no watchdog**: the real
  ``zumy_lcm_node`` keeps running the last command if its sender dies, and the simulated
  robot does the same. The port has no watchdog either.
- ``set_pwm`` and ``stop`` are idempotent: sending the same command again changes
  nothing on the robot. ``stop()`` never raises ``UsageError``; after ``close()``
  it does nothing.
- ``close()`` sends a stop, then releases the port. It is idempotent. After it,
  ``set_pwm`` raises ``UsageError``.
- A failing transport raises :class:`LinkError` (the simulated port never does).
- ``battery_voltage()`` is the last voltage the robot reported (``carrier_state``, about
  2 Hz), or ``None`` before the first report. The port does not judge staleness: if the
  robot's node dies, the last value stays.
- ``last_command`` is the last command handed to the transport. It is not proof that the
  robot received it (LCM over UDP multicast has no acknowledgement).

How the watchdog sits on top (the motor actor, written later): it is the only task that
holds the port; it re-sends its current command every refresh period, which is harmless
because ``set_pwm`` is idempotent and lets a robot that missed a datagram catch up; and
it calls ``stop()`` when the command's lease expires or on any way out.

Ground truth about the robot (its pose, collisions) is never reachable through a port.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from swarm.errors import UsageError

__all__ = [
    "LIPO_2S_EMPTY_V",
    "LIPO_2S_FULL_V",
    "MAX_DUTY",
    "STOP",
    "MotorCommand",
    "MotorPort",
]

MAX_DUTY = 1.0
"""Largest PWM duty magnitude ``base_cmd`` accepts."""

LIPO_2S_FULL_V = 8.4
"""A fully charged 2-cell LiPo (4.2 V per cell)."""

LIPO_2S_EMPTY_V = 6.6
"""An empty 2-cell LiPo (3.3 V per cell); below this the pack must not be used."""


def _float32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _check_duty(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise UsageError(f"{name} PWM must be a number, got {value!r}")
    duty = float(value)
    if not math.isfinite(duty) or abs(duty) > MAX_DUTY:
        raise UsageError(f"{name} PWM must be a finite duty in [-1, 1], got {value!r}")
    return duty


@dataclass(frozen=True, slots=True)
class MotorCommand:
    """A validated pair of PWM duties, each in [-1, 1] (positive drives forward)."""

    left: float
    right: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "left", _check_duty("left", self.left))
        object.__setattr__(self, "right", _check_duty("right", self.right))

    def on_the_wire(self) -> MotorCommand:
        """The command as ``base_cmd`` carries it: each duty rounded to float32."""
        return MotorCommand(_float32(self.left), _float32(self.right))

    @property
    def is_stop(self) -> bool:
        """True when both motors are commanded to zero."""
        return self.left == 0.0 and self.right == 0.0


STOP = MotorCommand(0.0, 0.0)


@runtime_checkable
class MotorPort(Protocol):
    """Drive one robot's two motors and read its battery. See the module for the contract."""

    @property
    def last_command(self) -> MotorCommand | None:
        """The last command sent through this port, or ``None`` if none was."""
        ...

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has been called."""
        ...

    async def set_pwm(self, left: float, right: float) -> None:
        """Run the motors at these duties until the next command."""
        ...

    async def stop(self) -> None:
        """Command both motors to zero. Does nothing once closed."""
        ...

    def battery_voltage(self) -> float | None:
        """The last reported battery voltage in volts, or ``None`` before any report."""
        ...

    async def close(self) -> None:
        """Stop the motors and release the port. Idempotent."""
        ...
