"""Simulated seconds per wall second of the whole simulated radio world.

Every bot runs its full stack (radio, RSSI sampler, protocol actor idle, beacon
controller, motor actor at rest) on the shared medium with the calibrated channel and
the robots' world, on the virtual-time loop, at each radio fidelity asked for: ``bytes``
(the real radio actor, framing and serial pacing against an emulated XBee) and
``frames`` (:mod:`swarm.sim.frame_radio`). Every bot beacons at the period a swarm of
that size gets from the serial budget (:func:`swarm_beacon_period_s`: 0.05 s up to 11
bots, 0.075 s at 16, 0.31 s at 64, 1.27 s at 256). Like real bots, which are switched on
at different times, each starts beaconing at its own phase: a seeded random instant
within the first beacon period. The measured window opens one period later, when
every bot is beaconing, and lasts ``--sim-s`` simulated seconds; the counts below are
of that window, so they show frames really delivered, not collided.

Prints one JSON object per case (``--profile`` writes the top functions to stderr)::

    {"bots": 4, "fidelity": "frames", "realtime_factor": ..., "receptions_per_s": ...,
     "sim_s": 20.0, "wall_s": ..., "beacon_period_s": ...,
     "beacons_sent_per_bot_per_s": ..., "frames_delivered_per_bot_per_s": ...,
     "frames_heard_per_bot_per_s": ..., "medium": {...}}

``receptions_per_s`` is frames heard (by all bots) per wall-clock second;
``cpu_realtime_factor`` divides by the process's CPU time instead, which other work on a
shared machine disturbs less than the wall clock.

``frames_delivered`` are the copies the medium handed to a receiving module;
``frames_heard`` the ones that then crossed the module's serial line and reached the
bot's sampler (a saturated line drops the rest). With ``--repeat N`` the run is
repeated and the best wall time is reported (all of them in ``wall_s_runs``).

With ``--breakdown`` each case runs under cProfile and adds ``profile_shares``: each
subsystem's share of the run's own time (channel, medium, frame radio, emulator and pipe,
radio actor, codec, sampler, world, other actors, event loop, built-ins).

Run: ``.venv/bin/python bench/sim_speed.py [--bots 4 16 64 256] [--fidelity frames bytes]
[--sim-s S] [--repeat N] [--profile] [--breakdown]``.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import dataclasses
import json
import math
import pstats
import random
import sys
import time

from swarm.actors import vtime
from swarm.actors.radio_config import RadioConfig, swarm_beacon_period_s
from swarm.actors.radio_link import RadioLink
from swarm.bot import Bot, BotSpec, Site, build_bots, running
from swarm.sim.scene import RobotStart, Scene, default_scene
from swarm.sim.simworld import Fidelity, SimWorld

Result = dict[str, object]


def _scene(bots: int) -> Scene:
    side = math.ceil(math.sqrt(bots))
    spacing = min(0.35, 2.8 / side)
    starts = [
        RobotStart(f"{i + 1:02d}", 0.4 + (i % side) * spacing, 0.4 + (i // side) * spacing)
        for i in range(bots)
    ]
    return default_scene().with_robots(starts)


def _heard(bots: list[Bot]) -> int:
    return sum(sum(s.received for s in bot.sampler.senders()) for bot in bots)


def _counters(sim: SimWorld) -> dict[str, int]:
    stats = dataclasses.asdict(sim.medium.stats)
    return {k: v for k, v in stats.items() if isinstance(v, int)}


async def _run(bots: int, fidelity: Fidelity, sim_s: float, seed: int) -> Result:
    sim = SimWorld(_scene(bots), seed=seed, fidelity=fidelity)
    period = swarm_beacon_period_s(bots)
    specs = [
        BotSpec(
            i + 1,
            sim.url(name),
            motor_url=f"sim://{name}",
            radio=RadioConfig(address=i + 1, beacon_period_s=period),
        )
        for i, name in enumerate(sim.names)
    ]
    stacks = build_bots(specs, Site(world=sim))
    radios = [bot.radio for bot in stacks]
    async with running(*stacks, world=sim):
        result = await _measure_running(sim, stacks, radios, sim_s, seed, period)
    return {"bots": bots, "fidelity": fidelity.value, **result}


async def _measure_running(
    sim: SimWorld,
    stacks: list[Bot],
    radios: list[RadioLink],
    sim_s: float,
    seed: int,
    period: float,
) -> Result:
    bots = len(stacks)
    loop = asyncio.get_running_loop()
    phases = random.Random(seed)
    for r in radios:
        loop.call_later(phases.uniform(0.0, period), r.start_beacons)
    await asyncio.sleep(period)  # every bot is beaconing now
    heard0, medium0 = _heard(stacks), _counters(sim)
    sent0 = sum(r.stats.beacons_sent for r in radios)
    start_sim, start_wall, start_cpu = loop.time(), time.perf_counter(), time.process_time()
    await asyncio.sleep(sim_s)
    wall = time.perf_counter() - start_wall
    cpu = time.process_time() - start_cpu
    simulated = loop.time() - start_sim
    heard = _heard(stacks) - heard0
    sent = sum(r.stats.beacons_sent for r in radios) - sent0
    medium = {k: v - medium0[k] for k, v in _counters(sim).items()}

    def per_bot_s(count: int) -> float:
        return round(count / bots / simulated, 1)

    return {
        "realtime_factor": round(simulated / wall, 1),
        "receptions_per_s": round(heard / wall),
        "sim_s": round(simulated, 3),
        "wall_s": round(wall, 3),
        "cpu_realtime_factor": round(simulated / cpu, 1),
        "beacon_period_s": period,
        "beacons_sent_per_bot_per_s": per_bot_s(sent),
        "frames_delivered_per_bot_per_s": per_bot_s(medium["delivered"]),
        "frames_heard_per_bot_per_s": per_bot_s(heard),
        "medium": medium,
    }


_SUBSYSTEMS = (
    ("channel", ("swarm/sim/channel.py", "swarm/sim/fading.py", "swarm/sim/fields.py",
                 "swarm/sim/pathloss.py")),
    ("medium", ("swarm/sim/medium.py",)),
    ("frame radio", ("swarm/sim/frame_radio.py", "swarm/sim/serial_line.py")),
    ("emulator and pipe", ("swarm/sim/emulator.py", "swarm/sim/pipe.py")),
    ("radio actor and XBee host", ("swarm/actors/radio.py", "swarm/actors/serial_link.py",
                                   "swarm/protocol/xbee")),
    ("codec", ("swarm/protocol/codec.py", "swarm/protocol/message.py")),
    ("sampler", ("swarm/actors/sampler.py", "swarm/rssi/")),
    ("world", ("swarm/sim/world.py", "swarm/sim/robot.py", "swarm/sim/scene.py",
               "swarm/sim/simworld.py", "swarm/sim/motor_port.py")),
    ("other actors", ("swarm/actors/", "swarm/motion/", "swarm/behaviour/")),
    ("event loop", ("asyncio/", "swarm/actors/vtime.py", "heapq")),
)  # fmt: skip


def _shares(prof: cProfile.Profile) -> dict[str, float]:
    """Each subsystem's share of the profiled run's own time (numpy calls count for their
    Python caller; C built-ins, such as the loop's heap operations, count as "built-ins")."""
    totals: dict[str, float] = {}
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    for (path, _line, name), (_cc, _nc, tottime, _ct, _callers) in stats.items():
        where = path if path != "~" else name
        label = next(
            (label for label, parts in _SUBSYSTEMS if any(p in where for p in parts)),
            "built-ins" if path == "~" else "other",
        )
        totals[label] = totals.get(label, 0.0) + tottime
    whole = sum(totals.values()) or 1.0
    return {k: round(v / whole, 3) for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}


def _measure(
    bots: int,
    fidelity: Fidelity,
    sim_s: float,
    seed: int,
    repeat: int,
    profile: bool,
    breakdown: bool = False,
) -> Result:
    runs: list[Result] = []
    for _ in range(repeat):
        if profile or breakdown:
            prof = cProfile.Profile()
            result = prof.runcall(vtime.run, _run(bots, fidelity, sim_s, seed))
            if profile:
                pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(25)
            runs.append({**result, "profile_shares": _shares(prof)} if breakdown else result)
        else:
            runs.append(vtime.run(_run(bots, fidelity, sim_s, seed)))
    best = min(runs, key=lambda r: float(r["wall_s"]))  # type: ignore[arg-type]
    if repeat > 1:
        best = {**best, "wall_s_runs": [r["wall_s"] for r in runs]}
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--bots", type=int, nargs="+", default=[4, 16, 64, 256])
    parser.add_argument(
        "--fidelity", nargs="+", choices=[f.value for f in Fidelity], default=["frames", "bytes"]
    )
    parser.add_argument("--sim-s", type=float, default=None, help="default: 20, 10, 5, 5 s by size")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=1, help="runs per size; the best is kept")
    parser.add_argument("--profile", action="store_true", help="top functions to stderr")
    parser.add_argument(
        "--breakdown",
        action="store_true",
        help="run under cProfile and add each subsystem's share of the time (slower)",
    )
    args = parser.parse_args()
    for bots in args.bots:
        for fidelity in args.fidelity:
            sim_s = args.sim_s or (20.0 if bots <= 4 else 10.0 if bots <= 16 else 5.0)
            result = _measure(
                bots,
                Fidelity(fidelity),
                sim_s,
                args.seed,
                max(1, args.repeat),
                args.profile,
                args.breakdown,
            )
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
