"""``python -m swarm run --bot N``: one robot's whole stack, in this process."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import signal
import sys
from pathlib import Path
from typing import Any

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.cli.argtypes import integer_in, non_empty_path, positive_float, real_in
from swarm.robot_run import GUARD_QUIET_S, RunOptions, run_robot
from swarm.swarm_file import load_swarm_file

__all__ = ["register"]

_DESCRIPTION = """\
Run one robot's whole stack: its XBee radio, the command protocol, the RSSI sampler,
the beacon controller, the motor actor (over LCM to the robot's zumy_lcm_node) and the
mission's chain behaviour. Every robot of the swarm runs this with the same swarm file
and its own --bot.

On a Zumy (the XBee on USB, the motors on the robots' LCM network):
  python -m swarm run --bot 2 --config swarm.toml \\
      --port 'serial:///dev/ttyUSB0?baud=57600&api=1' --lcm 'udpm://239.255.76.67:7667?ttl=1'

Without robots, 'python -m swarm world' writes a swarm.toml for its emulated robots
(ptys and LCM on this machine), and 'python -m swarm up' starts the world and every bot.

The boot epoch is kept in --state-dir (default ~/.local/state/swarm/bot<N>) and rises on
every start, so peers never take a restarted bot for its old self. Unless --no-guard, a
'motor-guard' process is started in its own session: it stops the robot if this process
dies (the zumy_lcm_node keeps running its last command). Ctrl-C or SIGTERM stops the
motors and exits 0. One line per delivery, command outcome, state change and note goes
to stdout; --log FILE writes an LCM event log (frames heard, motor commands, state
changes) for 'python -m swarm replay'.
"""


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "run",
        help="run one robot's stack (on a Zumy, or against 'world')",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add(
        "--bot",
        type=integer_in(1, 0xFFFD, hex_digits=4),
        required=True,
        help="this robot's address in the swarm file",
    )
    add(
        "--config",
        type=non_empty_path,
        required=True,
        metavar="FILE",
        help="the swarm file (swarm.toml)",
    )
    add("--port", metavar="URL", help="the XBee's port URL (default: the bot's port in the file)")
    add("--lcm", metavar="URL", help="the LCM URL of the motors (default: the file's swarm.lcm)")
    add("--mission", choices=[m.value for m in Mission], help="override the file's mission")
    add("--algorithm", choices=[a.value for a in Algorithm], help="override the file's algorithm")
    add("--link-dbm", type=real_in(-100, -30, unit="dBm"), help="override the file's link level")
    add("--state-dir", type=non_empty_path, metavar="DIR", help="where the boot epoch is kept")
    add("--log", type=non_empty_path, metavar="FILE", help="write an LCM event log here")
    add("--no-guard", action="store_true", help="do not start a motor-guard process")
    add(
        "--guard-quiet-s",
        type=positive_float,
        default=GUARD_QUIET_S,
        help="the guard stops the robot after this long without commands (default "
        f"{GUARD_QUIET_S:g}: with the motors' 0.1 s refresh, within 0.5 s of this process's "
        "death)",
    )
    parser.set_defaults(func=run)


def _options(args: argparse.Namespace) -> RunOptions:
    config = load_swarm_file(args.config)
    config.bot(args.bot)
    mission = config.mission
    if args.mission is not None:
        mission = dataclasses.replace(mission, kind=Mission(args.mission))
    if args.algorithm is not None:
        mission = dataclasses.replace(mission, algorithm=Algorithm(args.algorithm))
    if args.link_dbm is not None:
        mission = dataclasses.replace(mission, link_dbm=args.link_dbm)
    state_dir = args.state_dir or Path.home() / ".local" / "state" / "swarm" / f"bot{args.bot}"
    return RunOptions(
        config,
        args.bot,
        state_dir,
        port=args.port,
        lcm=args.lcm,
        mission=mission,
        log=args.log,
        guard=not args.no_guard,
        guard_quiet_s=args.guard_quiet_s,
    )


def run(args: argparse.Namespace) -> int:
    options = _options(args)
    asyncio.run(_main(options))
    return 0


async def _main(options: RunOptions) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    await run_robot(options, stop, sys.stdout)
