"""The serial line between an XBee and its host, as arithmetic: when each frame's last byte
arrives, and which frames a full output buffer drops.

The ``frames`` fidelity (:mod:`swarm.sim.frame_radio`) uses these in place of the bytes
an emulated module (:mod:`swarm.sim.emulator`) really paces, with the same rules:

- A line carries ``rate_bytes_per_s`` (``baud / 10`` for 8N1) a frame at a time, in the
  order the frames were offered: a frame offered at ``now`` starts when the line is free
  and has arrived ``cost / rate`` later.
- The module's output buffer (:class:`BufferedLine`) holds ``buffer_bytes`` of unescaped
  frame bytes; a frame counts against it until its last byte has left. A frame that does
  not fit when it is offered is dropped, as :class:`~swarm.sim.emulator.XBeeEmulator`
  drops it.

Guaranteed: pure arithmetic on the ``now`` given (never decreasing); the same offers give
the same times and drops. Not guaranteed: anything about bytes (no escaping, no
partial frames).
"""

from __future__ import annotations

from collections import deque

from swarm.errors import UsageError

__all__ = ["BufferedLine", "Line"]


class Line:
    """A line with no buffer limit (the host's writes to its module)."""

    __slots__ = ("_free_s", "_rate")

    def __init__(self, rate_bytes_per_s: float) -> None:
        if not rate_bytes_per_s > 0:
            raise UsageError(f"a serial line needs a rate > 0, got {rate_bytes_per_s}")
        self._rate = rate_bytes_per_s
        self._free_s = 0.0

    def offer(self, now: float, cost: int) -> float:
        """When a frame of ``cost`` bytes offered at ``now`` has fully arrived."""
        done = (now if now > self._free_s else self._free_s) + cost / self._rate
        self._free_s = done
        return done


class BufferedLine:
    """A line behind a bounded output buffer (the module's replies and received frames)."""

    __slots__ = ("_buffer", "_free_s", "_queued", "_queued_bytes", "_rate")

    def __init__(self, rate_bytes_per_s: float, buffer_bytes: int) -> None:
        if not rate_bytes_per_s > 0 or buffer_bytes < 1:
            raise UsageError("a buffered serial line needs a rate > 0 and a buffer >= 1 byte")
        self._rate = rate_bytes_per_s
        self._buffer = buffer_bytes
        self._free_s = 0.0
        self._queued: deque[tuple[float, int]] = deque()
        self._queued_bytes = 0

    def offer(self, now: float, cost: int) -> float | None:
        """When the frame has fully arrived at the host, or None if the buffer drops it."""
        queued = self._queued
        while queued and queued[0][0] <= now:
            self._queued_bytes -= queued.popleft()[1]
        if self._queued_bytes + cost > self._buffer:
            return None
        done = (now if now > self._free_s else self._free_s) + cost / self._rate
        self._free_s = done
        queued.append((done, cost))
        self._queued_bytes += cost
        return done
