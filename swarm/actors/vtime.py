"""A deterministic asyncio event loop on a virtual clock.

:class:`VirtualTimeLoop` is a :class:`asyncio.SelectorEventLoop` whose ``time()`` is a
virtual clock. Whenever the loop has nothing ready to run and would sleep until its next
timer, it polls its file descriptors without waiting and, if none is ready, jumps the
clock forward by exactly the time it would have slept. ``asyncio.sleep``,
``asyncio.timeout``, ``asyncio.wait_for``, ``loop.call_later`` and ``loop.call_at`` work
unchanged, because they all read ``loop.time()``; a program that sleeps for an hour of
virtual time finishes as soon as its CPU work is done.

Guaranteed:

- Virtual time never moves while a callback is ready to run: it advances only when
  every task is waiting, so "nothing else happens in between" reasoning about time is
  exact. It never goes backwards.
- The clock starts at ``start_time`` and is only ever advanced by the loop's own
  select timeout (the delay to the earliest timer), so the same program, with the same
  inputs, runs the same callbacks in the same order at the same virtual times.
- Real file descriptors (sockets, a pty) may be registered and work. When the loop
  would sleep, they are polled with timeout 0 first; ready I/O is served before time
  moves. While none is registered (only the loop's own self-pipe), the loop makes no
  system call per cycle: it polls only when it must block (no timer), when another
  thread has handed it work (``call_soon_threadsafe``; time then does not move in
  that cycle), and once every 64 cycles (signals, a stray wake-up byte).

Not guaranteed:

- Time spent *outside* the loop is invisible. If a real peer on a registered fd (an
  emulator in another process, a pty whose kernel side delivers a little later) has
  not answered at the instant the loop polls, the clock jumps to the next timer anyway,
  so a timeout may fire "early" compared with wall-clock time. Pass ``io_wait_s`` to
  wait up to that many *real* seconds for registered fds before jumping (this trades
  determinism for fidelity; the default 0 keeps runs deterministic).
- Threads (``run_in_executor``, ``asyncio.to_thread``) run in real time while the
  virtual clock keeps jumping: ``wait_for(to_thread(f), 1.0)`` may time out while
  ``f`` is still running. The loop blocks for real only when there is no timer at
  all (it then waits on its self-pipe, as ``asyncio.run`` does at shutdown).
- A program that waits forever with no timer and no I/O hangs, exactly as it would on
  the standard loop.
- Determinism is as good as the program's: stdlib code that iterates over a *set* of
  tasks (``TaskGroup`` aborting its children, ``asyncio.run`` cancelling leftovers)
  orders them by object identity, so the order of those cancellations may vary.

Why not ``looptime``: looptime 0.9 (MIT, typed) was evaluated. It does the same basic
trick, but it is built as a pytest plugin that patches loops (installing it adds a
``pytest11`` entry point to every test run in the venv), it runs 42 no-op loop cycles
before every time jump and paces executor work against real time, and its
end-of-time / idle-timeout machinery injects exceptions into tasks. We need a loop for
the soak tool and the simulator, not only for tests, with no heuristics that depend
on real time. A ~100-line subclass using only public asyncio API (a custom selector
passed to ``SelectorEventLoop``) is smaller than the dependency and easier to reason
about, so swarm uses its own. It relies on one private detail of CPython's loop: the
``_clock_resolution`` attribute, which it turns into a property (see the class). It
also overrides the public ``call_soon_threadsafe``, to notice other threads' work.
"""

from __future__ import annotations

import asyncio
import math
import selectors
from collections.abc import Callable, Coroutine, Mapping
from contextvars import Context
from typing import Any, TypeVar, TypeVarTuple

__all__ = ["VirtualTimeLoop", "is_virtual", "new_event_loop", "now", "run"]

T = TypeVar("T")
_Ts = TypeVarTuple("_Ts")


class _Clock:
    """The virtual clock shared by a loop and its selector."""

    __slots__ = ("floor", "now", "resolution", "woken")

    def __init__(self, start_time: float) -> None:
        self.now = float(start_time)
        self.floor = 1e-9
        self.resolution = self.floor
        self.woken = False
        """Set when another thread may have handed the loop work (``call_soon_threadsafe``)."""
        self.advance(0.0)

    def advance(self, dt: float) -> None:
        self.now += dt
        # asyncio runs a timer once ``when < time() + _clock_resolution``. A real clock
        # moves on, but ours stands still between jumps: far from zero (a Unix-time
        # start) adding 1 ns no longer changes the float, and a timer due exactly now
        # would never run. So the resolution is at least two ulps of the current time.
        self.resolution = max(self.floor, 2 * math.ulp(self.now))


