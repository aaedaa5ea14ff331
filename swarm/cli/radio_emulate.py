"""``python -m swarm radio emulate``: emulated XBee Series 1 modules on pseudo-terminals.

Creates ``--bots`` modules on one shared simulated medium, placed on a line
``--spacing-m`` apart (log-distance link model), each served on its own pty. Prints
one line per module, ``<device path> MY=0x2001 serial://<device path>?baud=57600&api=1``,
then runs in real time until Ctrl-C or SIGTERM, and exits cleanly (status 0).

Module ``k`` (from 1) starts with ``MY = --first-address + k - 1`` (default 0x2001,
the authors' ``0x20NN`` scheme, FACTS §1) and otherwise the emulator's defaults
(CH 0x0C, ID 0x3332, AP from ``--api``, 57600 baud): the radio code configures the rest
with AT frames, as it does on hardware. Only the modules are emulated; no bot runs here.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from typing import Any

from swarm.cli import integer
from swarm.errors import ConfigError
from swarm.sim.emulator import ModuleConfig
from swarm.sim.linkmodel import StaticPositions
from swarm.sim.medium import Medium
from swarm.sim.pty_host import PtyHost

__all__ = ["register"]

_DESCRIPTION = """\
Emulate XBee Series 1 modules (API mode 1 or 2) on pseudo-terminals. Each module is a
device that the real serial radio code opens like /dev/ttyUSB0; all of them share one
simulated radio medium (CSMA, ACKs and retries, collisions, RSSI from a log-distance
model, bytes paced at the baud rate). Prints one line per module (device path, the MY
address it answers with, an example port URL), then runs until Ctrl-C.
"""


def register(sub: Any) -> None:
    """Add ``radio emulate`` to the ``radio`` subcommands."""
    parser: argparse.ArgumentParser = sub.add_parser(
        "emulate",
        help="emulated XBee modules on ptys",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--bots", type=int, default=2, help="number of modules (default 2)")
    parser.add_argument(
        "--spacing-m", type=float, default=1.0, help="distance between neighbours (default 1.0)"
    )
    parser.add_argument(
        "--first-address",
        type=integer,
        default=0x2001,
        help="MY of the first module; the others count up (default 0x2001)",
    )
    parser.add_argument("--api", type=int, choices=(1, 2), default=1, help="API mode (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the medium (default 0)")
    parser.set_defaults(func=_run)


def _check(args: argparse.Namespace) -> None:
    if not 1 <= args.bots <= 64:
        raise ConfigError(f"--bots must be within 1..64, got {args.bots}")
    if not args.spacing_m > 0:
        raise ConfigError(f"--spacing-m must be > 0, got {args.spacing_m}")
    if not (args.first_address >= 0 and args.first_address + args.bots - 1 < 0xFFFE):
        raise ConfigError("--first-address: every MY must be within 0..0xFFFD")


def _run(args: argparse.Namespace) -> int:
    _check(args)
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(_serve(args))
    return 0


async def _serve(args: argparse.Namespace) -> None:
    medium = Medium(StaticPositions.line(args.bots, args.spacing_m), seed=args.seed)
    hosts = [
        PtyHost(medium, i, ModuleConfig(address=args.first_address + i, api_mode=args.api))
        for i in range(args.bots)
    ]
    try:
        for host in hosts:
            print(f"{host.path} MY={host.emulator.config.address:#06x} {host.url}")
        sys.stdout.flush()
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        loop.add_signal_handler(signal.SIGTERM, stop.set)
        async with asyncio.TaskGroup() as tg:
            for host in hosts:
                tg.create_task(host.run())
            await stop.wait()
            raise _Stop
    except* _Stop:
        pass
    finally:
        for host in hosts:
            host.close()


class _Stop(Exception):
    """Raised inside the task group to end it cleanly."""
