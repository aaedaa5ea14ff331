"""The motor guard's shell: LCM and asyncio around :class:`swarm.motion.guard.MotorGuardCore`.

:class:`MotorGuard` subscribes ``<bot>/base_cmd`` (``fearing.base_cmd``) on an LCM instance
served from the asyncio loop through its file descriptor, tells the core every command it
hears, asks it at the core's deadline, and publishes a stop ``fearing.base_cmd`` (its own
header ``seq``, ``time`` the wall clock) when the core says so, reporting each stop to
``report`` (the CLI prints one line). :func:`spawn_guard` starts
``python -m swarm motor-guard`` as a process of its own session, for ``run``, and returns
once it is listening.

Guaranteed:

- Times are the loop's clock (monotonic); a stop follows ``quiet_s`` of quiet after a moving
  command, never sooner (the core's guarantee). It is published ``stop_copies`` times (3 by
  default), ``stop_gap_s`` (0.05 s) apart, each copy with its own ``seq``, so that one lost
  datagram does not leave the robot driving; a moving command heard between copies cancels
  the rest, so a late copy never stops a sender that has come back.
- With ``parent``, :meth:`MotorGuard.run` returns once that process has ended *and* the
  robot is still (its last command a stop, or the guard's own stop published, every copy).
  The parent is watched through a pidfd, so a zombie counts as ended and nothing polls.
- A ``base_cmd`` that does not decode is ignored (counted in :attr:`MotorGuard.bad_messages`).
- A URL LCM cannot open is a :class:`~swarm.errors.ConfigError` naming it; a failed publish
  is a :class:`~swarm.errors.LinkError`.

Not guaranteed: that the stop reaches the robot (UDP datagrams, no acknowledgement), nor
a stop time tighter than ``quiet_s`` plus the loop's latency (bench/motor_guard.py measures it).
"""

from __future__ import annotations

import asyncio
import os
import select
import subprocess
import sys
import time
from collections.abc import Callable

import lcm

from swarm.errors import ConfigError, LinkError, UsageError
from swarm.lcm_io import decode_duties, encode_duties, handle_pending
from swarm.motion.guard import DEFAULT_QUIET_S, MotorGuardCore, StopNeeded
from swarm.motors import STOP

__all__ = [
    "GUARD_READY_S",
    "READY",
    "STOP_COPIES",
    "STOP_GAP_S",
    "MotorGuard",
    "open_lcm",
    "spawn_guard",
]

READY = b"ready\n"
"""What a guard started with ``--ready-fd`` writes there once it is listening."""
GUARD_READY_S = 30.0
"""How long :func:`spawn_guard` waits for that (a guard starts in about 0.2 s)."""
STOP_COPIES = 3
"""How many times each stop is published (the node takes a repeated stop as one)."""
STOP_GAP_S = 0.05
"""The time between copies: a burst of loss on a loaded host does not take them all."""


def open_lcm(url: str) -> lcm.LCM:
    """An LCM instance on ``url``, or a :class:`ConfigError` naming it."""
    try:
        return lcm.LCM(url)
    except (OSError, RuntimeError) as exc:
        raise ConfigError(f"--lcm {url}: LCM cannot open it ({exc})") from exc


