"""The frames fidelity: a bot's radio as frames on the shared medium.

Each test runs the radio on the virtual-time loop, against the same medium an emulated
module uses; where the bytes fidelity is the reference, the same scenario runs at both.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable

import pytest

from swarm.actors import vtime
from swarm.actors.radio_config import RadioConfig
from swarm.actors.radio_link import RadioLink
from swarm.actors.sampler import RssiSampler
from swarm.bot import BotSpec, Site, build_bot, build_bots, running
from swarm.errors import ConfigError, LocalProtocolError, UsageError
from swarm.protocol.message import Kind, Message
from swarm.protocol.xbee_host_values import FailReason, Outcome, SendFailed, Sent
from swarm.sim.emulator import ModuleConfig
from swarm.sim.frame_radio import FrameAir, FrameRadio, configured_module
from swarm.sim.linkmodel import LogDistanceModel, StaticPositions
from swarm.sim.medium import Fault, FaultKind, Medium
from swarm.sim.scene import RobotStart, default_scene
from swarm.sim.simworld import Fidelity, SimWorld
from swarm.testing import collect

Scenario = Callable[[list[RadioLink], SimWorld], Awaitable[object]]


def _world(count: int, fidelity: Fidelity, spacing_m: float = 0.6) -> SimWorld:
    starts = [RobotStart(f"{i + 1:02d}", 1.0 + spacing_m * i, 2.0) for i in range(count)]
    return SimWorld(default_scene().with_robots(starts), seed=11, fidelity=fidelity)


def _run(count: int, fidelity: Fidelity, scenario: Scenario, **radio: object) -> object:
    async def main() -> object:
        sim = _world(count, fidelity)
        specs = [
            BotSpec(i + 1, sim.url(name), radio=RadioConfig(address=i + 1, **radio))  # type: ignore[arg-type]
            for i, name in enumerate(sim.names)
        ]
        bots = build_bots(specs, Site(world=sim))
        async with running(*bots, world=sim):
            return await scenario([bot.radio for bot in bots], sim)

    return vtime.run(main())


async def _outcome(radio: RadioLink, message: Message) -> Outcome:
    box = collect(radio.outcomes)
    radio.send(message)
    return await asyncio.wait_for(box.get(), 10.0)


@pytest.mark.parametrize("fidelity", list(Fidelity))
def test_a_unicast_is_acknowledged_and_delivered(fidelity: Fidelity) -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> tuple[Outcome, list[Message]]:
        got: list[Message] = []
        radios[1].set_receiver(got.append)
        outcome = await _outcome(radios[0], Message(Kind.ARRIVAL, 1, 2, 5, 0, b"hi"))
        await asyncio.sleep(0.1)
        return outcome, got

    outcome, got = _run(2, fidelity, scenario)  # type: ignore[misc]
    assert isinstance(outcome, Sent)
    assert [(m.kind, m.payload) for m in got] == [(Kind.ARRIVAL, b"hi")]


@pytest.mark.parametrize("fidelity", list(Fidelity))
def test_a_unicast_to_nobody_fails_no_ack_after_the_same_time(fidelity: Fidelity) -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> tuple[Outcome, float]:
        start = asyncio.get_running_loop().time()
        outcome = await _outcome(radios[0], Message(Kind.ARRIVAL, 1, 9, 5, 0))
        return outcome, asyncio.get_running_loop().time() - start

    outcome, took = _run(2, fidelity, scenario)  # type: ignore[misc]
    assert isinstance(outcome, SendFailed)
    assert outcome.reason is FailReason.NO_ACK
    assert 0.005 < took < 0.05  # 4 attempts of CSMA, air and ACK wait, plus both lines


def test_both_fidelities_take_about_as_long_for_a_unicast() -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> float:
        await asyncio.sleep(0.5)  # the bytes radio's set-up is done
        start = asyncio.get_running_loop().time()
        assert isinstance(await _outcome(radios[0], Message(Kind.ARRIVAL, 1, 2, 5, 0)), Sent)
        return asyncio.get_running_loop().time() - start

    took = {f: _run(2, f, scenario) for f in Fidelity}
    assert took[Fidelity.FRAMES] == pytest.approx(took[Fidelity.BYTES], rel=0.25)


@pytest.mark.parametrize("fidelity", list(Fidelity))
def test_beacons_reach_every_sampler_with_rssi(fidelity: Fidelity) -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> list[int]:
        radios[0].start_beacons()
        await asyncio.sleep(1.0)
        radios[0].stop_beacons()
        await asyncio.sleep(0.2)
        return [r.beacon_senders()[1].received for r in radios[1:]]

    heard = _run(3, fidelity, scenario)
    assert heard == [pytest.approx(21, abs=2)] * 2  # 20 Hz for 1 s, the first at once


def test_a_stop_takes_effect_at_the_next_tick_and_a_restart_keeps_the_phase() -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> tuple[int, int]:
        radios[0].start_beacons(0.1)
        await asyncio.sleep(0.25)
        radios[0].stop_beacons()
        radios[0].start_beacons(0.1)  # before the next tick: no new schedule, no burst
        await asyncio.sleep(0.5)
        kept = radios[0].stats.beacons_sent
        radios[0].stop_beacons()
        await asyncio.sleep(0.5)
        return kept, radios[0].stats.beacons_sent

    kept, later = _run(2, Fidelity.FRAMES, scenario)  # type: ignore[misc]
    assert kept == pytest.approx(8, abs=1)  # one every 0.1 s over 0.75 s, the first at once
    assert later - kept <= 1


def test_a_saturated_receiver_drops_frames_on_its_serial_line_at_both_fidelities() -> None:
    """Eight senders at 100 Hz need far more than one 57600-baud line carries."""

    async def scenario(radios: list[RadioLink], sim: SimWorld) -> float:
        for radio in radios[1:]:
            radio.start_beacons(0.01)
        await asyncio.sleep(2.0)
        heard = sum(s.received for s in radios[0].beacon_senders().values())
        return heard / 2.0

    rates = {f: _run(9, f, scenario) for f in Fidelity}
    line_limit = 5760 / 23  # frames/s of 23 bytes
    for rate in rates.values():
        assert isinstance(rate, float)
        assert 0.6 * line_limit < rate <= line_limit * 1.01
    assert rates[Fidelity.FRAMES] == pytest.approx(rates[Fidelity.BYTES], rel=0.1)


def test_a_lost_ack_is_retried_and_the_duplicate_filtered() -> None:
    async def main() -> tuple[Outcome, int, int]:
        medium = Medium(StaticPositions([(0.0, 0.0), (1.0, 0.0)]), LogDistanceModel(), seed=1)
        medium.add_fault(Fault(FaultKind.LOSE_ACK, src=0, dst=1, count=1))
        air = FrameAir(medium)
        radios = [
            FrameRadio(RadioConfig(address=a), air, a - 1, ModuleConfig(), label=str(a))
            for a in (1, 2)
        ]
        got: list[Message] = []
        radios[1].set_receiver(got.append)
        tasks = [asyncio.create_task(r.run()) for r in radios]
        await asyncio.sleep(0)
        outcome = await _outcome(radios[0], Message(Kind.ARRIVAL, 1, 2, 5, 0))
        await asyncio.sleep(0.05)
        for r in radios:
            r.stop()
        await asyncio.gather(*tasks)
        return outcome, len(got), radios[1].module_stats.duplicates_filtered

    outcome, delivered, filtered = vtime.run(main())
    assert isinstance(outcome, Sent)
    assert (delivered, filtered) == (1, 1)


def test_every_message_ends_in_one_outcome_when_the_radio_stops() -> None:
    async def main() -> tuple[list[FailReason], FailReason]:
        medium = Medium(StaticPositions([(0.0, 0.0), (1.0, 0.0)]), LogDistanceModel(), seed=1)
        radio = FrameRadio(RadioConfig(address=1), FrameAir(medium), 0, ModuleConfig())
        box = collect(radio.outcomes)
        task = asyncio.create_task(radio.run())
        await asyncio.sleep(0)
        for seq in range(12):  # 8 in flight, 4 queued
            radio.send(Message(Kind.ARRIVAL, 1, 2, seq + 1, 0))
        radio.stop()
        await task
        ended = [box.get_nowait() for _ in range(len(box))]
        radio.send(Message(Kind.ARRIVAL, 1, 2, 99, 0))
        late = box.get_nowait()
        assert isinstance(late, SendFailed)
        return [o.reason for o in ended if isinstance(o, SendFailed)], late.reason

    reasons, late = vtime.run(main())
    assert reasons == [FailReason.STOPPED] * 12
    assert late is FailReason.LINK_DOWN


def test_a_full_send_queue_refuses_at_once() -> None:
    async def main() -> list[Outcome]:
        medium = Medium(StaticPositions([(0.0, 0.0), (1.0, 0.0)]), LogDistanceModel(), seed=1)
        config = RadioConfig(address=1, max_in_flight=1, send_queue_size=2)
        radio = FrameRadio(config, FrameAir(medium), 0, ModuleConfig())
        box = collect(radio.outcomes)
        task = asyncio.create_task(radio.run())
        await asyncio.sleep(0)
        for seq in range(4):  # 1 written, 2 queued, 1 refused
            radio.send(Message(Kind.ARRIVAL, 1, 2, seq + 1, 0))
        refused = [box.get_nowait() for _ in range(len(box))]
        await asyncio.sleep(1.0)
        radio.stop()
        await task
        return refused + [box.get_nowait() for _ in range(len(box))]

    outcomes = vtime.run(main())
    assert [type(o).__name__ for o in outcomes[:1]] == ["SendFailed"]
    assert isinstance(outcomes[0], SendFailed)
    assert outcomes[0].reason is FailReason.QUEUE_FULL
    assert len(outcomes) == 4
    assert all(isinstance(o, SendFailed) for o in outcomes)  # nobody at address 2 ACKs


def test_the_module_is_the_one_a_radio_actor_would_have_configured() -> None:
    config = RadioConfig(address=3, channel=0x11, pan_id=0x1234, power_level=2, mac_base=0x2000)
    module = configured_module(ModuleConfig(), config)
    assert (module.address, module.channel, module.pan_id, module.power_level) == (
        0x2003,
        0x11,
        0x1234,
        2,
    )
    keyed = configured_module(ModuleConfig(), RadioConfig(address=3, aes_key=bytes(range(16))))
    assert keyed.encryption == 1
    assert keyed.key == bytes(range(16))


def test_a_foreign_message_is_refused() -> None:
    medium = Medium(StaticPositions([(0.0, 0.0)]), LogDistanceModel(), seed=1)
    radio = FrameRadio(RadioConfig(address=1), FrameAir(medium), 0, ModuleConfig())
    with pytest.raises(LocalProtocolError):
        radio.send(Message(Kind.ARRIVAL, 2, 1, 0, 0))


def test_urls_name_the_fidelity_and_the_wrong_one_is_a_config_error() -> None:
    frames = _world(2, Fidelity.FRAMES)
    assert frames.url("01") == "frames://01"
    with pytest.raises(ConfigError, match="frames fidelity"):
        build_bot(BotSpec(1, "emulated://01"), Site(world=frames))
    with pytest.raises(ConfigError, match="robots: 01, 02"):
        build_bot(BotSpec(1, "frames://07"), Site(world=frames))
    with pytest.raises(UsageError, match="no emulated modules"):
        frames.emulator("01")
    bytes_world = _world(2, Fidelity.BYTES)
    with pytest.raises(ConfigError, match="bytes fidelity"):
        build_bot(BotSpec(1, "frames://01"), Site(world=bytes_world))
    with pytest.raises(ConfigError, match="simulated world"):
        build_bot(BotSpec(1, "frames://01"))


def test_the_same_seed_gives_the_same_readings() -> None:
    async def scenario(radios: list[RadioLink], sim: SimWorld) -> list[int]:
        for radio in radios:
            radio.start_beacons()
        await asyncio.sleep(2.0)
        sampler = sampler_of(radios[0])
        return [o.rssi_dbm for o in sampler.recent(2)[-30:]]

    def sampler_of(radio: RadioLink) -> RssiSampler:
        assert isinstance(radio, FrameRadio)
        assert isinstance(radio.sampler, RssiSampler)
        return radio.sampler

    first = _run(4, Fidelity.FRAMES, scenario)
    assert first == _run(4, Fidelity.FRAMES, scenario)
    assert isinstance(first, list)
    assert len(first) == 30
