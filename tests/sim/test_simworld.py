"""The assembled world: emulated modules on the calibrated channel, placed robots."""

from __future__ import annotations

import asyncio

import pytest

from swarm.actors import vtime
from swarm.errors import ConfigError
from swarm.protocol.xbee import (
    RxPacket16,
    TxRequest16,
)
from swarm.sim.scene import RobotStart, default_scene
from swarm.sim.simworld import SimWorld
from swarm.transport import parse_port_url
from tests.helpers.errors import raises_usage_error
from tests.helpers.frames import FrameHost


def _two_bots(distance_m: float) -> SimWorld:
    scene = default_scene().with_robots(
        [RobotStart("01", 1.0, 2.0), RobotStart("02", 1.0 + distance_m, 2.0, 3.14159)]
    )
    return SimWorld(scene, seed=3)


async def _exchange(distance_m: float, packets: int) -> list[int]:
    sim = _two_bots(distance_m)
    runner = asyncio.create_task(sim.run())
    a = FrameHost(sim.resolve(parse_port_url("emulated://01")))
    b = FrameHost(sim.stream("02"))
    for host, my in ((a, 1), (b, 2)):
        assert (await host.at("MY", my.to_bytes(2, "big"))).status == 0
    rssi = []
    for i in range(packets):
        await a.send(TxRequest16(0, 2, 0x00, bytes([i])))
        rx = await b.next()
        assert isinstance(rx, RxPacket16)
        assert rx.source == 1
        rssi.append(rx.rssi_dbm)
        await asyncio.sleep(0.3)
    runner.cancel()
    return rssi


def test_rssi_falls_with_distance_through_the_real_frames() -> None:
    near = vtime.run(_exchange(0.3, 20))
    far = vtime.run(_exchange(2.0, 20))
    assert max(far) < max(near)
    assert all(-92 <= r <= -20 for r in near + far)


def test_same_seed_same_readings() -> None:
    assert vtime.run(_exchange(1.0, 15)) == vtime.run(_exchange(1.0, 15))


def test_world_clock_advances_with_the_loop() -> None:
    async def main() -> float:
        sim = _two_bots(1.0)
        runner = asyncio.create_task(sim.run())
        await sim.motor_port("01").set_pwm(0.2, 0.2)
        await asyncio.sleep(2.0)
        runner.cancel()
        return sim.truth.pose("01").x_m

    assert vtime.run(main()) > 1.1


def test_place_and_unknown_robot() -> None:
    async def main() -> None:
        sim = _two_bots(1.0)
        sim.place("01", 3.0, 1.0, 0.0)
        assert sim.truth.pose("01").x_m == pytest.approx(3.0)
        with pytest.raises(ConfigError, match="emulated://nine: no robot 'nine'"):
            sim.resolve(parse_port_url("emulated://nine"))
        with raises_usage_error(match="cannot place"):
            sim.place("01", -1.0, 1.0)
        with raises_usage_error(match="no robot 'nine'"):
            sim.motor_port("nine")
        with raises_usage_error(match="not an emulated:// port"):
            sim.resolve(parse_port_url("serial:///dev/null"))

    vtime.run(main())


def test_real_time_mode_runs_the_same_world_on_an_ordinary_loop() -> None:
    """Wall-clock mode: the world's clock follows the ordinary asyncio loop from zero."""

    async def main() -> tuple[float, list[int]]:
        loop = asyncio.get_running_loop()
        assert not vtime.is_virtual(loop)
        rssi = await _exchange(1.0, 2)
        return loop.time(), rssi

    _, rssi = asyncio.run(main())
    assert len(rssi) == 2

    async def clock() -> float:
        sim = _two_bots(1.0)
        runner = asyncio.create_task(sim.run())
        await asyncio.sleep(0.25)
        runner.cancel()
        return sim.world.now_s

    world_s = asyncio.run(clock())
    assert 0.1 < world_s < 30.0


def test_a_motor_command_takes_effect_when_it_is_sent_not_at_the_last_tick() -> None:
    """Regression: the world was only advanced every tick_s, so a command sent between two
    ticks took effect back at the last one (up to 50 ms early)."""

    async def main() -> tuple[float, float]:
        sim = _two_bots(1.0)
        port = sim.motor_port(sim.names[0])
        world = asyncio.create_task(sim.run())
        await asyncio.sleep(0.23)  # between two ticks of 0.05 s
        await port.set_pwm(0.5, 0.5)
        started = sim.world.now_s
        await asyncio.sleep(0.3)
        await port.stop()
        stopped = sim.world.now_s
        world.cancel()
        await asyncio.gather(world, return_exceptions=True)
        return started, stopped

    started, stopped = vtime.run(main())
    assert started == pytest.approx(0.23)
    assert stopped == pytest.approx(0.53)
