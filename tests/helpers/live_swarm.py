"""A live swarm of processes for the cross-process fault tests: one ``world``, one ``run``
per bot, each process's lines collected with the wall-clock time they were read at.

Run inside a network namespace (:mod:`tests.helpers.netns`): the processes talk over LCM
``udpm`` multicast on the namespace's ``lo`` and over ptys.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


@dataclass
class Proc:
    name: str
    proc: asyncio.subprocess.Process
    lines: list[tuple[float, str]] = field(default_factory=list)
    pump: asyncio.Task[None] | None = None


class LiveSwarm:
    """Start, watch, signal and stop the processes of one live swarm under ``out``."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.procs: dict[str, Proc] = {}
        self.ended: list[Proc] = []
        self.toml: Path | None = None
        self._new_line = asyncio.Event()

    async def start(self, name: str, *args: str) -> Proc:
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "swarm", *args,
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
        )  # fmt: skip
        entry = Proc(name, proc)
        if name in self.procs:
            self.ended.append(self.procs[name])
        self.procs[name] = entry
        entry.pump = asyncio.create_task(self._pump(entry))
        return entry

    async def start_world(self, bots: int, *args: str) -> Path:
        await self.start(
            "world", "world", "--scene", "corridor", "--bots", str(bots), "--lcm", LCM_URL,
            "--out", str(self.out / "world"), *args,
        )  # fmt: skip
        _, found = await self.wait_line("world", r"^world: ready (?P<path>.+)$", 60)
        self.toml = Path(found.group("path"))
        return self.toml

    async def start_bot(self, address: int, *args: str) -> Proc:
        assert self.toml is not None
        name = f"{address:02d}"
        return await self.start(
            name, "run", "--bot", str(address), "--config", str(self.toml),
            "--state-dir", str(self.out / "state" / name),
            "--log", str(self.out / f"{name}-{len(self.ended)}.lcmlog"), *args,
        )  # fmt: skip

    async def wait_line(
        self, name: str, pattern: str, timeout_s: float, *, after: float = 0.0
    ) -> tuple[float, re.Match[str]]:
        """The first line of ``name`` (its current process) matching, read after ``after``.

        Past ``timeout_s`` it fails naming the pattern, with the process's last lines (what
        a CI log then shows of a live run)."""
        try:
            return await asyncio.wait_for(self._first(name, pattern, after), timeout_s)
        except TimeoutError:
            tail = "\n".join(f"  {line}" for _, line in self.procs[name].lines[-30:])
            raise AssertionError(
                f"{name} printed no {pattern!r} within {timeout_s} s; its last lines:\n{tail}"
            ) from None

    async def _first(self, name: str, pattern: str, after: float) -> tuple[float, re.Match[str]]:
        regex = re.compile(pattern)
        while True:
            for t, line in self.procs[name].lines:
                if t >= after and (m := regex.search(line)):
                    return t, m
            if self.procs[name].proc.returncode is not None and self.procs[name].pump:
                await self.procs[name].pump
                for t, line in self.procs[name].lines:
                    if t >= after and (m := regex.search(line)):
                        return t, m
                raise AssertionError(f"{name} exited before printing {pattern!r}")
            self._new_line.clear()
            await self._new_line.wait()

    def signal(self, name: str, signum: int) -> float:
        self.procs[name].proc.send_signal(signum)
        return time.time()

    async def stop_all(self, grace_s: float = 15.0) -> dict[str, int | None]:
        """SIGTERM the bots, then the world (bots stop their motors through it)."""
        bots = [p for name, p in self.procs.items() if name != "world"]
        world = [p for name, p in self.procs.items() if name == "world"]
        for group in (bots, world):
            running = [p for p in group if p.proc.returncode is None]
            for p in running:
                with contextlib.suppress(ProcessLookupError):
                    p.proc.send_signal(signal.SIGCONT)
                    p.proc.send_signal(signal.SIGTERM)
            for p in running:
                try:
                    await asyncio.wait_for(p.proc.wait(), grace_s)
                except TimeoutError:
                    p.proc.kill()
                    await p.proc.wait()
        for p in [*self.procs.values(), *self.ended]:
            if p.pump is not None:
                await p.pump
        return {name: p.proc.returncode for name, p in self.procs.items()}

    def transcript(self) -> dict[str, list[str]]:
        """Every process's lines (a restarted bot's earlier runs as ``NAME#k``)."""
        out: dict[str, list[str]] = {}
        for k, p in enumerate(self.ended):
            out[f"{p.name}#{k}"] = [line for _, line in p.lines]
        for name, p in self.procs.items():
            out[name] = [line for _, line in p.lines]
        return out

    async def _pump(self, entry: Proc) -> None:
        assert entry.proc.stdout is not None
        async for raw in entry.proc.stdout:
            entry.lines.append((time.time(), raw.decode(errors="replace").rstrip("\n")))
            self._new_line.set()
        await entry.proc.wait()
        self._new_line.set()
