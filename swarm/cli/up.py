"""``python -m swarm up``: a live multi-process swarm on this machine."""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
from typing import Any

from swarm.cli.argtypes import non_empty_path, positive_float
from swarm.cli.console import print_error
from swarm.cli.mission_options import add_mission_options, world_arguments
from swarm.launcher import UpOptions, check_out, launch

__all__ = ["register"]

_DESCRIPTION = """\
Start a live swarm on this machine, one process per robot, as on the robots themselves:
'python -m swarm world' (the simulated robots in real time, each with an emulated XBee
on a pty and an emulated zumy_lcm_node on LCM), then 'python -m swarm run --bot N' for
every robot, over LCM multicast on loopback (ttl=0). Every line they print is shown
prefixed by who printed it. Ctrl-C stops them all.

Writes OUT/world/ (swarm.toml, calibration.toml, truth.csv, world.lcmlog), OUT/<bot>.lcmlog
(each bot's log) and OUT/state/<bot>/ (each bot's boot epoch). Draw them afterwards with
  python -m swarm replay OUT/world/world.lcmlog OUT/*.lcmlog --out OUT/replay

LCM multicast on loopback needs a multicast route; if the world cannot open LCM, add one:
  sudo ip route add 224.0.0.0/4 dev lo
"""


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "up",
        help="start a world and every bot as separate processes on this machine",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add_mission_options(parser, bots=3)
    add("--out", type=non_empty_path, required=True, metavar="DIR", help="output directory")
    add("--lcm", default="udpm://239.255.76.67:7667?ttl=0", metavar="URL", help="LCM URL")
    add("--duration-s", type=positive_float, help="stop everything after this long")
    add("--until-complete", action="store_true", help="stop once the mission is complete")
    add("--no-guard", action="store_true", help="run the bots without motor guards")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_out(args.out)
    options = UpOptions(
        args.out,
        scene=args.scene,
        bots=args.bots,
        lcm=args.lcm,
        world_args=tuple(world_arguments(args)),
        run_args=("--no-guard",) if args.no_guard else (),
        duration_s=args.duration_s,
        until_complete=args.until_complete,
    )
    outcome = asyncio.run(_main(options))
    codes = " ".join(f"{name}={code}" for name, code in outcome.exit_codes.items())
    took = (
        ""
        if outcome.complete_after_s is None
        else f"; mission complete after {outcome.complete_after_s:.1f} s"
    )
    print_error(f"swarm up: {outcome.reason}{took}; exit codes: {codes}")
    failed = [n for n, c in outcome.exit_codes.items() if c not in (0, None)]
    return 1 if failed and outcome.reason.endswith("exited") else 0


def _echo(who: str, line: str) -> None:
    sys.stdout.write(f"{who:>5} | {line}\n")
    sys.stdout.flush()


async def _main(options: UpOptions) -> Any:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    return await launch(options, stop, _echo)
