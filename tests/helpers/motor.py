"""A simulated robot for motor tests: a one-robot world that follows the loop's clock.

:class:`Rig` holds a :class:`~swarm.sim.world.World` with one robot and a
:class:`RecordingPort` on it, a :class:`~swarm.sim.motor_port.SimMotorPort` that
advances the world to the running loop's time before every command, counts commands,
and can be told to fail. Tests read the ground truth through :meth:`Rig.truth_pose`,
:meth:`Rig.commanded` and :meth:`Rig.moving`, which bring the world up to date first;
the motor actor only ever gets the port.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field

import numpy as np

from swarm.errors import LinkError
from swarm.motors import MotorCommand
from swarm.sim.motor_port import SimMotorPort
from swarm.sim.robot import Pose, RobotParams
from swarm.sim.scene import Floor, RobotStart, Scene
from swarm.sim.world import World

ROBOT = "1"


class RecordingPort:
    """A :class:`~swarm.motors.MotorPort` over a :class:`SimMotorPort` that records every
    command and raises ``LinkError`` on ``set_pwm`` (and on ``stop``) once told to."""

    def __init__(self, inner: SimMotorPort) -> None:
        self.inner = inner
        self.commands: list[tuple[float, MotorCommand]] = []
        self.stops: list[float] = []
        self.fail_set = False
        self.fail_stop = False

    @property
    def last_command(self) -> MotorCommand | None:
        return self.inner.last_command

    @property
    def closed(self) -> bool:
        return self.inner.closed

    async def set_pwm(self, left: float, right: float) -> None:
        if self.fail_set:
            raise LinkError("test: the LCM socket is gone")
        await self.inner.set_pwm(left, right)
        self.commands.append((asyncio.get_running_loop().time(), MotorCommand(left, right)))

    async def stop(self) -> None:
        self.stops.append(asyncio.get_running_loop().time())
        if self.fail_stop:
            raise LinkError("test: the LCM socket is gone")
        await self.inner.stop()

    def battery_voltage(self) -> float | None:
        return self.inner.battery_voltage()

    async def close(self) -> None:
        await self.inner.close()


@dataclass
class Rig:
    world: World
    port: RecordingPort = field(init=False)

    def __post_init__(self) -> None:
        self.port = RecordingPort(
            SimMotorPort.for_robot(self.world, ROBOT, before_command=self.sync)
        )

    def sync(self) -> None:
        now = asyncio.get_running_loop().time()
        if now > self.world.now_s:
            self.world.advance_to(now)

    def truth_pose(self) -> Pose:
        self.sync()
        return self.world.truth.pose(ROBOT)

    def commanded(self) -> tuple[float, float]:
        self.sync()
        left, right = self.world.truth.wheel_commands()[0]
        return float(left), float(right)

    def moving(self) -> bool:
        self.sync()
        return bool(self.world.truth.moving()[0])


def rig(params: RobotParams | None = None, *, noise: bool = False, seed: int = 0) -> Rig:
    """A robot at (2, 2) facing +x in an empty 6 m x 4 m room; the nominal robot and a
    noiseless floor unless told otherwise. Build it inside the running loop (time 0)."""
    floor = Floor() if noise else Floor(0.0, 0.0)
    scene = Scene(6.0, 4.0, robots=(RobotStart(ROBOT, 2.0, 2.0, 0.0),), floor=floor)
    world = World(scene, rng=np.random.default_rng(seed), params=[params or RobotParams()])
    return Rig(world)


async def seconds_until_stopped(r: Rig, *, step_s: float = 0.01, limit_s: float = 60.0) -> float:
    """Poll the truth every ``step_s`` until the robot's wheels are commanded to zero; how
    long that took (``limit_s`` if never)."""
    loop = asyncio.get_running_loop()
    begin = loop.time()
    for _ in range(round(limit_s / step_s)):
        if r.commanded() == (0.0, 0.0):
            break
        await asyncio.sleep(step_s)
    return loop.time() - begin
