"""``python -m swarm world``: the robots' stand-in, in real time (docs/world.md)."""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
from pathlib import Path
from typing import Any

from swarm.cli.argtypes import non_empty_path, positive_float
from swarm.cli.mission_options import add_mission_options, mission_settings
from swarm.sim.live import WorldOptions, parse_unplug, serve_world

__all__ = ["READY_PREFIX", "register", "run"]

READY_PREFIX = "world: ready "
"""The line on stdout, then the swarm file's path, once the world is up."""

_DESCRIPTION = """\
Run the simulated world in real time, as the robots' stand-in for bots in other
processes (python -m swarm run --bot N --config DIR/swarm.toml): the robots, the
channel and the air, one emulated XBee per robot on a pty, and per robot an emulated
zumy_lcm_node on --lcm (it runs the last <bot>/base_cmd it heard, with no watchdog, and
publishes <bot>/carrier_state at 2 Hz). The robots are placed, parametrised and
calibrated as python -m swarm sim does for the same scene, bots, mission and seed.

Writes DIR/calibration.toml, DIR/dev/<bot> (a stable link to each module's pty),
DIR/swarm.toml (the bots' addresses, names and ports, the LCM URL, the mission),
DIR/truth.csv (t_s,bot,x_m,y_m,heading_rad,left_cmd,right_cmd at 10 Hz) and
DIR/world.lcmlog (<bot>/pose, <bot>/base_cmd, <bot>/carrier_state). Ground-truth poses
are published on <bot>/pose (swarm_msgs.pose) for viewers; bots never read them.

Prints "world: ready DIR/swarm.toml" once everything is up; progress goes to stderr
every 10 s. Stops cleanly on Ctrl-C, SIGTERM or after --duration-s.
"""


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "world",
        help="run the simulated world in real time for bots in other processes",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add_mission_options(parser, bots=3)
    add("--lcm", required=True, metavar="URL", help="the LCM URL of the emulated nodes")
    add("--out", type=non_empty_path, required=True, metavar="DIR", help="output directory")
    add(
        "--duration-s",
        type=positive_float,
        default=None,
        metavar="T",
        help="stop after this much world time (default: run until stopped)",
    )
    add(
        "--unplug",
        type=_unplug,
        action="append",
        default=[],
        metavar="NAME@AT_S:FOR_S",
        help="unplug robot NAME's radio at AT_S s of world time for FOR_S s (repeatable)",
    )
    parser.set_defaults(func=run)


def _unplug(text: str) -> Any:
    try:
        return parse_unplug(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def options(args: argparse.Namespace) -> WorldOptions:
    """The world's options from the parsed arguments."""
    mission = mission_settings(args)
    return WorldOptions(
        out=Path(args.out),
        lcm_url=args.lcm,
        scene=args.scene,
        bots=args.bots,
        seed=args.seed,
        duration_s=args.duration_s,
        mission=mission,
        hop_m=args.hop_m,
        unplugs=tuple(args.unplug),
    )


def _ready(path: Path) -> None:
    print(f"{READY_PREFIX}{path}", flush=True)


async def _main(world: WorldOptions) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    signals = (signal.SIGINT, signal.SIGTERM)
    for signum in signals:
        loop.add_signal_handler(signum, stop.set)
    try:
        await serve_world(world, _ready, stop=stop)
    finally:
        for signum in signals:
            loop.remove_signal_handler(signum)


def run(args: argparse.Namespace) -> int:
    world = options(args)
    world.mission_config()  # a bad combination of options is an error before anything runs
    asyncio.run(_main(world))
    print("world: stopped", file=sys.stderr, flush=True)
    return 0
