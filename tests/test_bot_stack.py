"""Whole bot stacks built by swarm.bot: protocol over radio over emulated XBees on the
calibrated channel, supervised, in virtual time; and over the message network."""

from __future__ import annotations

import asyncio

import pytest

from swarm.actors import vtime
from swarm.actors.base import Mailbox, sole_error
from swarm.actors.motor import Move
from swarm.bot import BotSpec, Site, build_bot, build_bots, running
from swarm.errors import ConfigError, EscalationError, UsageError
from swarm.motion.commands import Drive, MotionDone
from swarm.protocol import Completed, Delivered, Failed, Kind, SwarmKey
from swarm.sim.message_net import Impairments, MessageNet
from swarm.sim.scene import RobotStart, default_scene
from swarm.sim.simworld import SimWorld
from swarm.testing import InvariantChecker, collect

SECRET = b"swarm test secret 0123456789"


def _world(count: int) -> SimWorld:
    starts = [RobotStart(f"{i + 1:02d}", 1.0 + 0.6 * i, 2.0) for i in range(count)]
    return SimWorld(default_scene().with_robots(starts), seed=5)


def _specs(sim: SimWorld, keyed: bool) -> list[BotSpec]:
    return [
        BotSpec(
            i + 1,
            sim.url(name),
            epoch=7,
            key=SwarmKey(SECRET, epoch=7) if keyed else None,
        )
        for i, name in enumerate(sim.names)
    ]


async def _stack(
    count: int, commands: list[tuple[int, int, Kind]], keyed: bool, beacons: bool
) -> tuple[list[Completed | Failed], list[list[Delivered]], InvariantChecker, int]:
    sim = _world(count)
    checker = InvariantChecker()
    bots = build_bots(_specs(sim, keyed), Site(world=sim, observer=checker))
    boxes = [collect(bot.protocol.events) for bot in bots]
    async with running(*bots, world=sim):
        for bot in bots if beacons else ():
            bot.radio.start_beacons()
        outcomes = await asyncio.gather(
            *(bots[src - 1].protocol.command(dst, kind) for src, dst, kind in commands)
        )
        await asyncio.sleep(1.0)
    delivered = []
    for box in boxes:
        events = [box.get_nowait() for _ in range(len(box))]
        delivered.append([e for e in events if isinstance(e, Delivered)])
    heard = sum(len(bot.radio.beacon_senders()) for bot in bots)
    return list(outcomes), delivered, checker, heard


def test_crossing_commands_at_one_instant_complete_over_the_emulated_air() -> None:
    """Without beacons to break the symmetry, only the protocol's retry spread keeps the two
    initiators' frames from colliding on every attempt (with retry_spread=0 this fails)."""
    outcomes, delivered, checker, _ = vtime.run(
        _stack(2, [(1, 2, Kind.ASCEND_START), (2, 1, Kind.DESCEND_START)], False, False)
    )
    assert all(isinstance(o, Completed) for o in outcomes), outcomes
    assert [len(d) for d in delivered] == [1, 1]
    assert checker.violations == []


def test_a_circle_with_authentication_completes() -> None:
    commands = [(1, 2, Kind.TRANSMIT_START), (2, 3, Kind.SET_PREDECESSOR), (3, 1, Kind.ARRIVAL)]
    outcomes, delivered, checker, heard = vtime.run(_stack(3, commands, True, True))
    assert all(isinstance(o, Completed) for o in outcomes), outcomes
    assert [len(d) for d in delivered] == [1, 1, 1]
    assert checker.violations == []
    assert heard >= 4  # beacons crossed the air too, authenticated