class _VirtualSelector(selectors.BaseSelector):
    """A selector that turns "sleep for timeout" into "advance the clock by timeout".

    Registration is delegated to a real selector, so real fds keep working. While the
    loop's self-pipe is the only registered fd, the real selector is not asked at all
    (no system call per loop cycle), except to block when there is no timer, when
    another thread has woken the loop, and once every ``_POLL_EVERY`` calls.
    """

    _POLL_EVERY = 64

    def __init__(self, clock: _Clock, io_wait_s: float) -> None:
        self._real = selectors.DefaultSelector()
        self._clock = clock
        self._io_wait_s = io_wait_s
        self._self_pipe_keys = 1  # the loop registers its self-pipe first
        self._fds = 0
        self._calls = 0

    def register(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        key = self._real.register(fileobj, events, data)
        self._fds += 1
        return key

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        key = self._real.unregister(fileobj)
        self._fds -= 1
        return key

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.modify(fileobj, events, data)

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._real.get_map()

    def close(self) -> None:
        self._real.close()

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        if timeout is None:
            # No timer at all: only I/O or another thread can wake us. Block for real.
            return self._real.select(None)
        clock = self._clock
        self._calls += 1
        if self._fds <= self._self_pipe_keys and not clock.woken and self._calls % self._POLL_EVERY:
            if timeout > 0:
                clock.advance(timeout)
            return []
        woken, clock.woken = clock.woken, False
        ready = self._real.select(0)
        if ready or timeout <= 0 or woken:  # (a thread's work is run before time moves)
            return ready
        if self._io_wait_s > 0 and self._fds > self._self_pipe_keys:
            ready = self._real.select(min(timeout, self._io_wait_s))
            if ready:
                return ready
        clock.advance(timeout)
        return []


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """A selector event loop whose clock is virtual; see the module docstring."""

    def __init__(self, *, start_time: float = 0.0, io_wait_s: float = 0.0) -> None:
        self._vclock = _Clock(start_time)
        super().__init__(selector=_VirtualSelector(self._vclock, io_wait_s))

    def time(self) -> float:
        return self._vclock.now

    def call_soon_threadsafe(
        self,
        callback: Callable[[*_Ts], object],
        *args: *_Ts,
        context: Context | None = None,
    ) -> asyncio.Handle:
        self._vclock.woken = True  # before the handle is queued: select then polls
        return super().call_soon_threadsafe(callback, *args, context=context)

    # See _Clock.advance. CPython's loop reads this private attribute once per cycle.
    @property
    def _clock_resolution(self) -> float:
        return self._vclock.resolution

    @_clock_resolution.setter
    def _clock_resolution(self, value: float) -> None:
        self._vclock.floor = value
        self._vclock.advance(0.0)


def new_event_loop(*, start_time: float = 0.0, io_wait_s: float = 0.0) -> VirtualTimeLoop:
    """A fresh :class:`VirtualTimeLoop` (for ``asyncio.Runner(loop_factory=...)``)."""
    return VirtualTimeLoop(start_time=start_time, io_wait_s=io_wait_s)


def run(
    coro: Coroutine[Any, Any, T],
    *,
    start_time: float = 0.0,
    io_wait_s: float = 0.0,
    debug: bool | None = None,
) -> T:
    """Run ``coro`` to completion on a new virtual-time loop, like :func:`asyncio.run`."""
    with asyncio.Runner(
        debug=debug,
        loop_factory=lambda: VirtualTimeLoop(start_time=start_time, io_wait_s=io_wait_s),
    ) as runner:
        return runner.run(coro)


def now() -> float:
    """The running loop's clock (virtual on a :class:`VirtualTimeLoop`), in seconds."""
    return asyncio.get_running_loop().time()


def is_virtual(loop: asyncio.AbstractEventLoop | None = None) -> bool:
    """Whether ``loop`` (default: the running loop) runs on virtual time."""
    return isinstance(loop if loop is not None else asyncio.get_running_loop(), VirtualTimeLoop)
