"""The radio actor's send path: queued messages, frame ids, TX frames in flight, outcomes.

Theory of operation
-------------------
A :class:`TxQueue` holds the messages :meth:`RadioActor.send
<swarm.actors.radio.RadioActor.send>` queued (at most ``send_queue_size``) and the TX
frames written whose status has not come back (at most ``max_in_flight``). The writer
asks it for the next frame (:meth:`TxQueue.next_frame`): a queued message first, else a
beacon if the radio has one due. Each frame gets a frame id, 1..255 round robin (0, "no
status", is never used), skipping ids still in use by a TX frame or an AT request, and a
timer of ``tx_status_timeout_s`` on the loop's clock. The reader passes TX status
frames to :meth:`TxQueue.on_tx_status`.

Guaranteed
----------
- Every message handed to :meth:`TxQueue.enqueue` ends in exactly one outcome,
  :class:`~swarm.actors.radio_config.Sent` (TX status 0) or
  :class:`~swarm.actors.radio_config.SendFailed` with a
  :class:`~swarm.actors.radio_config.FailReason`: ``NO_ACK``, ``CCA_FAILURE``,
  ``PURGED``, ``UNKNOWN_STATUS``, ``STATUS_TIMEOUT``, ``QUEUE_FULL``, ``LINK_DOWN``,
  ``LINK_LOST``, ``STOPPED`` or ``ENCODE_ERROR``. The outcome is counted per
  destination in the radio's stats; unless the message is a beacon it also resolves
  the sender's future and goes to every subscribed mailbox (a full ``REJECT`` mailbox
  misses it; a closed one is unsubscribed).

Not guaranteed
--------------
- ``Sent`` means the module reported success: a MAC ACK for a unicast, only "it went
  on the air" for a broadcast. ``STATUS_TIMEOUT``, ``LINK_LOST`` and ``STOPPED`` mean
  "unknown": the frame may have been transmitted.
- A TX status that comes back after its timeout is counted as unmatched; if its frame
  id was reused meanwhile (255 frames later) it is credited to the newer frame.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from swarm.actors.base import Mailbox, MailboxClosed, MailboxFull
from swarm.actors.radio_config import (
    FailReason,
    Outcome,
    RadioConfig,
    RadioStats,
    SendFailed,
    Sent,
)
from swarm.errors import LocalProtocolError
from swarm.protocol.codec import SwarmKey, encode
from swarm.protocol.message import Message
from swarm.protocol.xbee import TxRequest16, TxStatus, TxStatusCode, encode_frame

__all__ = ["Pending", "TxQueue"]

_STATUS_REASONS: dict[int, FailReason] = {
    TxStatusCode.NO_ACK: FailReason.NO_ACK,
    TxStatusCode.CCA_FAILURE: FailReason.CCA_FAILURE,
    TxStatusCode.PURGED: FailReason.PURGED,
}


@dataclass(slots=True)
class Pending:
    message: Message
    future: asyncio.Future[Outcome] | None = None
    beacon: bool = False


@dataclass(slots=True)
class _InFlight:
    pending: Pending
    dest: int
    timer: asyncio.TimerHandle


class TxQueue:
    """Messages to write, TX frames awaiting their status, and their outcomes."""

    def __init__(
        self,
        config: RadioConfig,
        stats: RadioStats,
        wake: asyncio.Event,
        escaped: bool,
        id_in_use: Callable[[int], bool],
    ) -> None:
        self._config = config
        self._stats = stats
        self._wake = wake  # the writer's
        self._escaped = escaped
        self._id_in_use = id_in_use  # by an AT request
        self._subscribers: list[Mailbox[Outcome]] = []
        self._commands: deque[Pending] = deque()
        self._in_flight: dict[int, _InFlight] = {}
        self._next_id = 1

    def subscribe(self, box: Mailbox[Outcome]) -> None:
        """Publish every outcome but a beacon's to ``box`` until it is closed."""
        self._subscribers.append(box)

    def enqueue(self, pending: Pending, connected: bool, stopping: bool) -> None:
        """Queue ``pending``, or end it at once if not ``connected`` or the queue is full."""
        if not connected:
            reason = FailReason.STOPPED if stopping else FailReason.LINK_DOWN
            self.finish(pending, pending.message.dst, SendFailed(pending.message, reason, _now()))
        elif len(self._commands) >= self._config.send_queue_size:
            self.finish(
                pending,
                pending.message.dst,
                SendFailed(pending.message, FailReason.QUEUE_FULL, _now()),
            )
        else:
            self._commands.append(pending)
            self._wake.set()

    def next_frame(
        self, key: SwarmKey | None, beacon: Callable[[], Message | None]
    ) -> bytes | None:
        """The next TX frame, already in flight: a queued message, else ``beacon()``.

        None if there is neither, or ``max_in_flight`` frames await their status.
        """
        while len(self._in_flight) < self._config.max_in_flight:
            if self._commands:
                pending = self._commands.popleft()
            else:
                message = beacon()
                if message is None:
                    return None
                pending = Pending(message, beacon=True)
            frame = self._frame_for(pending, key)
            if frame is not None:
                return frame
        return None

    def allocate_id(self) -> int:
        """The next free frame id (1..255, round robin)."""
        for _ in range(255):
            frame_id = self._next_id
            self._next_id = frame_id % 255 + 1
            if frame_id not in self._in_flight and not self._id_in_use(frame_id):
                return frame_id
        raise LocalProtocolError("all 255 XBee frame ids are in use")  # max_in_flight <= 128

    def on_tx_status(self, frame: TxStatus) -> None:
        entry = self._in_flight.pop(frame.frame_id, None)
        if entry is None:
            self._stats.unmatched_status += 1
            return
        entry.timer.cancel()
        message = entry.pending.message
        now = asyncio.get_running_loop().time()
        outcome: Outcome
        if frame.status == TxStatusCode.SUCCESS:
            outcome = Sent(message, frame.frame_id, now)
        else:
            reason = _STATUS_REASONS.get(frame.status, FailReason.UNKNOWN_STATUS)
            outcome = SendFailed(message, reason, now, f"TX status {frame.status}")
        self.finish(entry.pending, entry.dest, outcome)
        self._wake.set()

    def fail_in_flight(self, reason: FailReason) -> None:
        for frame_id in list(self._in_flight):
            entry = self._in_flight.pop(frame_id)
            entry.timer.cancel()
            failed = SendFailed(entry.pending.message, reason, _now())
            self.finish(entry.pending, entry.dest, failed)

    def fail_queued(self, reason: FailReason) -> None:
        while self._commands:
            pending = self._commands.popleft()
            self.finish(pending, pending.message.dst, SendFailed(pending.message, reason, _now()))

    def finish(self, pending: Pending, dest: int, outcome: Outcome) -> None:
        self._stats.link(dest).record(outcome)
        if pending.beacon:
            return
        if pending.future is not None and not pending.future.done():
            pending.future.set_result(outcome)
        for box in list(self._subscribers):
            try:
                box.put_nowait(outcome)
            except MailboxFull:
                pass  # a REJECT subscriber loses the new outcome (its choice)
            except MailboxClosed:
                self._subscribers.remove(box)

    def _frame_for(self, pending: Pending, key: SwarmKey | None) -> bytes | None:
        message = pending.message
        dest = self._config.mac_for(message.dst)
        try:
            data = encode(message, key)
            frame_id = self.allocate_id()
            frame = encode_frame(TxRequest16(frame_id, dest, 0, data), self._escaped)
        except LocalProtocolError as exc:
            failed = SendFailed(message, FailReason.ENCODE_ERROR, _now(), str(exc))
            self.finish(pending, message.dst, failed)
            return None
        loop = asyncio.get_running_loop()
        timer = loop.call_later(self._config.tx_status_timeout_s, self._status_timeout, frame_id)
        self._in_flight[frame_id] = _InFlight(pending, message.dst, timer)
        self._stats.link(message.dst).written += 1
        if pending.beacon:
            self._stats.beacons_sent += 1
        return frame

    def _status_timeout(self, frame_id: int) -> None:
        entry = self._in_flight.pop(frame_id, None)
        if entry is not None:
            failed = SendFailed(entry.pending.message, FailReason.STATUS_TIMEOUT, _now())
            self.finish(entry.pending, entry.dest, failed)
            self._wake.set()


def _now() -> float:
    return asyncio.get_running_loop().time()
