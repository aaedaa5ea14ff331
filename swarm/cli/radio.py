"""``python -m swarm radio``: tools for XBee radios, real or emulated.

The subcommands live in their own modules (``radio_emulate``, ``radio_listen``),
each exposing ``register(subparsers)`` like the top-level commands.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarm.cli import register_modules

__all__ = ["register"]

_SUBCOMMANDS = ("swarm.cli.radio_emulate", "swarm.cli.radio_listen")


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "radio",
        help="XBee radio tools: emulate modules on ptys, listen to a radio",
        description=(
            "Tools for XBee Series 1 radios in API mode. 'emulate' creates emulated "
            "modules on pseudo-terminals that the real serial radio code opens like "
            "devices; 'listen' configures a radio (real or emulated) and shows a live "
            "per-sender RSSI table."
        ),
    )
    radio_sub = parser.add_subparsers(
        dest="radio_command", metavar="<radio command>", required=True
    )
    register_modules(radio_sub, _SUBCOMMANDS)
