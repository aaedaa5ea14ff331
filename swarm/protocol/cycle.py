"""The two command-cycle machines: initiator and responder.

Theory of operation (the full specification is ``docs/protocol.md``)::

    initiator                        responder
      IDLE --start--> SENDING          IDLE --command_new--> ACKING   (deliver once)
      SENDING --retry_timeout--> SENDING (resend) / IDLE (Failed)
      SENDING --ack--> IDLE  (Completed, send STOP_ACK)
      SENDING --yield_to--> IDLE  (a higher-priority peer's command arrived)
                                       ACKING --ack_timeout--> ACKING (re-ACK) / IDLE
                                       ACKING --stop_ack--> IDLE

Each machine is a ``transitions.Machine`` whose states are an ``Enum`` and whose
transitions are the data tables :data:`INITIATOR_TRANSITIONS` and
:data:`RESPONDER_TRANSITIONS`. ``auto_transitions`` is off: the tables are the
only moves. A trigger that has no move from the current state raises
:class:`~swarm.errors.LocalProtocolError`; the endpoint never does that, so such
an error is a bug in the caller. Stale, duplicate and misaddressed inputs are
table entries (internal transitions), not errors.

The machines are sans-I/O. Their effects append :class:`Message` objects to an
outbox list and events to an event queue owned by the endpoint; callbacks never
block, await or touch a clock. Deadlines are absolute times in the caller's clock.

What a machine does *not* decide: whether a command is new, duplicate or stale,
and whether to yield. Those need the endpoint's per-peer memory and the other
machine's state; see :mod:`swarm.protocol.endpoint`.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from transitions import Machine, MachineError

from swarm.errors import LocalProtocolError
from swarm.protocol.config import CycleConfig
from swarm.protocol.events import Completed, Delivered, Event, Failed
from swarm.protocol.message import Kind, Message

__all__ = [
    "INITIATOR_TRANSITIONS",
    "RESPONDER_TRANSITIONS",
    "Command",
    "InitiatorCycle",
    "InitiatorState",
    "Pending",
    "ResponderCycle",
    "ResponderState",
]


class InitiatorState(enum.Enum):
    IDLE = "idle"
    SENDING = "sending"


class ResponderState(enum.Enum):
    IDLE = "idle"
    ACKING = "acking"


_I = InitiatorState
_R = ResponderState

INITIATOR_TRANSITIONS: list[dict[str, Any]] = [
    {
        "trigger": "start",
        "source": _I.IDLE,
        "dest": _I.SENDING,
        "conditions": "budget_left",
        "after": "_send_first",
    },
    {
        "trigger": "start",
        "source": _I.IDLE,
        "dest": None,
        "unless": "budget_left",
        "after": "_fail_unsent",
    },
    {
        "trigger": "retry_timeout",
        "source": _I.SENDING,
        "dest": _I.SENDING,
        "conditions": "attempts_left",
        "after": "_resend",
    },
    {
        "trigger": "retry_timeout",
        "source": _I.SENDING,
        "dest": _I.IDLE,
        "unless": "attempts_left",
        "after": "_fail",
    },
    {"trigger": "ack", "source": _I.SENDING, "dest": _I.IDLE, "after": "_complete"},
    {"trigger": "stale_ack", "source": [_I.IDLE, _I.SENDING], "dest": None, "after": "_stale_ack"},
    {"trigger": "yield_to", "source": _I.SENDING, "dest": _I.IDLE, "after": "_yield"},
]
"""The initiator's table: ``dest: None`` marks an internal transition (no state change)."""

RESPONDER_TRANSITIONS: list[dict[str, Any]] = [
    {"trigger": "command_new", "source": _R.IDLE, "dest": _R.ACKING, "after": "_deliver"},
    {"trigger": "command_duplicate", "source": _R.IDLE, "dest": _R.ACKING, "after": "_reack"},
    {"trigger": "command_stale", "source": _R.IDLE, "dest": None},
    {"trigger": "command_busy", "source": [_R.IDLE, _R.ACKING], "dest": None},
    {"trigger": "command_same", "source": _R.ACKING, "dest": None, "after": "_send_ack"},
    {
        "trigger": "ack_timeout",
        "source": _R.ACKING,
        "dest": _R.ACKING,
        "conditions": "acks_left",
        "after": "_send_ack",
    },
    {
        "trigger": "ack_timeout",
        "source": _R.ACKING,
        "dest": _R.IDLE,
        "unless": "acks_left",
        "after": "_give_up",
    },
    {"trigger": "stop_ack", "source": _R.ACKING, "dest": _R.IDLE, "after": "_finish"},
    {"trigger": "stale_stop_ack", "source": [_R.IDLE, _R.ACKING], "dest": None},
]
"""The responder's table."""


