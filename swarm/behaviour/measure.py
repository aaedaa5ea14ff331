"""One RSSI measurement at one place: the maximum of a window from each sender, averaged.

This is the paper's reading (§II.B.2, §IV.A: "the maximum RSSI based on 30 samples
collected on its original location"; §IV.B: the descending robot averages over all
transmitting neighbours), as one step of a behaviour machine. A :class:`Measurement`
asks every sender for a window at once (the sampler keeps a ring per sender, so they fill
side by side), and for each sender:

- takes only the readings made at rest (:meth:`~swarm.rssi.readings.Window.at_rest`);
- counts a window with fewer than ``min_readings`` of them (a sender that fell silent, a
  timeout with a partial window) as a failed window and asks again, up to
  ``max_failed_windows`` times; one more failure ends the measurement as failed;
- counts a window that never came back within its timeout and ``answer_margin_s`` as
  failed too (its late answer is then stale: it carries an old tag);
- distrusts a high-spread window (the paper's §VI.A: "Destructive nodes can usually be
  identified by high standard deviation, our algorithm avoids trusting such readings"):
  a window whose standard deviation is above ``distrust_std_db`` (by default 4.4 dB, the
  90th percentile of the real windows, docs/hardware.md §6.2) is measured once more, and
  the sender's reading is the maximum of whichever of the two windows spread less (the
  newer on a tie). A second high-spread window is used: there is no third.

The reading is the mean over the senders of each sender's maximum (with one sender,
exactly its maximum).

Guaranteed: while it is neither done nor failed it has a deadline, and every call of
:meth:`Measurement.expire` at or after it either asks again (moving the deadline on) or
fails the measurement; so a measurement ends after at most
``senders * (max_failed_windows + 2)`` answers and expiries
(:attr:`WindowPolicy.windows_per_sender`).
Answers it did not ask for, or no longer waits for, change nothing.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

from swarm.behaviour.io import Measure, Report, ReportKind
from swarm.errors import UsageError
from swarm.rssi.readings import DEFAULT_WINDOW, WindowResult
from swarm.rssi.stats import HIGH_SPREAD_STD_DB

__all__ = ["Measurement", "WindowPolicy"]


@dataclass(frozen=True, slots=True)
class WindowPolicy:
    """How a :class:`Measurement` asks for windows and which it trusts."""

    count: int = DEFAULT_WINDOW
    """Readings per window (the paper's 30)."""
    timeout_s: float = 30.0
    """The sampler answers a window by this long after the request, full or not."""
    min_readings: int | None = None
    """Fewest at-rest readings a window may have to count (None: ``count``, a full window)."""
    distrust_std_db: float | None = HIGH_SPREAD_STD_DB
    """Measure again once when a window's std is above this (None: trust every window)."""
    max_failed_windows: int = 3
    """Failed windows of one sender that are asked for again; one more fails the reading."""
    answer_margin_s: float = 5.0
    """How long past ``timeout_s`` an answer may take before it counts as lost."""

    def __post_init__(self) -> None:
        if not (isinstance(self.count, int) and self.count >= 1):
            raise UsageError(f"WindowPolicy.count must be an integer >= 1, got {self.count!r}")
        if self.min_readings is not None and not 1 <= self.min_readings <= self.count:
            raise UsageError(
                f"WindowPolicy.min_readings must be within 1..{self.count}, "
                f"got {self.min_readings!r}"
            )
        for name in ("timeout_s", "answer_margin_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UsageError(f"WindowPolicy.{name} must be > 0, got {value!r}")
        if self.distrust_std_db is not None and not self.distrust_std_db >= 0:
            raise UsageError(
                f"WindowPolicy.distrust_std_db must be >= 0, got {self.distrust_std_db!r}"
            )
        if not (isinstance(self.max_failed_windows, int) and self.max_failed_windows >= 0):
            raise UsageError(
                f"WindowPolicy.max_failed_windows must be an integer >= 0, "
                f"got {self.max_failed_windows!r}"
            )

    @property
    def least_readings(self) -> int:
        return self.count if self.min_readings is None else self.min_readings

    @property
    def windows_per_sender(self) -> int:
        """The most windows one sender's reading can take (answered or expired)."""
        return self.max_failed_windows + 2


@dataclass(slots=True)
class _Sender:
    """What a measurement knows of one sender."""

    tag: Hashable | None = None
    deadline: float | None = None
    failures: int = 0
    distrusted: tuple[float, int] | None = None
    """The (std, max) of a high-spread window, while its second window is awaited."""
    max_dbm: int | None = None


Tags = Callable[[str], Hashable]


class Measurement:
    """The reading at one place; see the module docstring."""

    def __init__(
        self, senders: Sequence[int], policy: WindowPolicy, *, now: float, tags: Tags
    ) -> None:
        if not senders or len(set(senders)) != len(senders):
            raise UsageError(f"a measurement needs distinct senders, got {list(senders)}")
        self.policy = policy
        self._tags = tags
        self._senders = {sender: _Sender() for sender in senders}
        self.failure: str | None = None
        """Why the measurement failed, once it has."""
        self._first: list[Measure] = [self._ask(sender, now) for sender in senders]

    def requests(self) -> list[Measure]:
        """The first window requests (once)."""
        first, self._first = self._first, []
        return first

    @property
    def value_dbm(self) -> float | None:
        """The reading, once every sender's maximum is known."""
        maxima = [s.max_dbm for s in self._senders.values()]
        if self.failure is not None or any(m is None for m in maxima):
            return None
        return float(statistics.fmean(m for m in maxima if m is not None))

    @property
    def maxima(self) -> dict[int, int]:
        """Each sender's maximum known so far."""
        return {k: s.max_dbm for k, s in self._senders.items() if s.max_dbm is not None}

    @property
    def over(self) -> bool:
        return self.failure is not None or self.value_dbm is not None

    @property
    def deadline(self) -> float | None:
        if self.over:
            return None
        return min(s.deadline for s in self._senders.values() if s.deadline is not None)

    def owns(self, tag: Hashable) -> bool:
        """True for the tag of a window this measurement still waits for."""
        return self._waiting_for(tag) is not None

    def take(self, result: WindowResult, *, now: float) -> list[Measure | Report]:
        """One window; what to ask for next (nothing for a window it does not wait for)."""
        sender = self._waiting_for(result.tag)
        if sender is None:
            return []
        state = self._senders[sender]
        state.tag = state.deadline = None
        window = result.window.at_rest()
        if len(window.readings) < self.policy.least_readings:
            why = f"{len(window.readings)} readings at rest of {self.policy.count}"
            return [*self._failed(sender, now, why)]
        stats = window.stats()
        threshold = self.policy.distrust_std_db
        if threshold is not None and stats.std > threshold and state.distrusted is None:
            state.distrusted = (stats.std, stats.max)
            note = Report.of(ReportKind.NOTE, distrusted=sender, std_db=round(stats.std, 2))
            return [note, self._ask(sender, now)]
        state.max_dbm = stats.max
        if state.distrusted is not None and state.distrusted[0] < stats.std:
            state.max_dbm = state.distrusted[1]
        return []

    def expire(self, *, now: float) -> list[Measure]:
        """The deadline passed: windows not answered in time count as failed."""
        out: list[Measure] = []
        for sender, state in self._senders.items():
            if self.over:
                break
            if state.deadline is not None and now >= state.deadline:
                state.tag = state.deadline = None
                out += self._failed(sender, now, "no answer")
        return out

    def _waiting_for(self, tag: Hashable) -> int | None:
        if self.over or tag is None:
            return None
        return next((k for k, s in self._senders.items() if s.tag == tag), None)

    def _failed(self, sender: int, now: float, why: str) -> list[Measure]:
        state = self._senders[sender]
        state.failures += 1
        if state.failures > self.policy.max_failed_windows:
            self.failure = f"sender {sender}: {state.failures} failed windows, the last: {why}"
            return []
        return [self._ask(sender, now)]

    def _ask(self, sender: int, now: float) -> Measure:
        state = self._senders[sender]
        state.tag = self._tags("window")
        state.deadline = now + self.policy.timeout_s + self.policy.answer_margin_s
        return Measure(state.tag, sender, self.policy.count, timeout_s=self.policy.timeout_s)
