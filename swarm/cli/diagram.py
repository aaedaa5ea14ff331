"""``python -m swarm diagram``: export the state diagrams from the machines."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from swarm import diagrams

__all__ = ["register"]


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "diagram",
        help="export the state diagrams of every state machine",
        description=(
            "Export every registered state machine (the command-cycle initiator and "
            "responder first, then the behaviour machines) as a diagram generated from "
            "the machine's own transition table by the transitions library. Mermaid "
            "needs nothing else and renders on GitHub; dot needs Graphviz."
        ),
    )
    parser.add_argument(
        "--format",
        choices=diagrams.FORMATS,
        default="mermaid",
        help="diagram language (default: mermaid)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/diagrams"),
        help="directory to write one file per machine into (default: docs/diagrams)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if the files in --out differ from the code",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.check:
        stale = [
            spec.name
            for spec in diagrams.registered()
            if _current(args.out, spec, args.format) is False
        ]
        for name in stale:
            print(f"{name}: diagram in {args.out} is out of date", file=sys.stderr)
        return 1 if stale else 0
    for path in diagrams.export(args.out, args.format):
        print(path)
    return 0


def _current(out: Path, spec: diagrams.MachineSpec, fmt: str) -> bool:
    suffix = ".mmd" if fmt == "mermaid" else ".dot"
    path = out / f"{spec.name}{suffix}"
    return path.is_file() and path.read_text() == diagrams.render(spec, fmt)
