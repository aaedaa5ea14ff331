"""An XBee host's send path: the send queue, frame ids, TX frames in flight, their outcomes.

Theory of operation
-------------------
A :class:`TxBook` holds the :class:`SendRequest` s its host queued (at most
``send_queue_size``) and the TX frames written whose status has not come back (at
most ``max_in_flight``). The host asks it for the next frame
(:meth:`TxBook.next_frame`): a queued message first, else a beacon if the host has one
due. Each frame gets a frame id, 1..255 round robin (0, "no status", is never used),
skipping ids still in use by a TX frame or an AT request, and a deadline
``now + tx_status_timeout_s``. The host passes TX status frames to
:meth:`TxBook.on_tx_status` and, at :attr:`TxBook.first_deadline`, calls
:meth:`TxBook.expire`.

A :class:`BeaconSchedule` says when a beacon is due: between ``start`` and a stop,
one every ``beacon_period_s · (1 ± beacon_jitter)`` (the jitter drawn uniformly by the
caller's ``draw``), each tick a deadline. A tick while the last beacon is still
unwritten is skipped (counted), so a beacon is never queued twice; a stop takes effect
at the next tick, so a start before it keeps the phase; a schedule that fell more than
a period behind (a stall) restarts from now instead of bursting to catch up. Each
beacon taken gets the next counter value (1, 2, ... wrapping after ``MAX_SEQ`` to 0).

Frames are put in flight in the order they are written, with one timeout, so their
deadlines are in that order too (given a ``now`` that never decreases): the earliest
is the first in flight, kept in :attr:`TxBook.first_deadline`.

Guaranteed
----------
- Every request handed to :meth:`TxBook.enqueue` ends in exactly one outcome,
  :class:`~swarm.protocol.xbee_host_values.Sent` (TX status 0) or
  :class:`~swarm.protocol.xbee_host_values.SendFailed` with a
  :class:`~swarm.protocol.xbee_host_values.FailReason`: ``NO_ACK``, ``CCA_FAILURE``,
  ``PURGED``, ``UNKNOWN_STATUS``, ``STATUS_TIMEOUT``, ``QUEUE_FULL``, ``LINK_DOWN``,
  ``LINK_LOST``, ``STOPPED`` or ``ENCODE_ERROR``. It is counted per destination in
  the stats; unless the request is a beacon it is also reported as a
  :class:`SendEnded` event with the request's ticket.

Not guaranteed
--------------
- ``Sent`` means the module reported success: a MAC ACK for a unicast, only "it went
  on the air" for a broadcast. ``STATUS_TIMEOUT``, ``LINK_LOST`` and ``STOPPED`` mean
  "unknown": the frame may have been transmitted.
- A TX status that comes back after its timeout is counted as unmatched; if its frame
  id was reused meanwhile (255 frames later) it is credited to the newer frame.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from swarm.errors import LocalProtocolError
from swarm.protocol.codec import SwarmKey, encode
from swarm.protocol.message import MAX_SEQ, Message
from swarm.protocol.xbee_frames import TxRequest16, TxStatus, TxStatusCode, encode_frame
from swarm.protocol.xbee_host_values import (
    FailReason,
    HostSettings,
    Outcome,
    RadioStats,
    SendFailed,
    Sent,
)

__all__ = ["BeaconSchedule", "SendEnded", "SendRequest", "TxBook", "status_outcome"]

_STATUS_REASONS: dict[int, FailReason] = {
    TxStatusCode.NO_ACK: FailReason.NO_ACK,
    TxStatusCode.CCA_FAILURE: FailReason.CCA_FAILURE,
    TxStatusCode.PURGED: FailReason.PURGED,
}


def status_outcome(message: Message, frame_id: int, status: int, now: float) -> Outcome:
    """What a module's TX status ``status`` for ``message``'s frame means."""
    if status == TxStatusCode.SUCCESS:
        return Sent(message, frame_id, now)
    reason = _STATUS_REASONS.get(status, FailReason.UNKNOWN_STATUS)
    return SendFailed(message, reason, now, f"TX status {status}")


@dataclass(frozen=True, slots=True)
class SendRequest:
    """One message to send, from its queueing to its outcome; ``ticket`` names it in events."""

    message: Message
    ticket: int
    beacon: bool = False


@dataclass(frozen=True, slots=True)
class SendEnded:
    """The outcome of the request with ``ticket`` (never reported for a beacon)."""

    ticket: int
    outcome: Outcome


@dataclass(slots=True)
class _InFlight:
    request: SendRequest
    deadline: float


class TxBook:
    """Messages to write, TX frames awaiting their status, and their outcomes."""

    def __init__(
        self,
        settings: HostSettings,
        stats: RadioStats,
        emit: Callable[[SendEnded], None],
        escaped: bool,
        id_in_use: Callable[[int], bool],
    ) -> None:
        self._settings = settings
        self._stats = stats
        self._emit = emit  # into the host's events
        self._escaped = escaped
        self._id_in_use = id_in_use  # by an AT request
        self._max_in_flight = settings.max_in_flight
        self._next_id = 1
        self.queue: deque[SendRequest] = deque()
        """Requests not written yet (read it; only the book changes it)."""
        self.in_flight: dict[int, _InFlight] = {}
        """Frames written, by frame id, oldest first (read it; only the book changes it)."""
        self.first_deadline: float | None = None
        """The status deadline of the oldest frame in flight, or None."""

    def enqueue(self, request: SendRequest, refused: FailReason | None, now: float) -> None:
        """Queue ``request``, or end it at once: ``refused``, or the queue is full."""
        if refused is None and len(self.queue) >= self._settings.send_queue_size:
            refused = FailReason.QUEUE_FULL
        if refused is None:
            self.queue.append(request)
        else:
            self._finish(request, SendFailed(request.message, refused, now))

    def next_frame(
        self, now: float, key: SwarmKey | None, beacon: Callable[[], Message | None]
    ) -> bytes | None:
        """The next TX frame, already in flight: a queued message, else ``beacon()``.

        None if there is neither, or ``max_in_flight`` frames await their status.
        """
        while len(self.in_flight) < self._max_in_flight:
            if self.queue:
                request = self.queue.popleft()
            else:
                message = beacon()
                if message is None:
                    return None
                request = SendRequest(message, 0, beacon=True)
            frame = self._frame_for(request, key, now)
            if frame is not None:
                return frame
        return None

    def allocate_id(self) -> int:
        """The next free frame id (1..255, round robin)."""
        for _ in range(255):
            frame_id = self._next_id
            self._next_id = frame_id % 255 + 1
            if frame_id not in self.in_flight and not self._id_in_use(frame_id):
                return frame_id
        raise LocalProtocolError("all 255 XBee frame ids are in use")  # max_in_flight <= 128

    def in_use(self, frame_id: int) -> bool:
        return frame_id in self.in_flight

    def on_tx_status(self, frame: TxStatus, now: float) -> None:
        entry = self.in_flight.pop(frame.frame_id, None)
        if entry is None:
            self._stats.unmatched_status += 1
            return
        outcome = status_outcome(entry.request.message, frame.frame_id, frame.status, now)
        self._refresh()
        self._finish(entry.request, outcome)

    def expire(self, now: float) -> None:
        """End every frame in flight whose deadline has passed with ``STATUS_TIMEOUT``."""
        in_flight = self.in_flight
        while in_flight:
            frame_id, entry = next(iter(in_flight.items()))
            if entry.deadline > now:
                break
            del in_flight[frame_id]
            self._finish(entry.request, SendFailed(entry.request.message, _TIMEOUT, now))
        self._refresh()

    def fail_all(self, in_flight: FailReason, queued: FailReason, now: float) -> None:
        """End every frame in flight with ``in_flight``, then every queued one with ``queued``."""
        entries = list(self.in_flight.values())  # oldest first
        self.in_flight.clear()
        self.first_deadline = None
        for entry in entries:
            self._finish(entry.request, SendFailed(entry.request.message, in_flight, now))
        while self.queue:
            request = self.queue.popleft()
            self._finish(request, SendFailed(request.message, queued, now))

    def _refresh(self) -> None:
        self.first_deadline = None
        for entry in self.in_flight.values():
            self.first_deadline = entry.deadline
            break

    def _finish(self, request: SendRequest, outcome: Outcome) -> None:
        self._stats.link(request.message.dst).record(outcome)
        if not request.beacon:
            self._emit(SendEnded(request.ticket, outcome))

    def _frame_for(self, request: SendRequest, key: SwarmKey | None, now: float) -> bytes | None:
        message = request.message
        dest = self._settings.mac_for(message.dst)
        try:
            data = encode(message, key)
            frame_id = self.allocate_id()
            frame = encode_frame(TxRequest16(frame_id, dest, 0, data), self._escaped)
        except LocalProtocolError as exc:
            self._finish(request, SendFailed(message, FailReason.ENCODE_ERROR, now, str(exc)))
            return None
        deadline = now + self._settings.tx_status_timeout_s
        self.in_flight[frame_id] = _InFlight(request, deadline)
        if self.first_deadline is None:
            self.first_deadline = deadline
        self._stats.link(message.dst).written += 1
        if request.beacon:
            self._stats.beacons_sent += 1
        return frame


_TIMEOUT = FailReason.STATUS_TIMEOUT


class BeaconSchedule:
    """When beacons are due, and their counter; see the module docstring."""

    def __init__(self, settings: HostSettings, stats: RadioStats, draw: Callable[[], float]):
        self._default_period = settings.beacon_period_s
        self._period = settings.beacon_period_s
        self._jitter = settings.beacon_jitter
        self._stats = stats
        self._draw = draw
        self._next_t = 0.0
        self._seq = 0
        self.wanted = False
        """True between ``start_beacons`` and ``stop_beacons``."""
        self.due = False
        """A beacon waits to be written."""
        self.deadline: float | None = None
        """The next tick; None while no schedule runs."""

    def set_period(self, period_s: float | None) -> None:
        """Beacon every ``period_s`` from the next tick on (None: the configured period)."""
        self._period = self._default_period if period_s is None else period_s

    def begin(self, now: float) -> None:
        """Start a schedule at ``now`` (its first beacon is due at once)."""
        self._next_t = now
        self.tick(now)

    def tick(self, now: float) -> None:
        if not self.wanted:
            self.deadline = None  # a stop takes effect at the tick
            return
        if self.due:
            self._stats.beacons_skipped += 1
        else:
            self.due = True
        period = self._period
        next_t = self._next_t + period * (1.0 + self._jitter * (2.0 * self._draw() - 1.0))
        delay = next_t - now
        if delay < -period:  # fell far behind (a stall): do not burst to catch up
            next_t, delay = now, 0.0
        self._next_t = next_t
        self.deadline = now + max(0.0, delay)

    def take(self) -> int | None:
        """The counter of the beacon to write now, if one is due."""
        if not self.due:
            return None
        self.due = False
        self._seq = self._seq + 1 if self._seq < MAX_SEQ else 0
        return self._seq

    def end(self) -> None:
        """The connection ended: no beacon is due and no schedule runs (``wanted`` stays)."""
        self.due = False
        self.deadline = None
