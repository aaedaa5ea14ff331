"""The per-bot, sans-I/O protocol endpoint.

An :class:`Endpoint` owns one bot's initiator and responder machines
(:mod:`swarm.protocol.cycle`), its queue of submitted commands and its per-peer
memory. The caller feeds it inputs (``submit``, ``receive_message``,
``handle_timer``), each with the current time ``now`` in any monotonic clock, and
pulls outputs (``messages_to_send``, ``next_event``, ``next_deadline``). It never
reads a clock, sleeps or does I/O.

Guarantees (proved by ``tests/protocol/test_stateful.py`` and ``models/cycle.pml``):

1. **Atomicity.** A bot is in at most one cycle at a time, in either role. A
   command arriving while the bot is busy is not delivered; its initiator's
   retransmission brings it in later.
2. **Ordering.** Commands from one initiator to one responder are delivered in the
   order they were submitted.
3. **At most once.** Each submitted command is delivered at most once to each
   incarnation of its responder, across duplicates, reordering, delays and
   initiator restarts. ``Completed`` implies it was delivered.
4. **Intended recipient only.** ACK and STOP_ACK change state only at their
   addressee, and only for the matching (peer, epoch, seq).
5. **No deadlock.** Crossing (A→B while B→A) and circular (A→B→C→A) commands all
   complete: a lower address has priority, and an initiator that receives a
   command from a higher-priority peer yields (its command goes back to the head
   of its queue, keeping its attempt count).
6. **Liveness.** Under fair loss every command ends in ``Completed``, or in
   ``Failed`` after ``max_attempts`` transmissions. Once the link heals, a new
   command completes.

Not guaranteed:

- After ``Failed`` the initiator cannot know whether the command was delivered
  (all ACKs may have been lost). Commands are state-setting, so resending is safe.
- A responder that restarts forgets what it delivered: a command still in its
  cycle is delivered once more to the new incarnation. Order holds per incarnation.
- Fairness between initiators beyond the priority rule.
- Epochs must increase across restarts of a bot; the endpoint cannot check that.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

from swarm.errors import LocalProtocolError
from swarm.protocol.config import CycleConfig
from swarm.protocol.cycle import (
    Command,
    InitiatorCycle,
    InitiatorState,
    Pending,
    ResponderCycle,
    ResponderState,
)
from swarm.protocol.events import Event
from swarm.protocol.message import BROADCAST, MAX_ADDRESS, MAX_EPOCH, MAX_SEQ, Kind, Message

__all__ = ["Classification", "Endpoint", "EndpointStats"]


class Classification(enum.Enum):
    """How an incoming command relates to what its responder already delivered."""

    NEW = "new"
    DUPLICATE = "duplicate"
    STALE = "stale"


@dataclass
class EndpointStats:
    """Counters for diagnostics and the soak tool; they never affect behaviour."""

    submitted: int = 0
    delivered: int = 0
    completed: int = 0
    failed: int = 0
    duplicates_suppressed: int = 0
    stale_ignored: int = 0
    busy_ignored: int = 0
    yields: int = 0
    stale_acks: int = 0
    not_for_us: int = 0


class Endpoint:
    """One bot's end of the command protocol. See the module docstring."""

    def __init__(self, address: int, epoch: int, config: CycleConfig | None = None) -> None:
        if not (isinstance(address, int) and 0 <= address <= MAX_ADDRESS):
            raise LocalProtocolError(f"address must be 0..{MAX_ADDRESS:#x}, got {address!r}")
        if not (isinstance(epoch, int) and 0 <= epoch <= MAX_EPOCH):
            raise LocalProtocolError(f"epoch must be 0..{MAX_EPOCH}, got {epoch!r}")
        self.address = address
        self.epoch = epoch
        self.config = config if config is not None else CycleConfig()
        self.stats = EndpointStats()
        self._out: list[Message] = []
        self._events: deque[Event] = deque()
        self._queue: deque[Pending] = deque()
        self._next_seq = 1
        self._delivered: dict[int, tuple[int, int]] = {}
        self._completed: dict[int, int] = {}
        self.initiator = InitiatorCycle(address, epoch, self.config, self._out, self._events)
        self.responder = ResponderCycle(address, self.config, self._out, self._events)

    # ----------------------------------------------------------------- inputs

    def submit(self, dst: int, kind: Kind, payload: bytes = b"", *, now: float) -> int:
        """Queue a command for ``dst``; return its seq. Commands start in submission order."""
        self._check_submission(dst, kind, payload)
        seq = self._allocate_seq()
        self._queue.append(Pending(Command(dst, kind, seq, payload)))
        self.stats.submitted += 1
        self._maybe_start(now)
        return seq

    def receive_message(self, msg: Message, now: float) -> None:
        """Process one incoming message. Messages for other bots are ignored."""
        if msg.dst != self.address or msg.src == self.address:
            self.stats.not_for_us += 1
            return
        if msg.kind is Kind.ACK:
            self._on_ack(msg, now)
        elif msg.kind is Kind.STOP_ACK:
            self._on_stop_ack(msg)
        elif msg.kind.is_command:
            self._on_command(msg, now)
        self._maybe_start(now)

    def handle_timer(self, now: float) -> None:
        """Fire every timer that is due at ``now``. Calling it early is harmless."""
        deadline = self.initiator.deadline
        if deadline is not None and now >= deadline:
            self.initiator.retry_timeout(now)
            if self.initiator.current is None:
                self.stats.failed += 1
        deadline = self.responder.deadline
        if deadline is not None and now >= deadline:
            self.responder.ack_timeout(now)
        self._maybe_start(now)

    # ---------------------------------------------------------------- outputs

    def messages_to_send(self, now: float) -> list[Message]:
        """Every message produced since the last call, in order."""
        out = list(self._out)
        self._out.clear()
        return out

    def next_event(self) -> Event | None:
        """The oldest undrained event, or None."""
        return self._events.popleft() if self._events else None

    def next_deadline(self) -> float | None:
        """When ``handle_timer`` must next be called, or None if no timer is armed."""
        deadlines = [d for d in (self.initiator.deadline, self.responder.deadline) if d is not None]
        return min(deadlines) if deadlines else None

    @property
    def busy(self) -> bool:
        """True while this bot is in a cycle, in either role."""
        return (
            self.initiator.state is not InitiatorState.IDLE
            or self.responder.state is not ResponderState.IDLE
        )

    @property
    def serving(self) -> tuple[int, int, int] | None:
        """(peer, epoch, seq) of the command this bot is acknowledging, if any."""
        cycle = self.responder.cycle
        return None if cycle is None else (cycle.peer, cycle.epoch, cycle.seq)

    @property
    def queued(self) -> int:
        """Submitted commands that have not started yet."""
        return len(self._queue)

    # --------------------------------------------- rules (overridable in tests)

    def _allocate_seq(self) -> int:
        if self._next_seq > MAX_SEQ:
            raise LocalProtocolError("sequence numbers exhausted for this epoch; restart the bot")
        seq = self._next_seq
        self._next_seq += 1
        return seq

    def _classify(self, msg: Message) -> Classification:
        known = self._delivered.get(msg.src)
        if known is None:
            return Classification.NEW
        epoch, seq = known
        if (msg.epoch, msg.seq) > (epoch, seq):
            return Classification.NEW
        if (msg.epoch, msg.seq) == (epoch, seq):
            return Classification.DUPLICATE
        return Classification.STALE

    def _has_priority(self, peer: int) -> bool:
        """The deadlock rule: a lower address has priority."""
        return peer < self.address

    def _ack_matches(self, msg: Message) -> bool:
        return self.initiator.matches_ack(msg)

    # --------------------------------------------------------------- handlers

    def _on_command(self, msg: Message, now: float) -> None:
        responder = self.responder
        if responder.state is ResponderState.ACKING:
            if responder.matches(msg):
                self.stats.duplicates_suppressed += 1
                responder.command_same(now)
            else:
                self.stats.busy_ignored += 1
                responder.command_busy()
            return
        verdict = self._classify(msg)
        if verdict is Classification.STALE:
            self.stats.stale_ignored += 1
            responder.command_stale()
            return
        if self.initiator.state is InitiatorState.SENDING:
            if not self._has_priority(msg.src):
                self.stats.busy_ignored += 1
                responder.command_busy()
                return
            self.stats.yields += 1
            self._queue.appendleft(self.initiator.yield_to())
        if verdict is Classification.NEW:
            self._delivered[msg.src] = (msg.epoch, msg.seq)
            self.stats.delivered += 1
            responder.command_new(msg, now)
        else:
            self.stats.duplicates_suppressed += 1
            responder.command_duplicate(msg, now)

    def _on_ack(self, msg: Message, now: float) -> None:
        initiator = self.initiator
        if initiator.state is InitiatorState.SENDING and self._ack_matches(msg):
            assert initiator.current is not None
            self._completed[msg.src] = initiator.current.command.seq
            self.stats.completed += 1
            initiator.ack(now)
            return
        self.stats.stale_acks += 1
        late = msg.epoch == self.epoch and self._completed.get(msg.src) == msg.seq
        initiator.stale_ack(msg, resend_stop=late)

    def _on_stop_ack(self, msg: Message) -> None:
        responder = self.responder
        if responder.state is ResponderState.ACKING and responder.matches(msg):
            responder.stop_ack()
        else:
            responder.stale_stop_ack()

    def _maybe_start(self, now: float) -> None:
        while self._queue and not self.busy:
            self.initiator.start(self._queue.popleft(), now)
            if self.initiator.current is None:
                self.stats.failed += 1

    def _check_submission(self, dst: int, kind: Kind, payload: bytes) -> None:
        if not isinstance(kind, Kind) or not kind.is_command:
            raise LocalProtocolError(f"only command kinds can be submitted, not {kind!r}")
        if not isinstance(dst, int) or dst == BROADCAST or not 0 <= dst <= MAX_ADDRESS:
            raise LocalProtocolError(f"a command needs one destination 0..{MAX_ADDRESS:#x}")
        if dst == self.address:
            raise LocalProtocolError(f"bot {dst} cannot send a command to itself")
        if not isinstance(payload, bytes):
            raise LocalProtocolError(f"payload must be bytes, got {type(payload).__name__}")
        if len(payload) > self.config.max_payload_bytes:
            raise LocalProtocolError(
                f"payload of {len(payload)} bytes is over the limit of "
                f"{self.config.max_payload_bytes} (one XBee frame)"
            )
