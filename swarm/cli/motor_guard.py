"""``python -m swarm motor-guard``: stop a robot whose commands have gone quiet.

Runs :class:`swarm.motor_guard.MotorGuard` for ``--bot`` on ``--lcm``. It prints one line
once it is listening (``motor-guard BOT: watching BOT/base_cmd on URL ...``), then one line
per stop it publishes (:func:`stop_line`). Guaranteed: SIGINT and SIGTERM exit 0; with
``--parent PID`` it exits 0 once that process is gone and the robot is still; with
``--ready-fd FD`` it writes ``ready`` to that inherited descriptor, and closes it, once it
is listening (how :func:`swarm.motor_guard.spawn_guard` knows); a URL LCM cannot open is one
line on stderr and exit status 2. See docs/motor-guard.md.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
from typing import Any

from swarm.cli.argtypes import integer_in, positive_float
from swarm.motion.guard import DEFAULT_QUIET_S, StopNeeded
from swarm.motor_guard import READY, MotorGuard, open_lcm

__all__ = ["register", "stop_line"]

_DESCRIPTION = """\
Watch <bot>/base_cmd on LCM and publish a stop (fearing.base_cmd, both duties 0) once
commands have been quiet for --quiet-s while the last one was not a stop. A Zumy's
zumy_lcm_node has no watchdog: without this, a robot whose bot process dies drives on.

examples:
  python -m swarm motor-guard --bot 01 --lcm 'udpm://239.255.76.67:7667?ttl=1'
  python -m swarm motor-guard --bot 01 --lcm 'udpm://239.255.76.67:7667?ttl=0' --parent 4242
"""


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "motor-guard",
        help="stop a robot whose motor commands have gone quiet",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--bot", required=True, help="the robot's name: <bot>/base_cmd")
    parser.add_argument(
        "--lcm", required=True, help="LCM URL, e.g. udpm://239.255.76.67:7667?ttl=1"
    )
    parser.add_argument(
        "--quiet-s",
        type=positive_float,
        default=DEFAULT_QUIET_S,
        help=f"seconds of quiet before the stop (default {DEFAULT_QUIET_S})",
    )
    parser.add_argument(
        "--parent",
        type=integer_in(1),
        default=None,
        help="exit once this process is gone and the robot is still",
    )
    parser.add_argument(
        "--ready-fd",
        type=integer_in(0),
        default=None,
        help="write 'ready' to this inherited file descriptor once listening, and close it "
        "(for a supervisor that must not drive before the guard watches)",
    )
    parser.set_defaults(func=_run)


def stop_line(bot: str, stop: StopNeeded) -> str:
    """The line printed for each stop published."""
    last = stop.last
    return (
        f"motor-guard {bot}: published a stop after {stop.quiet_s:.3f} s of quiet "
        f"(last command left={last.left:+.3f} right={last.right:+.3f})"
    )


def _run(args: argparse.Namespace) -> int:
    lc = open_lcm(args.lcm)
    guard = MotorGuard(
        lc,
        args.bot,
        quiet_s=args.quiet_s,
        report=lambda stop: print(stop_line(args.bot, stop), flush=True),
        url=args.lcm,
        ready=lambda: _ready(args),
    )
    asyncio.run(_guard(guard, args.parent))
    return 0


def _ready(args: argparse.Namespace) -> None:
    print(
        f"motor-guard {args.bot}: watching {args.bot}/base_cmd on {args.lcm} "
        f"(stop after {args.quiet_s:g} s of quiet)",
        flush=True,
    )
    if args.ready_fd is not None:
        with contextlib.suppress(OSError):  # the supervisor gave up waiting: guard anyway
            os.write(args.ready_fd, READY)
        with contextlib.suppress(OSError):
            os.close(args.ready_fd)


async def _guard(guard: MotorGuard, parent: int | None) -> None:
    loop = asyncio.get_running_loop()
    task = asyncio.ensure_future(guard.run(parent))
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, task.cancel)
    try:
        await task
    except asyncio.CancelledError:
        if not task.cancelled():
            raise
    finally:
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(signum)