@dataclass(frozen=True, slots=True)
class Command:
    """A submitted command, as its initiator keeps it."""

    dst: int
    kind: Kind
    seq: int
    payload: bytes


@dataclass(frozen=True, slots=True)
class Pending:
    """A queued command and the transmissions it has already used."""

    command: Command
    attempts: int = 0


_S = TypeVar("_S", InitiatorState, ResponderState)


class _Model:
    """The object ``transitions`` drives: it holds only the state and bound triggers."""

    state: Any


class _TableMachine(Generic[_S]):
    """Shared plumbing: a ``transitions.Machine`` built from a data table.

    The table names its conditions and effects as strings; they are bound to this
    facade's methods here, so the table stays plain data (for diagrams and the
    model-matches-code test) and ``transitions`` never adds methods to the facade.
    """

    def __init__(self, states: type[_S], table: list[dict[str, Any]]) -> None:
        self._model = _Model()
        self._machine = Machine(
            model=self._model,
            states=states,
            transitions=[self._bind(row) for row in table],
            initial=next(iter(states)),
            auto_transitions=False,
            send_event=True,
        )

    def _bind(self, row: dict[str, Any]) -> dict[str, Any]:
        bound = dict(row)
        for key in ("after", "conditions", "unless"):
            if isinstance(bound.get(key), str):
                bound[key] = getattr(self, bound[key])
        return bound

    @property
    def state(self) -> _S:
        state: _S = self._model.state
        return state

    def _fire(self, trigger: str, **kwargs: Any) -> None:
        try:
            moved = self._machine.events[trigger].trigger(self._model, **kwargs)
        except MachineError as exc:
            raise LocalProtocolError(
                f"{type(self).__name__}: no '{trigger}' move from {self.state.name}"
            ) from exc
        except KeyError as exc:
            raise LocalProtocolError(f"{type(self).__name__}: unknown trigger {trigger!r}") from exc
        if not moved:
            raise LocalProtocolError(
                f"{type(self).__name__}: '{trigger}' has no enabled move from {self.state.name}"
            )

    def triggers(self) -> list[str]:
        """Triggers that have a move from the current state."""
        return sorted(self._machine.get_triggers(self.state))


class InitiatorCycle(_TableMachine[InitiatorState]):
    """The initiator side of one bot: at most one command in flight."""

    def __init__(
        self,
        address: int,
        epoch: int,
        config: CycleConfig,
        outbox: list[Message],
        events: deque[Event],
    ) -> None:
        super().__init__(InitiatorState, INITIATOR_TRANSITIONS)
        self.address = address
        self.epoch = epoch
        self._config = config
        self._out = outbox
        self._events = events
        self.current: Pending | None = None
        self.deadline: float | None = None
        self.retransmissions = 0

    # Inputs: the endpoint calls these.

    def start(self, pending: Pending, now: float) -> None:
        self._fire("start", pending=pending, now=now)

    def retry_timeout(self, now: float) -> None:
        self._fire("retry_timeout", now=now)

    def ack(self, now: float) -> None:
        self._fire("ack", now=now)

    def stale_ack(self, msg: Message, resend_stop: bool) -> None:
        self._fire("stale_ack", msg=msg, resend_stop=resend_stop)

    def yield_to(self) -> Pending:
        """Abandon the command in flight for now; return it to be queued again."""
        pending = self.current
        self._fire("yield_to")
        assert pending is not None
        return pending

    def matches_ack(self, msg: Message) -> bool:
        """True for the ACK of the command in flight: (peer, our epoch, its seq)."""
        current = self.current
        return (
            current is not None
            and msg.src == current.command.dst
            and msg.epoch == self.epoch
            and msg.seq == current.command.seq
        )

    # Effects and conditions named in the table.

    def _send(self, now: float) -> None:
        assert self.current is not None
        cmd = self.current.command
        self._out.append(Message(cmd.kind, self.address, cmd.dst, cmd.seq, self.epoch, cmd.payload))
        self.current = Pending(cmd, self.current.attempts + 1)
        stretch = self._config.spread(self.address)
        self.deadline = now + self._config.retry_interval_s * stretch

    def _send_first(self, event: Any) -> None:
        self.current = event.kwargs["pending"]
        if self.current is not None and self.current.attempts > 0:
            self.retransmissions += 1
        self._send(event.kwargs["now"])

    def budget_left(self, event: Any) -> bool:
        pending: Pending = event.kwargs["pending"]
        return pending.attempts < self._config.max_attempts

    def _fail_unsent(self, event: Any) -> None:
        self.current = event.kwargs["pending"]
        self._fail(event)

    def attempts_left(self, event: Any) -> bool:
        return self.current is not None and self.current.attempts < self._config.max_attempts

    def _resend(self, event: Any) -> None:
        self.retransmissions += 1
        self._send(event.kwargs["now"])

    def _fail(self, event: Any) -> None:
        assert self.current is not None
        cmd = self.current.command
        reason = f"no ACK from {cmd.dst} after {self.current.attempts} attempts"
        self._events.append(Failed(cmd.dst, cmd.kind, cmd.seq, reason))
        self._clear()

    def _complete(self, event: Any) -> None:
        assert self.current is not None
        cmd = self.current.command
        self._send_stop_ack(cmd.dst, cmd.seq)
        self._events.append(Completed(cmd.dst, cmd.kind, cmd.seq))
        self._clear()

    def _stale_ack(self, event: Any) -> None:
        if event.kwargs["resend_stop"]:
            msg: Message = event.kwargs["msg"]
            self._send_stop_ack(msg.src, msg.seq)

    def _yield(self, event: Any) -> None:
        self._clear()

    def _send_stop_ack(self, dst: int, seq: int) -> None:
        self._out.append(Message(Kind.STOP_ACK, self.address, dst, seq, self.epoch))

    def _clear(self) -> None:
        self.current = None
        self.deadline = None


