"""Where the calibration's legs are measured: the simulated world, or an operator.

- :class:`SimulatedStation` is the experimenter in the simulated world: before each leg
  it puts the robot back on the start pose by hand (as :mod:`swarm.survey_stations`
  does), and after it reads the robot's true pose. The motor actor gets only the
  robot's :class:`~swarm.sim.motor_port.SimMotorPort`; the ground truth stays here.
  :func:`simulated_station` builds the world of bot N for a seed: one robot drawn with
  its built-in mismatch (:meth:`~swarm.sim.robot.RobotParams.draw`,
  :func:`simulated_robot`) on the default floor, alone in the default 6 m x 4 m room.
- :class:`OperatorStation` drives any :class:`~swarm.motors.MotorPort` and asks the
  operator what they measured with a tape: where the robot's centre ended (along the
  line it faced, and to the left of it) and how far it turned.

Guaranteed: the simulated station advances its world to the loop's time before every
motor command and every reading of the truth, so commands take effect when they are
sent. An operator's answer that is no number is asked again, saying why.
Not guaranteed: an operator's accuracy (a tape gives centimetres and a few degrees;
more repeats help).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable
from dataclasses import replace

import numpy as np

from swarm.arrays import wrap_angle
from swarm.calibrate import Placement
from swarm.motors import MotorPort
from swarm.sim.motor_port import SimMotorPort
from swarm.sim.robot import Pose, RobotParams
from swarm.sim.scene import Floor, RobotStart, default_scene
from swarm.sim.world import World

__all__ = [
    "START_POSE",
    "OperatorStation",
    "SimulatedStation",
    "simulated_robot",
    "simulated_station",
]

START_POSE = Pose(1.5, 2.0, 0.0)
"""Where the simulated robot starts every leg: room to curve either way, 4 m ahead."""


def simulated_robot(seed: int, bot: int) -> RobotParams:
    """Bot ``bot``'s robot in the simulated worlds of ``seed``: drawn with its mismatch."""
    return RobotParams.draw(np.random.default_rng(np.random.SeedSequence([seed, bot])))


class SimulatedStation:
    """The experimenter in a simulated world (see the module docstring)."""

    def __init__(self, world: World, robot: str, start: Pose = START_POSE) -> None:
        self.world = world
        self.robot = robot
        self.start = start
        self._origin_s: float | None = None
        self._port = SimMotorPort.for_robot(world, robot, before_command=self._sync)
        self._from = start

    @property
    def port(self) -> MotorPort:
        return self._port

    def _sync(self) -> None:
        now = asyncio.get_running_loop().time()
        if self._origin_s is None:
            self._origin_s = now - self.world.now_s
        self.world.advance_to(max(self.world.now_s, now - self._origin_s))

    def _pose(self) -> Pose:
        self._sync()
        return self.world.truth.pose(self.robot)

    async def start_leg(self, description: str) -> None:
        self._sync()
        s = self.start
        self.world.place(self.robot, s.x_m, s.y_m, s.heading_rad)
        self._from = self._pose()

    async def measure_drive(self) -> Placement:
        now, start = self._pose(), self._from
        dx, dy = now.x_m - start.x_m, now.y_m - start.y_m
        cos_h, sin_h = math.cos(start.heading_rad), math.sin(start.heading_rad)
        return Placement(
            dx * cos_h + dy * sin_h,
            -dx * sin_h + dy * cos_h,
            wrap_angle(now.heading_rad - start.heading_rad),
        )

    async def measure_turn(self, commanded_rad: float) -> float:
        turned = self._pose().heading_rad - self._from.heading_rad
        return commanded_rad + wrap_angle(turned - commanded_rad)


def simulated_station(seed: int, bot: int, *, floor: Floor | None = None) -> SimulatedStation:
    """Bot ``bot`` of seed ``seed``, alone in the default room (see the module docstring),
    on the default floor or ``floor``."""
    name = str(bot)
    s = START_POSE
    scene = default_scene().with_robots([RobotStart(name, s.x_m, s.y_m, s.heading_rad)])
    if floor is not None:
        scene = replace(scene, floor=floor)
    rng = np.random.default_rng(np.random.SeedSequence([seed, bot, 1]))
    world = World(scene, rng=rng, params=[simulated_robot(seed, bot)])
    return SimulatedStation(world, name)


Ask = Callable[[str], Awaitable[str]]


class OperatorStation:
    """A real robot and an operator with a tape measure (see the module docstring)."""

    def __init__(self, port: MotorPort, ask: Ask, *, bot: int | None = None) -> None:
        self._port = port
        self._ask = ask
        self._robot = "the robot" if bot is None else f"bot {bot}"

    @property
    def port(self) -> MotorPort:
        return self._port

    async def start_leg(self, description: str) -> None:
        await self._ask(
            f"{description.capitalize()}: put {self._robot} on the start mark, facing "
            "along the tape, then press Enter."
        )

    async def measure_drive(self) -> Placement:
        forward = await self._number("How far along the tape did its centre go (m)?")
        left = await self._number("How far to the left of the tape did it end (m; right: -)?")
        return Placement(forward, left)

    async def measure_turn(self, commanded_rad: float) -> float:
        side = "left" if commanded_rad > 0 else "right"
        degrees = await self._number(
            f"It was asked to turn {abs(math.degrees(commanded_rad)):g}° to the {side}. "
            "How many degrees did it turn in all?"
        )
        return math.copysign(math.radians(abs(degrees)), commanded_rad)

    async def _number(self, question: str) -> float:
        asked = question
        while True:
            text = (await self._ask(asked)).strip()
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if math.isfinite(value):
                return value
            asked = f"{text!r} is not a number. {question}"
