"""Our descent through whole bot stacks in the simulated world: where does it stop?

For each of ``--trials`` seeds (``--seed``, ``--seed + 1``, ...), a fresh
:class:`~swarm.sim.simworld.SimWorld`: an empty square arena (``--arena-m``, 24 m), the
calibrated channel (``--antenna-gain-dbi`` shifts its level), two robots with their
built-in mismatch. The reference (bot 1) stands at a random place near the middle,
facing a random way, and beacons (the radio's default period, 20 Hz); the walker (bot 2)
starts ``--start-m`` (0.5 m) from it, at a random bearing and heading, and runs
``make_descent(ours, reference=1, link_dbm=--link-dbm)`` through its whole stack (radio
on an emulated XBee, protocol, sampler, motor actor on its robot), on virtual time,
until it finishes or ``--timeout-s`` pass. The walker runs on the nominal calibration.

Per trial, from the world's ground truth after the run: the outcome, the sim time, the
true distance, the path length, collisions, and the true link level at the stop in two
ways: ``mean_dbm``, the channel's path-loss law alone at that distance, and
``static_dbm``, the static field between the two robots as they stand (mean, antennas,
shadowing, multipath; no temporal fading: issue 8's link metric). Prints one JSON object
with the trials and the medians; deterministic for the options (``wall_s`` aside).

Run: ``.venv/bin/python bench/descent.py [--trials 10] [--seed 1] [--link-dbm -80]
[--margin-db 6] [--max-stalled-legs 8] [--antenna-gain-dbi 0] [--jobs 2]``.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from swarm.actors import vtime
from swarm.actors.radio_config import RadioConfig
from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.descent import make_descent
from swarm.behaviour.descent_config import DescentConfig
from swarm.behaviour.io import Behaviour, Finish
from swarm.bot import BotSpec, Site, build_bots, running
from swarm.calibrate_stations import simulated_robot
from swarm.experiments.trials import run_trials
from swarm.sim.channel import ChannelParams
from swarm.sim.pathloss import tx_power_dbm_for_pl
from swarm.sim.scene import RobotStart, Scene
from swarm.sim.simworld import SimWorld
from swarm.testing import collect

REFERENCE, WALKER = 1, 2


@dataclass(frozen=True, slots=True)
class Setup:
    seed: int
    link_dbm: float
    margin_db: float
    arena_m: float
    start_m: float
    timeout_s: float
    antenna_gain_dbi: float
    max_stalled_legs: int = DescentConfig().max_stalled_legs


def _world(s: Setup) -> SimWorld:
    rng = np.random.default_rng(np.random.SeedSequence([s.seed, 0xDE5C]))
    rx, ry = rng.uniform(0.4 * s.arena_m, 0.6 * s.arena_m, 2)
    bearing, rh, wh = rng.uniform(-math.pi, math.pi, 3)
    wx, wy = rx + s.start_m * math.cos(bearing), ry + s.start_m * math.sin(bearing)
    scene = Scene(
        s.arena_m,
        s.arena_m,
        robots=(RobotStart("reference", rx, ry, rh), RobotStart("walker", wx, wy, wh)),
        source=f"the {s.arena_m:g} m descent arena",
    )
    return SimWorld(
        scene,
        seed=s.seed,
        channel_params=ChannelParams(antenna_gain_dbi=s.antenna_gain_dbi),
        robot_params=[simulated_robot(s.seed, REFERENCE), simulated_robot(s.seed, WALKER)],
    )


async def _trial(s: Setup) -> dict[str, object]:
    sim = _world(s)
    config = DescentConfig(margin_db=s.margin_db, max_stalled_legs=s.max_stalled_legs)

    def descent(spec: BotSpec) -> Behaviour:
        return make_descent(Algorithm.OURS, reference=REFERENCE, link_dbm=s.link_dbm, config=config)

    specs = [
        BotSpec(REFERENCE, sim.url("reference"), motor_url="sim://reference", name="reference"),
        BotSpec(
            WALKER, sim.url("walker"), motor_url="sim://walker", behaviour=descent, name="walker"
        ),
    ]
    reference, walker = build_bots(specs, Site(world=sim))
    assert walker.behaviour is not None
    reports = collect(walker.behaviour.reports)
    loop = asyncio.get_running_loop()
    finish: Finish | None = None
    async with running(reference, walker, world=sim):
        reference.radio.start_beacons()
        start_s = loop.time()
        deadline = start_s + s.timeout_s
        while finish is None:
            try:
                report = await reports.get(deadline=deadline)
            except TimeoutError:
                break
            if isinstance(report.item, Finish):
                finish = report.item
        sim_s = loop.time() - start_s
    return _truth(s, sim, finish, sim_s)


def _truth(s: Setup, sim: SimWorld, finish: Finish | None, sim_s: float) -> dict[str, object]:
    truth = sim.truth
    r, w = truth.pose("reference"), truth.pose("walker")
    distance = math.hypot(w.x_m - r.x_m, w.y_m - r.y_m)
    radio = RadioConfig(address=WALKER)
    power = tx_power_dbm_for_pl(4 if radio.power_level is None else radio.power_level)
    static = sim.channel.field_dbm(
        np.array([r.x_m, r.y_m]),
        r.heading_rad,
        np.array([[w.x_m, w.y_m]]),
        radio.channel,
        power,
        rx_heading_rad=np.array([w.heading_rad]),
    )
    detail = dict(finish.detail) if finish is not None else {}
    return {
        "seed": s.seed,
        "outcome": finish.outcome if finish is not None else "timeout",
        "sim_s": round(sim_s, 1),
        "distance_m": round(distance, 2),
        "mean_dbm": round(float(sim.channel.mean_dbm(distance, radio.channel, power)), 1),
        "static_dbm": round(float(np.ravel(static)[0]), 1),
        "estimate_dbm": detail.get("link_estimate_dbm"),
        "check_dbm": detail.get("check_dbm"),
        "legs": detail.get("legs"),
        "path_m": round(float(truth.distance_travelled()[truth.index_of("walker")]), 2),
        "collisions": sum(1 for c in truth.collisions() if c.robot == "walker"),
    }


def run(s: Setup) -> dict[str, object]:
    return vtime.run(_trial(s))


def _error(s: Setup, why: str) -> dict[str, object]:
    return {"seed": s.seed, "outcome": "error", "error": why}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--link-dbm", type=float, default=-80.0)
    parser.add_argument("--margin-db", type=float, default=DescentConfig().margin_db)
    parser.add_argument("--arena-m", type=float, default=24.0)
    parser.add_argument("--start-m", type=float, default=0.5)
    parser.add_argument("--timeout-s", type=float, default=1200.0)
    parser.add_argument("--antenna-gain-dbi", type=float, default=0.0)
    parser.add_argument("--max-stalled-legs", type=int, default=DescentConfig().max_stalled_legs)
    parser.add_argument("--jobs", type=int, default=1)
    a = parser.parse_args()
    base = Setup(
        a.seed,
        a.link_dbm,
        a.margin_db,
        a.arena_m,
        a.start_m,
        a.timeout_s,
        a.antenna_gain_dbi,
        a.max_stalled_legs,
    )
    setups = [dataclasses.replace(base, seed=a.seed + k) for k in range(a.trials)]
    t0 = time.monotonic()
    trials = run_trials(run, setups, jobs=a.jobs, on_error=_error)
    ok = [t for t in trials if t["outcome"] != "error"]

    def median(key: str) -> float | None:
        values = [float(t[key]) for t in ok if isinstance(t.get(key), int | float)]  # type: ignore[arg-type]
        return round(statistics.median(values), 2) if values else None

    summary = {
        "link_dbm": a.link_dbm,
        "stop_dbm": a.link_dbm + a.margin_db,
        "trials": trials,
        "outcomes": {
            o: sum(t["outcome"] == o for t in trials) for o in {t["outcome"] for t in trials}
        },
        "median_distance_m": median("distance_m"),
        "median_mean_dbm": median("mean_dbm"),
        "median_static_dbm": median("static_dbm"),
        "median_sim_s": median("sim_s"),
        "below_link": sum(1 for t in ok if float(t["static_dbm"]) < a.link_dbm),  # type: ignore[arg-type]
        "wall_s": round(time.monotonic() - t0, 1),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