@dataclass(frozen=True, slots=True)
class _ResponderCycle:
    """The cycle a responder is serving: who, which incarnation, which command."""

    peer: int
    epoch: int
    seq: int


class ResponderCycle(_TableMachine[ResponderState]):
    """The responder side of one bot: at most one command being acknowledged."""

    def __init__(
        self,
        address: int,
        config: CycleConfig,
        outbox: list[Message],
        events: deque[Event],
    ) -> None:
        super().__init__(ResponderState, RESPONDER_TRANSITIONS)
        self.address = address
        self._config = config
        self._out = outbox
        self._events = events
        self.cycle: _ResponderCycle | None = None
        self.acks = 0
        self.deadline: float | None = None

    # Inputs.

    def command_new(self, msg: Message, now: float) -> None:
        self._fire("command_new", msg=msg, now=now)

    def command_duplicate(self, msg: Message, now: float) -> None:
        self._fire("command_duplicate", msg=msg, now=now)

    def command_stale(self) -> None:
        self._fire("command_stale")

    def command_busy(self) -> None:
        self._fire("command_busy")

    def command_same(self, now: float) -> None:
        self._fire("command_same", now=now)

    def ack_timeout(self, now: float) -> None:
        self._fire("ack_timeout", now=now)

    def stop_ack(self) -> None:
        self._fire("stop_ack")

    def stale_stop_ack(self) -> None:
        self._fire("stale_stop_ack")

    def matches(self, msg: Message) -> bool:
        """True if ``msg`` (a command or STOP_ACK) belongs to the cycle being served."""
        c = self.cycle
        return c is not None and (msg.src, msg.epoch, msg.seq) == (c.peer, c.epoch, c.seq)

    # Effects and conditions.

    def _begin(self, event: Any) -> None:
        msg: Message = event.kwargs["msg"]
        self.cycle = _ResponderCycle(msg.src, msg.epoch, msg.seq)
        self.acks = 0

    def _deliver(self, event: Any) -> None:
        self._begin(event)
        msg: Message = event.kwargs["msg"]
        self._events.append(Delivered(msg.src, msg.kind, msg.payload, msg.seq))
        self._send_ack(event)

    def _reack(self, event: Any) -> None:
        self._begin(event)
        self._send_ack(event)

    def _send_ack(self, event: Any) -> None:
        c = self.cycle
        assert c is not None
        self._out.append(Message(Kind.ACK, self.address, c.peer, c.seq, c.epoch))
        self.acks += 1
        stretch = self._config.spread(self.address)
        self.deadline = event.kwargs["now"] + self._config.ack_interval_s * stretch

    def acks_left(self, event: Any) -> bool:
        return self.acks < self._config.max_acks

    def _give_up(self, event: Any) -> None:
        self._clear()

    def _finish(self, event: Any) -> None:
        self._clear()

    def _clear(self) -> None:
        self.cycle = None
        self.deadline = None