class MotorGuard:
    """Guards robot ``bot``'s motors on ``lc``; see the module docstring."""

    def __init__(
        self,
        lc: lcm.LCM,
        bot: str,
        *,
        quiet_s: float = DEFAULT_QUIET_S,
        report: Callable[[StopNeeded], None] | None = None,
        ready: Callable[[], None] | None = None,
        url: str = "lcm",
        stop_copies: int = STOP_COPIES,
        stop_gap_s: float = STOP_GAP_S,
    ) -> None:
        if stop_copies < 1 or not stop_gap_s > 0:
            raise UsageError(
                f"stop_copies must be >= 1 and stop_gap_s > 0, got {stop_copies}, {stop_gap_s}"
            )
        self._lc = lc
        self._bot = bot
        self._url = url
        self._core = MotorGuardCore(quiet_s)
        self._report = report
        self._ready = ready
        self._seq = 0
        self._stop_copies = stop_copies
        self._stop_gap_s = stop_gap_s
        self._copies_left = 0
        self._copy_at: float | None = None
        self._heard = asyncio.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self.stops: list[StopNeeded] = []
        """Every stop published, in order."""
        self.bad_messages = 0
        self._subscription = lc.subscribe(self.channel, self._on_command)

    @property
    def channel(self) -> str:
        return f"{self._bot}/base_cmd"

    @property
    def core(self) -> MotorGuardCore:
        return self._core

    async def run(self, parent: int | None = None) -> None:
        """Guard until cancelled, or, with ``parent``, until it is gone and the robot still."""
        loop = asyncio.get_running_loop()
        self._loop = loop
        gone = _ended(parent, loop) if parent is not None else None
        loop.add_reader(self._lc.fileno(), self._handle_pending)
        if self._ready is not None:
            self._ready()
        try:
            while not (gone is not None and gone.is_set() and self._settled):
                await self._wait(loop, gone)
                self._poll(loop.time())
        finally:
            loop.remove_reader(self._lc.fileno())
            self._lc.unsubscribe(self._subscription)

    @property
    def _settled(self) -> bool:
        return self._core.still and self._copy_at is None

    async def _wait(self, loop: asyncio.AbstractEventLoop, gone: asyncio.Event | None) -> None:
        deadlines = [d for d in (self._core.next_deadline(), self._copy_at) if d is not None]
        deadline = min(deadlines, default=None)
        timeout = None if deadline is None else max(0.0, deadline - loop.time())
        self._heard.clear()
        waits = [asyncio.ensure_future(self._heard.wait())]
        if gone is not None and not gone.is_set():
            waits.append(asyncio.ensure_future(gone.wait()))
        try:
            await asyncio.wait(waits, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for waiter in waits:
                waiter.cancel()

    def _poll(self, now: float) -> None:
        self._copy(now)
        stop = self._core.poll(now)
        if stop is None:
            return
        self._publish_stop()
        self._copies_left = self._stop_copies - 1
        self._schedule_copy(now)
        self.stops.append(stop)
        if self._report is not None:
            self._report(stop)

    def _copy(self, now: float) -> None:
        """Publish the next copy of the last stop when it is due; none once the robot drives."""
        if self._copy_at is None:
            return
        if not self._core.still:
            self._copies_left, self._copy_at = 0, None
            return
        if now < self._copy_at:
            return
        self._publish_stop()
        self._copies_left -= 1
        self._schedule_copy(now)

    def _schedule_copy(self, now: float) -> None:
        self._copy_at = now + self._stop_gap_s if self._copies_left else None

    def _handle_pending(self) -> None:
        handle_pending(self._lc)

    def _on_command(self, channel: str, data: bytes) -> None:
        duties = decode_duties(data)
        if duties is None:
            self.bad_messages += 1
            return
        now = self._loop.time() if self._loop is not None else time.monotonic()
        self._core.command(*duties, now)
        self._heard.set()

    def _publish_stop(self) -> None:
        try:
            self._lc.publish(self.channel, encode_duties(STOP, self._seq, time.time()))
        except OSError as exc:
            raise LinkError(f"{self._url}: cannot publish {self.channel}: {exc}") from exc
        self._seq = (self._seq + 1) % 2**31


def _ended(pid: int, loop: asyncio.AbstractEventLoop) -> asyncio.Event:
    """An event set once process ``pid`` has ended (at once if there is no such process)."""
    gone = asyncio.Event()
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        gone.set()
        return gone

    def ended() -> None:
        loop.remove_reader(fd)
        os.close(fd)
        gone.set()

    loop.add_reader(fd, ended)
    return gone


def spawn_guard(
    bot: str,
    lcm_url: str,
    *,
    quiet_s: float = DEFAULT_QUIET_S,
    stdout: int | None = None,
    ready_s: float = GUARD_READY_S,
) -> subprocess.Popen[bytes]:
    """Start ``python -m swarm motor-guard`` for ``bot`` on ``lcm_url``, watching this process,
    and return once it is listening.

    It runs in a session of its own, so a signal to this process's group (a SIGKILL of the
    bot) does not reach it; it exits by itself once this process is gone and the robot still.
    The caller terminates it (SIGTERM: exit 0) on a clean exit. Its output goes to
    ``stdout`` (default: this process's).

    It is handed the write end of a pipe (``--ready-fd``) and says ``ready`` on it once
    subscribed, so a robot never drives before its guard hears it. A guard that exits first,
    or is not listening within ``ready_s`` (then it is killed), is a :class:`LinkError`.
    """
    read_fd, write_fd = os.pipe()
    command = [
        sys.executable,
        "-m",
        "swarm",
        "motor-guard",
        "--bot",
        bot,
        "--lcm",
        lcm_url,
        "--quiet-s",
        repr(quiet_s),
        "--parent",
        str(os.getpid()),
        "--ready-fd",
        str(write_fd),
    ]
    try:
        guard = subprocess.Popen(
            command, start_new_session=True, stdout=stdout, pass_fds=(write_fd,)
        )
    finally:
        os.close(write_fd)
    try:
        _await_ready(guard, read_fd, ready_s, bot)
    except BaseException:
        guard.kill()
        guard.wait()
        raise
    finally:
        os.close(read_fd)
    return guard


def _await_ready(guard: subprocess.Popen[bytes], fd: int, ready_s: float, bot: str) -> None:
    deadline = time.monotonic() + ready_s
    said = b""
    while READY not in said:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise LinkError(f"the motor guard for {bot} was not listening within {ready_s:g} s")
        chunk = os.read(fd, 64)
        if not chunk:
            try:
                status: int | None = guard.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                status = None
            raise LinkError(
                f"the motor guard for {bot} exited (status {status}) before it was listening"
            )
        said += chunk