def test_transmit_start_and_stop_switch_the_peers_beacons_at_the_asked_period() -> None:
    from swarm.behaviour.io import beacon_request

    async def main() -> tuple[int, int, float, int]:
        sim = _world(2)
        bots = build_bots(_specs(sim, False), Site(world=sim))
        async with running(*bots, world=sim):
            await asyncio.sleep(1.0)
            silent = len(bots[0].sampler.recent(2))
            command = bots[0].protocol.command
            ask = await command(2, Kind.TRANSMIT_START, beacon_request(0.02))
            assert isinstance(ask, Completed)
            window = await bots[0].sampler.window(2, 30, timeout_s=5.0)
            assert isinstance(await command(2, Kind.TRANSMIT_STOP), Completed)
            await asyncio.sleep(0.5)
            heard = bots[0].sampler.senders()[0].received
            await asyncio.sleep(2.0)
            after_stop = bots[0].sampler.senders()[0].received - heard
        span = window.times_s[-1] - window.times_s[0]
        return silent, len(window.readings), span, after_stop

    silent, got, span, after_stop = vtime.run(main())
    assert silent == 0
    assert got == 30
    assert span < 29 * 0.02 * 1.3  # the period asked for, not the radio's default 0.05 s
    assert after_stop == 0


def test_bots_on_the_message_network_run_the_same_stack() -> None:
    async def main() -> tuple[Completed | Failed, int]:
        net = MessageNet(Impairments(loss=0.2), seed=3)
        specs = [BotSpec(a, "net://", epoch=a) for a in (1, 2)]
        bots = build_bots(specs, Site(net=net))
        async with running(*bots):
            bots[1].radio.start_beacons()
            outcome = await bots[0].protocol.command(2, Kind.ARRIVAL, b"hi")
            await asyncio.sleep(1.0)
        return outcome, bots[0].radio.beacon_senders()[2].received

    outcome, beacons = vtime.run(main())
    assert isinstance(outcome, Completed)
    assert beacons > 5


def test_urls_the_site_cannot_resolve_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="unknown scheme 'bogus'"):
        build_bot(BotSpec(1, "bogus://x"))
    with pytest.raises(ConfigError, match="simulated world"):
        build_bot(BotSpec(1, "emulated://01"))
    with pytest.raises(ConfigError, match="message network"):
        build_bot(BotSpec(1, "net://"))
    with pytest.raises(UsageError, match="one address"):
        build_bots([BotSpec(1, "net://"), BotSpec(1, "net://", name="twin")], Site(net=None))
    net = Site(net=MessageNet())
    with pytest.raises(ConfigError, match="motor URL 'lcm://x': unknown scheme 'lcm'"):
        build_bot(BotSpec(1, "net://", motor_url="lcm://x"), net)
    with pytest.raises(ConfigError, match="simulated world"):
        build_bot(BotSpec(1, "net://", motor_url="sim://01"), net)
    sim = _world(1)
    with pytest.raises(ConfigError, match="sim://nobody: no robot 'nobody'"):
        build_bot(BotSpec(1, sim.url("01"), motor_url="sim://nobody"), Site(world=sim))


def test_a_bot_with_motors_drives_its_robot_and_stops_it_on_the_way_out() -> None:
    async def main() -> tuple[float, float, tuple[float, float]]:
        sim = _world(1)
        bot = build_bot(BotSpec(1, sim.url("01"), motor_url="sim://01"), Site(world=sim))
        assert bot.motor is not None
        done: Mailbox[MotionDone] = Mailbox(4)
        async with running(bot, world=sim):
            start = sim.truth.pose("01").x_m
            await bot.motor.inbox.put(Move(Drive(0.2, duration_s=5.0), 10.0, "leg", done))
            await asyncio.sleep(1.0)
            moved = sim.truth.pose("01").x_m - start
        await asyncio.sleep(0.5)
        wheels = sim.truth.wheel_commands()[0]
        return moved, len(done), (float(wheels[0]), float(wheels[1]))

    moved, answers, wheels = vtime.run(main())
    assert moved > 0.1
    assert answers == 1  # the drive was answered (STOPPED) when the bot stopped
    assert wheels == (0.0, 0.0)


def test_a_bot_whose_radio_cannot_start_makes_running_fail() -> None:
    async def main() -> None:
        sim = _world(1)
        bot = build_bot(BotSpec(1, "serial:///dev/does-not-exist"), Site(world=sim))
        async with running(bot, world=sim):
            raise AssertionError("running() returned for a bot whose radio failed")

    with pytest.raises(BaseExceptionGroup) as info:
        vtime.run(main())
    error = sole_error(info.value, EscalationError)
    assert error is not None
    assert "bot1:radio' failed: cannot open serial port /dev/does-not-exist" in str(error)
