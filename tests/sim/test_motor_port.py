"""The MotorPort contract, run against every implementation.

Each implementation supplies a *rig*: the port under test, a way to let time pass on the
robot's side, and a way to see what the robot is really running (a test-only view that
bot code never has). The rigs: the simulator's, and LCM over ``memq://`` to the emulated
``zumy_lcm_node`` of a simulated robot (:mod:`swarm.sim.zumy_node`: it runs the last
``base_cmd`` it heard, with no watchdog, and publishes ``carrier_state`` every 0.5 s of the
rig's time).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import lcm
import numpy as np
import pytest

from swarm.lcm_io import handle_pending
from swarm.lcm_motor_port import LcmMotorPort
from swarm.motors import LIPO_2S_EMPTY_V, LIPO_2S_FULL_V, STOP, MotorCommand, MotorPort
from swarm.sim.motor_port import SimMotorPort
from swarm.sim.scene import RobotStart, Scene
from swarm.sim.world import World
from swarm.sim.zumy_node import REPORT_PERIOD_S, ZumyNode
from tests.helpers.errors import raises_usage_error


@dataclass
class Rig:
    port: MotorPort
    settle: Callable[[float], None]
    """Let this many seconds pass on the robot's side."""
    applied: Callable[[], tuple[float, float]]
    """The (left, right) duties the robot is running."""


def sim_rig() -> Iterator[Rig]:
    scene = Scene(6.0, 4.0, robots=(RobotStart("01", 3.0, 2.0), RobotStart("02", 1.0, 1.0)))
    world = World(scene, rng=np.random.default_rng(0))
    port = SimMotorPort.for_robot(world, "01")

    def applied() -> tuple[float, float]:
        left, right = world.truth.wheel_commands()[0]
        return float(left), float(right)

    yield Rig(port, world.step, applied)


def pair(command: MotorCommand | None) -> tuple[float, float]:
    assert command is not None
    return command.left, command.right


class NodeRig:
    """The robot's side of the LCM rig: the emulated ``zumy_lcm_node`` of a simulated robot,
    on the port's own memq:// LCM, reporting every 0.5 s of the rig's time."""

    def __init__(self, lc: lcm.LCM) -> None:
        scene = Scene(6.0, 4.0, robots=(RobotStart("01", 3.0, 2.0), RobotStart("02", 1.0, 1.0)))
        self.world = World(scene, rng=np.random.default_rng(0))
        self.lc = lc
        self.node = ZumyNode(lc, self.world, "01")
        self.next_report_s = REPORT_PERIOD_S

    def settle(self, dt_s: float) -> None:
        handle_pending(self.lc)
        end_s = self.world.now_s + dt_s
        while self.next_report_s <= end_s:
            self.world.advance_to(self.next_report_s)
            self.node.report()
            self.next_report_s += REPORT_PERIOD_S
        self.world.advance_to(end_s)
        handle_pending(self.lc)

    def applied(self) -> tuple[float, float]:
        handle_pending(self.lc)
        left, right = self.world.truth.wheel_commands()[0]
        return float(left), float(right)


def lcm_rig() -> Iterator[Rig]:
    lc = lcm.LCM("memq://")
    port = LcmMotorPort(lc, "01", url="memq://")
    node = NodeRig(lc)
    yield Rig(port, node.settle, node.applied)


RIGS: dict[str, Callable[[], Iterator[Rig]]] = {"sim": sim_rig, "lcm-memq": lcm_rig}


@pytest.fixture(params=sorted(RIGS))
def rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    yield from RIGS[request.param]()


def test_is_a_motor_port(rig: Rig) -> None:
    assert isinstance(rig.port, MotorPort)
    assert rig.port.last_command is None
    assert not rig.port.closed


@pytest.mark.asyncio
async def test_set_pwm_reaches_the_robot(rig: Rig) -> None:
    await rig.port.set_pwm(0.22, -0.2)
    rig.settle(0.05)
    assert rig.applied() == pytest.approx((0.22, -0.2), abs=1e-6)
    assert pair(rig.port.last_command) == pytest.approx((0.22, -0.2), abs=1e-6)


@pytest.mark.asyncio
async def test_limits_are_accepted(rig: Rig) -> None:
    await rig.port.set_pwm(1.0, -1.0)
    rig.settle(0.05)
    assert rig.applied() == (1.0, -1.0)


