"""Where a survey's readings come from: the simulated world, or two real radios.

Both stations run the same code path for the readings: two bots built by
:mod:`swarm.bot`, a transmitter that beacons and a receiver whose radio hands every
frame's RSSI to its sampler, and a window request for the transmitter's address. Only
the ports differ: ``emulated://`` modules of a :class:`~swarm.sim.simworld.SimWorld`, or
``serial://`` XBees (the transmitter may be on another machine).

- :func:`simulated_survey` places the receiving robot by hand at each distance along
  a line from the transmitter, facing it (as the experimenter did), in the simulated
  world, on whatever loop runs it (virtual time for ``python -m swarm survey``). The
  world is the default 6 m x 4 m room and the robots are discs 10 cm wide, so a
  distance is within :func:`simulated_range_m` (0.1 to 4.95 m).
- :func:`hardware_survey` asks an operator to move the robot to each distance and
  waits for Enter before taking the readings.

Guaranteed: the sampler is told the robot moved and stopped around every
placement, so no reading taken before a stop can enter that stop's window. The
bots are stopped on every way out.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass

from swarm.actors.radio_config import RadioConfig
from swarm.actors.sampler import Motion, RssiSampler, Window
from swarm.bot import Bot, BotSpec, Site, build_bots, running
from swarm.errors import ConfigError
from swarm.sim.robot import RobotParams
from swarm.sim.scene import RobotStart, default_scene
from swarm.sim.simworld import Fidelity, SimWorld
from swarm.survey import StopResult, SurveyPlan, run_survey

__all__ = [
    "RX_ADDRESS",
    "TX_ADDRESS",
    "hardware_survey",
    "simulated_range_m",
    "simulated_survey",
]

TX_ADDRESS = 1
RX_ADDRESS = 2
_TX_POSE = (1.0, 2.0)
Progress = Callable[[int, int, StopResult], None]


@dataclass
class _Station:
    sampler: RssiSampler
    tx_address: int
    timeout_s: float
    place: Callable[[float], Awaitable[None]]

    async def move_to(self, distance_m: float) -> None:
        loop = asyncio.get_running_loop()
        self.sampler.note_motion(Motion(stationary=False, time_s=loop.time(), motion=0))
        await self.place(distance_m)
        self.sampler.note_motion(Motion(stationary=True, time_s=loop.time()))

    async def window(self, samples: int) -> Window:
        return await self.sampler.window(self.tx_address, samples, timeout_s=self.timeout_s)


@asynccontextmanager
async def _bots(
    specs: list[BotSpec], site: Site, world: SimWorld | None, period_s: float
) -> AsyncIterator[list[Bot]]:
    """The survey's bots, running; the transmitter (the first, if two) beaconing."""
    bots = build_bots(specs, site)
    async with running(*bots, world=world):
        if len(bots) == 2:
            bots[0].radio.start_beacons()
            await asyncio.sleep(3 * period_s)
        yield bots


def simulated_range_m() -> tuple[float, float]:
    """The nearest and farthest the receiver can be from the transmitter (centres) in the
    simulated room: the robots touch, or the receiver touches the east wall."""
    radius = RobotParams().radius_m
    return 2 * radius, default_scene().width_m - _TX_POSE[0] - radius


def _timeout_s(plan: SurveyPlan, period_s: float) -> float:
    return max(5.0, 4 * plan.samples * period_s)


async def simulated_survey(
    plan: SurveyPlan,
    *,
    seed: int = 1,
    fidelity: Fidelity = Fidelity.BYTES,
    tx_address: int = TX_ADDRESS,
    rx_address: int = RX_ADDRESS,
    beacon_period_s: float | None = None,
    progress: Progress | None = None,
) -> list[StopResult]:
    """Run ``plan`` in a simulated world with two robots (transmitter and receiver), whose
    radios are modelled at ``fidelity``."""
    low, high = simulated_range_m()
    if not low <= plan.nearest_m <= plan.farthest_m <= high:
        raise ConfigError(
            f"the simulated robots can be {low:g} to {high:g} m apart, not "
            f"{plan.nearest_m:g} to {plan.farthest_m:g} m"
        )
    scene = default_scene().with_robots(
        [
            RobotStart("tx", *_TX_POSE, 0.0),
            RobotStart("rx", _TX_POSE[0] + plan.stops()[0].distance_m, _TX_POSE[1], math.pi),
        ]
    )
    sim = SimWorld(scene, seed=seed, fidelity=fidelity)
    specs = [
        _spec(tx_address, sim.url("tx"), beacon_period_s, plan),
        _spec(rx_address, sim.url("rx"), beacon_period_s, plan),
    ]
    period_s = specs[0].radio_config().beacon_period_s

    async def place(distance_m: float) -> None:
        sim.place("rx", _TX_POSE[0] + distance_m, _TX_POSE[1], math.pi)

    async with _bots(specs, Site(world=sim), sim, period_s) as (_, rx):
        station = _Station(rx.sampler, tx_address, _timeout_s(plan, period_s), place)
        return await run_survey(plan, station, progress)


async def hardware_survey(
    plan: SurveyPlan,
    *,
    rx_url: str,
    tx_url: str | None,
    tx_address: int = TX_ADDRESS,
    rx_address: int = RX_ADDRESS,
    beacon_period_s: float | None = None,
    prompt: Callable[[str], Awaitable[None]],
    progress: Progress | None = None,
) -> list[StopResult]:
    """Run ``plan`` on real radios; ``prompt`` asks the operator to move the robot."""
    specs = [_spec(rx_address, rx_url, beacon_period_s, plan)]
    if tx_url is not None:
        specs.insert(0, _spec(tx_address, tx_url, beacon_period_s, plan))
    period_s = specs[0].radio_config().beacon_period_s

    async def place(distance_m: float) -> None:
        await prompt(
            f"Put the receiver {distance_m:.2f} m from the transmitter, antennas parallel "
            "and at the same height, then press Enter."
        )

    async with _bots(specs, Site(), None, period_s) as bots:
        station = _Station(bots[-1].sampler, tx_address, _timeout_s(plan, period_s), place)
        return await run_survey(plan, station, progress)


def _spec(address: int, url: str, beacon_period_s: float | None, plan: SurveyPlan) -> BotSpec:
    radio = RadioConfig(address=address)
    if beacon_period_s is not None:
        radio = RadioConfig(address=address, beacon_period_s=beacon_period_s)
    return BotSpec(address, url, radio=radio, ring_size=4 * plan.samples)
