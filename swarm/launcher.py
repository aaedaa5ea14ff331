"""``python -m swarm up``: one ``world`` and one ``run`` per bot on this machine.

:func:`launch` starts ``python -m swarm world`` with the scene, waits for its ready line
(``world: ready DIR/swarm.toml``), then starts ``python -m swarm run --bot N`` for every
bot of that file, each with its own state directory (``OUT/state/<name>``) and log
(``OUT/<name>.lcmlog``). Every line the processes print is shown prefixed by who printed
it (``world |``, ``01 |``...). It watches the bots' lines for the mission's completion.

It stops them all — SIGTERM to each process still running, SIGKILL to one still running
``stop_grace_s`` later — when it is told to stop (Ctrl-C, SIGTERM), after ``duration_s``,
once the mission is complete if ``until_complete``, or as soon as any process exits on its
own (a swarm with a dead member is not the swarm that was asked for).

Guaranteed: on every way out, no process it started is left running (the bots' motor
guards end by themselves once their bot is gone and its robot is stopped). The
:class:`Outcome` says how it ended and each process's exit status. Not guaranteed: that
LCM multicast works on this machine's loopback (it needs a multicast route; ``up`` says
so when the world cannot open LCM).
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.errors import ConfigError, LinkError

__all__ = ["Outcome", "UpOptions", "launch"]

READY = re.compile(r"^world: ready (?P<path>.+)$")
COMPLETE = re.compile(r"\bnote .*\bevent=mission_complete\b")


@dataclass(frozen=True, slots=True)
class UpOptions:
    """What to start: the world's options, and how the run ends."""

    out: Path
    scene: str = "corridor"
    bots: int = 3
    lcm: str = "udpm://239.255.76.67:7667?ttl=0"
    world_args: tuple[str, ...] = ()
    """More ``world`` options (``--seed``, ``--mission``, ``--link-dbm``...)."""
    run_args: tuple[str, ...] = ()
    """More ``run`` options for every bot (``--no-guard``...)."""
    duration_s: float | None = None
    until_complete: bool = False
    ready_timeout_s: float = 60.0
    stop_grace_s: float = 10.0


@dataclass(slots=True)
class Outcome:
    """How ``up`` ended."""

    reason: str = ""
    complete_after_s: float | None = None
    exit_codes: dict[str, int | None] = field(default_factory=dict)


Echo = Callable[[str, str], None]
"""Shown every line a process prints: (who, line)."""


def _swarm(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm", *args]


class _Proc:
    def __init__(self, name: str, proc: asyncio.subprocess.Process) -> None:
        self.name, self.proc = name, proc


async def launch(options: UpOptions, stop: asyncio.Event, echo: Echo) -> Outcome:
    """Start the world and the bots; run until one of the ends in the module docstring."""
    options.out.mkdir(parents=True, exist_ok=True)
    outcome = Outcome()
    procs: list[_Proc] = []
    started = time.monotonic()
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    complete = asyncio.Event()

    def on_line(name: str, line: str) -> None:
        echo(name, line)
        if name == "world" and not ready.done() and (m := READY.match(line)):
            ready.set_result(m.group("path"))
        elif name != "world" and COMPLETE.search(line) and outcome.complete_after_s is None:
            outcome.complete_after_s = time.monotonic() - started
            complete.set()

    async with asyncio.TaskGroup() as tg:
        try:
            world = await _start("world", _world_command(options), procs, tg, on_line)
            toml = await _wait_ready(ready, world, options.ready_timeout_s)
            for address, name in _bots(toml):
                command = _swarm(
                    "run", "--bot", str(address), "--config", toml,
                    "--state-dir", str(options.out / "state" / name),
                    "--log", str(options.out / f"{name}.lcmlog"), *options.run_args,
                )  # fmt: skip
                await _start(name, command, procs, tg, on_line)
            outcome.reason = await _until_end(options, procs, stop, complete)
        finally:
            await _stop_all(procs, options.stop_grace_s)
    outcome.exit_codes = {p.name: p.proc.returncode for p in procs}
    return outcome


def _world_command(options: UpOptions) -> list[str]:
    return _swarm(
        "world", "--scene", options.scene, "--bots", str(options.bots),
        "--lcm", options.lcm, "--out", str(options.out / "world"), *options.world_args,
    )  # fmt: skip


async def _start(
    name: str,
    command: Sequence[str],
    procs: list[_Proc],
    tg: asyncio.TaskGroup,
    on_line: Callable[[str, str], None],
) -> asyncio.subprocess.Process:
    proc = await asyncio.create_subprocess_exec(
        *command, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT
    )
    procs.append(_Proc(name, proc))
    tg.create_task(_pump(name, proc, on_line))
    return proc


async def _pump(
    name: str, proc: asyncio.subprocess.Process, on_line: Callable[[str, str], None]
) -> None:
    assert proc.stdout is not None
    async for raw in proc.stdout:
        on_line(name, raw.decode(errors="replace").rstrip("\n"))


async def _wait_ready(
    ready: asyncio.Future[str], world: asyncio.subprocess.Process, timeout_s: float
) -> str:
    ended: asyncio.Future[Any] = asyncio.ensure_future(world.wait())
    waits: set[asyncio.Future[Any]] = {ready, ended}
    try:
        done, _ = await asyncio.wait(waits, timeout=timeout_s, return_when="FIRST_COMPLETED")
    finally:
        ended.cancel()
    if ready in done:
        return ready.result()
    if ended in done:
        raise LinkError(
            f"the world exited with status {world.returncode} before it was ready "
            f"(its lines above say why; LCM multicast on loopback needs a route: "
            f"sudo ip route add 224.0.0.0/4 dev lo)"
        )
    raise LinkError(f"the world was not ready within {timeout_s:g} s")


def _bots(toml: str) -> list[tuple[int, str]]:
    from swarm.swarm_file import load_swarm_file

    config = load_swarm_file(toml)
    return [(b.address, b.label) for b in config.bots]


async def _until_end(
    options: UpOptions, procs: list[_Proc], stop: asyncio.Event, complete: asyncio.Event
) -> str:
    waits: dict[asyncio.Future[object], str] = {
        asyncio.ensure_future(stop.wait()): "stopped",
    }
    for p in procs:
        waits[asyncio.ensure_future(p.proc.wait())] = f"{p.name} exited"
    if options.until_complete:
        waits[asyncio.ensure_future(complete.wait())] = "mission complete"
    if options.duration_s is not None:
        waits[asyncio.ensure_future(asyncio.sleep(options.duration_s))] = "duration reached"
    try:
        done, _ = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for w in waits:
            w.cancel()
    return waits[next(iter(done))]


async def _stop_all(procs: list[_Proc], grace_s: float) -> None:
    """The bots first (they stop their motors through the world), then the world."""
    await _stop([p.proc for p in procs if p.name != "world"], grace_s)
    await _stop([p.proc for p in procs if p.name == "world"], grace_s)


async def _stop(procs: list[asyncio.subprocess.Process], grace_s: float) -> None:
    running = [p for p in procs if p.returncode is None]
    for proc in running:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
    if not running:
        return
    _, late = await asyncio.wait(
        [asyncio.ensure_future(p.wait()) for p in running], timeout=grace_s
    )
    for proc in running:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
    if late:
        await asyncio.wait(late)


def check_out(out: Path) -> None:
    """``out`` must be a directory or not exist yet."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: not a directory")
