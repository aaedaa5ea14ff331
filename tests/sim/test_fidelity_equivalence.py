"""The frames fidelity against the bytes fidelity, through every bot's whole stack.

Two of the three equivalences docs/benchmarks.md states are tested here (the third, the
1 m ascent over 50 trials per algorithm, is a measurement: ``python -m swarm sweep``):

- the stationary-window statistics the channel is calibrated on
  (:func:`swarm.rssi.calibration.summarize`), from windows of 30 readings that every
  bot's sampler collected, agree within the calibration's own tolerances;
- at 16 bots beaconing at the swarm's period, the beacon loss and the collision rate
  agree within 10 %.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math

import pytest

from swarm.actors import vtime
from swarm.actors.radio_config import RadioConfig, swarm_beacon_period_s
from swarm.bot import BotSpec, Site, build_bots, running
from swarm.rssi.calibration import TOLERANCES, WindowSummary, compare, summarize
from swarm.sim.medium import MediumStats
from swarm.sim.scene import RobotStart, Scene
from swarm.sim.simworld import Fidelity, SimWorld

WINDOW = 30


@dataclasses.dataclass(frozen=True)
class _Run:
    windows: list[list[int]]
    sent: int
    heard: int
    medium: MediumStats


def _run(fidelity: Fidelity, starts: list[RobotStart], sim_s: float, seed: int) -> _Run:
    period = swarm_beacon_period_s(len(starts))
    scene = Scene(6.0, 6.0, robots=tuple(starts), source="the equivalence room")

    async def main() -> _Run:
        sim = SimWorld(scene, seed=seed, fidelity=fidelity)
        specs = [
            BotSpec(
                i + 1,
                sim.url(name),
                radio=RadioConfig(address=i + 1, beacon_period_s=period),
                ring_size=4096,
            )
            for i, name in enumerate(sim.names)
        ]
        bots = build_bots(specs, Site(world=sim))
        async with running(*bots, world=sim):
            for k, bot in enumerate(bots):  # switched on at different instants
                asyncio.get_running_loop().call_later(
                    period * k / len(bots), bot.radio.start_beacons
                )
            await asyncio.sleep(sim_s)
            for bot in bots:
                bot.radio.stop_beacons()
            await asyncio.sleep(0.5)
        windows = []
        for bot in bots:
            for sender in range(1, len(bots) + 1):
                readings = [o.rssi_dbm for o in bot.sampler.recent(sender)]
                windows += [
                    readings[i : i + WINDOW] for i in range(0, len(readings) - WINDOW + 1, WINDOW)
                ]
        sent = sum(bot.radio.stats.beacons_sent for bot in bots)
        heard = sum(s.received for bot in bots for s in bot.sampler.senders())
        return _Run(windows, sent, heard, sim.medium.stats)

    return vtime.run(main())


def _scattered(count: int, seed: int) -> list[RobotStart]:
    """Robots at fixed, irregular places in a 4 m square, 1 m from the walls."""
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    return [
        RobotStart(
            f"{i + 1:02d}",
            1.0 + (4.0 * ((i * golden + seed * 0.13) % 1.0)),
            1.0 + (4.0 * ((i * golden * golden + seed * 0.29) % 1.0)),
            2.0 * math.pi * ((i * 0.37) % 1.0),
        )
        for i in range(count)
    ]


def test_stationary_window_statistics_agree_within_the_calibration_tolerances() -> None:
    starts = _scattered(6, seed=3)
    summaries: dict[Fidelity, WindowSummary] = {}
    for fidelity in Fidelity:
        run = _run(fidelity, starts, sim_s=20.0, seed=3)
        assert len(run.windows) >= 300
        summaries[fidelity] = summarize(run.windows)
    rows = compare(summaries[Fidelity.FRAMES], summaries[Fidelity.BYTES])
    assert {r.name for r in rows} == set(TOLERANCES)
    bad = [f"{r.name}: bytes {r.real:.3f}, frames {r.sim:.3f}, tol {r.tolerance}" for r in rows]
    assert all(r.ok for r in rows), "\n".join(b for b, r in zip(bad, rows, strict=True) if not r.ok)


def test_loss_and_collisions_at_16_bots_agree_within_ten_percent() -> None:
    side = 4
    starts = [
        RobotStart(f"{i + 1:02d}", 0.4 + (i % side) * 0.7, 0.4 + (i // side) * 0.7)
        for i in range(side * side)
    ]
    runs = {f: _run(f, starts, sim_s=5.0, seed=7) for f in Fidelity}
    for run in runs.values():
        assert run.medium.collided > 100  # the air is busy enough for the check to mean something
    bots = len(starts)

    def loss(run: _Run) -> float:
        return 1.0 - run.heard / (run.sent * (bots - 1))

    def collided(run: _Run) -> float:
        m = run.medium
        return m.collided / (m.transmissions * (bots - 1))

    frames, reference = runs[Fidelity.FRAMES], runs[Fidelity.BYTES]
    assert loss(frames) == pytest.approx(loss(reference), rel=0.10)
    assert collided(frames) == pytest.approx(collided(reference), rel=0.10)
    assert frames.sent == pytest.approx(reference.sent, rel=0.02)
