"""A world whose modules are on ptys, on the ordinary asyncio loop: bots built with
:mod:`swarm.bot` open them through their stable links (``serial://DIR/dev/NAME``), talk,
and the radio of an unplugged and re-plugged module reconnects and configures the fresh
module (which came back at its defaults). Timeouts only bound a hang."""

from __future__ import annotations

import asyncio
import os
from collections.abc import Callable
from pathlib import Path

import pytest

from swarm.actors.radio_config import RadioConfig
from swarm.bot import BotSpec, build_bots, running
from swarm.errors import UsageError
from swarm.protocol.events import Completed
from swarm.protocol.message import Kind
from swarm.sim.emulator import ModuleConfig
from swarm.sim.simworld import SerialKind, SimWorld

WAIT_S = 20.0


async def _until(condition: Callable[[], bool]) -> None:
    async with asyncio.timeout(WAIT_S):
        while not condition():  # noqa: ASYNC110 (the radio has no stream of link changes)
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
async def test_bots_talk_over_stable_links_and_a_replugged_module_is_configured_again(
    tmp_path: Path,
) -> None:
    links = tmp_path / "dev"
    sim = SimWorld(seed=2, serial=SerialKind.PTY, link_dir=links)
    first, second = sim.names[:2]
    assert sim.url(first) == f"serial://{links / first}?baud=57600&api=1"
    assert os.readlink(links / first) == sim.pty_path(first)
    radio = RadioConfig(address=1, reconnect_initial_s=0.05, reconnect_max_s=0.2)
    specs = [BotSpec(a, sim.url(n), radio=radio, name=n) for a, n in ((1, first), (2, second))]
    bots = build_bots(specs)
    async with running(*bots, world=sim):
        assert isinstance(await bots[0].protocol.command(2, Kind.ASCEND_START, b"a"), Completed)
        assert sim.emulator(first).config.address == 1
        sim.unplug(first)
        assert not (links / first).exists()
        assert not sim.plugged(first)
        await _until(lambda: not bots[0].radio.connected)
        with pytest.raises(UsageError, match="plugged in"):
            await sim.replug(second)
        await sim.replug(first)
        assert sim.emulator(first).config == ModuleConfig()  # back at its defaults
        assert os.readlink(links / first) == sim.pty_path(first)
        await _until(lambda: bots[0].radio.connected)
        assert sim.emulator(first).config.address == 1  # the radio configured it anew
        assert sim.emulator(first).config.channel == radio.channel
        assert isinstance(await bots[1].protocol.command(1, Kind.ARRIVAL, b"b"), Completed)
        assert bots[0].radio.stats.disconnects == 1
    assert not any(links.iterdir())  # the world released its ptys and removed its links


def test_pty_accessors_refuse_a_world_on_pipes() -> None:
    sim = SimWorld(seed=2)
    with pytest.raises(UsageError, match="not on ptys"):
        sim.unplug(sim.names[0])
    assert sim.url(sim.names[0]).startswith("emulated://")
