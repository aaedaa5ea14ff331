"""The simulated motor port: a bot's motor commands drive its robot in a World.

:class:`SimMotorPort` implements :class:`swarm.motors.MotorPort` over one robot's
:class:`swarm.sim.world.Actuator`. It does not advance the world: whoever runs the
simulation clock does. A command set here takes effect at the world's next sub-step and
stays in force until the next one (the robot has no watchdog).

Like the LCM link, duties are sent as float32 (``base_cmd`` fields are ``float``), and the
battery voltage is the robot's last report (``carrier_state``, about 2 Hz), ``None``
before its first. The port holds only the actuator, so robot code that is given a port
cannot reach the world's ground truth through it. It never raises ``LinkError``.

Whoever advances the world may pass ``before_command``, called before every command is
applied: :class:`swarm.sim.simworld.SimWorld` brings the world up to the loop's time
there, so a command takes effect when it was sent rather than at the world's last tick.
"""

from __future__ import annotations

from collections.abc import Callable

from swarm.errors import UsageError
from swarm.motors import STOP, MotorCommand
from swarm.sim.world import Actuator, World

__all__ = ["SimMotorPort"]


class SimMotorPort:
    """A :class:`swarm.motors.MotorPort` for one simulated robot."""

    def __init__(
        self, actuator: Actuator, *, before_command: Callable[[], None] | None = None
    ) -> None:
        self._actuator = actuator
        self._before_command = before_command
        self._last: MotorCommand | None = None
        self._closed = False

    @classmethod
    def for_robot(
        cls, world: World, robot: str, *, before_command: Callable[[], None] | None = None
    ) -> SimMotorPort:
        """The port of the robot named ``robot`` in ``world``."""
        return cls(world.actuator(robot), before_command=before_command)

    @property
    def robot(self) -> str:
        """The name of the robot this port drives."""
        return self._actuator.name

    @property
    def last_command(self) -> MotorCommand | None:
        return self._last

    @property
    def closed(self) -> bool:
        return self._closed

    async def set_pwm(self, left: float, right: float) -> None:
        if self._closed:
            raise UsageError(f"motor port of robot {self.robot!r} is closed")
        self._send(MotorCommand(left, right))

    async def stop(self) -> None:
        if not self._closed:
            self._send(STOP)

    def battery_voltage(self) -> float | None:
        return self._actuator.reported_voltage()

    async def close(self) -> None:
        if not self._closed:
            self._send(STOP)
            self._closed = True

    def _send(self, command: MotorCommand) -> None:
        wire = command.on_the_wire()
        if self._before_command is not None:
            self._before_command()
        self._actuator.command(wire.left, wire.right)
        self._last = wire