@pytest.mark.asyncio
async def test_stop(rig: Rig) -> None:
    await rig.port.set_pwm(0.3, 0.3)
    await rig.port.stop()
    await rig.port.stop()  # idempotent
    rig.settle(0.05)
    assert rig.applied() == (0.0, 0.0)
    assert rig.port.last_command == STOP


@pytest.mark.asyncio
async def test_repeating_a_command_changes_nothing(rig: Rig) -> None:
    for _ in range(3):
        await rig.port.set_pwm(0.2, 0.2)
        rig.settle(0.1)
    assert rig.applied() == pytest.approx((0.2, 0.2), abs=1e-6)


@pytest.mark.asyncio
async def test_no_watchdog_the_command_keeps_running(rig: Rig) -> None:
    await rig.port.set_pwm(0.2, 0.18)
    rig.settle(10.0)
    assert rig.applied() == pytest.approx((0.2, 0.18), abs=1e-6)


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("left", "right"),
    [(1.5, 0.0), (0.0, -1.0001), (math.nan, 0.0), (0.0, math.inf), (True, 0.0), ("0.2", 0.2)],
)
async def test_bad_duty_is_a_usage_error_and_sends_nothing(
    rig: Rig, left: float, right: float
) -> None:
    await rig.port.set_pwm(0.1, 0.1)
    with raises_usage_error(match="PWM"):
        await rig.port.set_pwm(left, right)
    rig.settle(0.05)
    assert rig.applied() == pytest.approx((0.1, 0.1), abs=1e-6)
    assert pair(rig.port.last_command) == pytest.approx((0.1, 0.1), abs=1e-6)


@pytest.mark.asyncio
async def test_battery_voltage_is_reported_about_twice_a_second(rig: Rig) -> None:
    first = rig.port.battery_voltage()
    assert first is None or LIPO_2S_EMPTY_V - 0.5 < first < LIPO_2S_FULL_V + 0.1
    rig.settle(1.0)
    seen = set()
    for _ in range(10):
        rig.settle(0.5)
        voltage = rig.port.battery_voltage()
        assert voltage is not None
        assert LIPO_2S_EMPTY_V - 0.5 < voltage < LIPO_2S_FULL_V + 0.1
        seen.add(voltage)
    assert len(seen) >= 5  # fresh reports, not one stale value


@pytest.mark.asyncio
async def test_close_stops_the_motors_and_is_final(rig: Rig) -> None:
    await rig.port.set_pwm(0.3, 0.3)
    await rig.port.close()
    rig.settle(0.05)
    assert rig.applied() == (0.0, 0.0)
    assert rig.port.closed
    with raises_usage_error(match="closed"):
        await rig.port.set_pwm(0.2, 0.2)
    await rig.port.stop()  # a no-op, never an error: safe on every way out
    await rig.port.close()
    rig.settle(0.05)
    assert rig.applied() == (0.0, 0.0)


# -- SimMotorPort specifics --------------------------------------------------------------


@pytest.mark.asyncio
async def test_sim_port_sends_float32_like_lcm() -> None:
    world = World(
        Scene(2.0, 2.0, robots=(RobotStart("a", 1.0, 1.0),)), rng=np.random.default_rng(0)
    )
    port = SimMotorPort(world.actuator("a"))
    await port.set_pwm(0.1, 0.2)
    assert port.robot == "a"
    left, right = world.truth.wheel_commands()[0]
    assert float(left) == float(np.float32(0.1))
    assert float(right) == float(np.float32(0.2))


@pytest.mark.asyncio
async def test_sim_ports_drive_only_their_own_robot() -> None:
    scene = Scene(4.0, 2.0, robots=(RobotStart("a", 1.0, 1.0), RobotStart("b", 3.0, 1.0)))
    world = World(scene, rng=np.random.default_rng(0))
    await SimMotorPort.for_robot(world, "b").set_pwm(0.2, 0.2)
    world.step(1.0)
    assert tuple(world.truth.moving()) == (False, True)


def test_motor_command_is_a_validated_value() -> None:
    assert STOP.is_stop
    assert not MotorCommand(0.0, 0.1).is_stop
    assert MotorCommand(1, -1) == MotorCommand(1.0, -1.0)
    with raises_usage_error(match="right PWM"):
        MotorCommand(0.0, 2.0)
