"""The ``swarm`` command line: ``swarm <command> [options]`` or ``python -m swarm ...``.

Each subcommand lives in its own module under :mod:`swarm.cli` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a function
``(args) -> int`` (the exit status). Options use the shared argument types of
:mod:`swarm.cli.argtypes`; output goes through :mod:`swarm.cli.console`, and questions
to the operator through :mod:`swarm.cli.prompt`.

Guaranteed: a value argparse refuses, and a :class:`swarm.errors.SwarmError` raised by
a command (also from inside an asyncio task group), is a user-facing error: one line on
stderr, ``swarm <command>: error: <message>``, without a traceback, and :func:`main`
returns 2. Ctrl-C returns 130, and a reader that goes away (``| head``) 141, without a
traceback. ``--help`` still exits through ``SystemExit(0)``.
Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from swarm.cli.argtypes import integer
from swarm.cli.console import print_error
from swarm.errors import SwarmError

__all__ = ["COMMAND_MODULES", "build_parser", "integer", "main", "register_modules"]

COMMAND_MODULES: tuple[str, ...] = (
    "swarm.cli.soak",
    "swarm.cli.diagram",
    "swarm.cli.radio",
    "swarm.cli.survey",
    "swarm.cli.field",
    "swarm.cli.trend",
    "swarm.cli.calibrate",
    "swarm.cli.ascent",
    "swarm.cli.sweep",
    "swarm.cli.sim",
    "swarm.cli.run",
    "swarm.cli.up",
    "swarm.cli.world",
    "swarm.cli.motor_guard",
    "swarm.cli.replay",
)

_DESCRIPTION = """\
swarm coordinates small ground robots (Zumy, XBee Series 1 radios) that explore
by radio signal strength alone. The same code runs on the robots and against a
simulated world of emulated XBees.
"""


class _ParseError(Exception):
    def __init__(self, parser: argparse.ArgumentParser, message: str) -> None:
        super().__init__(message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors reach :func:`main` instead of exiting."""

    def error(self, message: str) -> NoReturn:
        raise _ParseError(self, message)


def _prog() -> str:
    return "swarm" if Path(sys.argv[0]).name == "swarm" else "python -m swarm"


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or, when ``argv`` starts with a command's name, of that
    one only: its module alone is imported, so ``motor-guard`` starts in about 0.1 s rather
    than the 0.9 s that importing every command takes."""
    parser = _Parser(
        prog=_prog(),
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>", required=True)
    register_modules(sub, _modules_for(argv))
    return parser


def _modules_for(argv: Sequence[str] | None) -> Sequence[str]:
    named = [m for m in COMMAND_MODULES if argv and _command_of(m) == argv[0]]
    return named or COMMAND_MODULES


def _command_of(module: str) -> str:
    """The command a module registers: ``swarm.cli.motor_guard`` is ``motor-guard``."""
    return module.rsplit(".", 1)[1].replace("_", "-")


def register_modules(sub: Any, names: Sequence[str]) -> None:
    """Let each command module in ``names`` add its parser to ``sub``.

    A module that is not installed is skipped; an import error inside one is not.
    """
    for name in names:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    try:
        args = parser.parse_args(argv)
    except _ParseError as exc:
        name = exc.parser.prog.removeprefix(parser.prog).strip()
        where = f"swarm {name}" if name else "swarm"
        print_error(f"{where}: error: {exc} (see: {exc.parser.prog} --help)")
        return 2
    name = " ".join(n for n in (args.command, getattr(args, "radio_command", None)) if n)
    try:
        status: int = args.func(args)
    except SwarmError as exc:
        print_error(f"swarm {name}: error: {exc}")
        return 2
    except BaseExceptionGroup as group:
        from swarm.actors.base import sole_error

        error = sole_error(group, SwarmError)
        if error is None:
            raise
        print_error(f"swarm {name}: error: {error}")
        return 2
    except KeyboardInterrupt:
        print_error(f"swarm {name}: interrupted")
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return 141  # 128 + SIGPIPE, as a shell reports a reader that went away
    return status


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush cannot fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)
