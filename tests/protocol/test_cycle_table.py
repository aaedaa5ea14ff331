"""The cycle machines follow their tables, and only their tables (h2-style).

For each machine (:class:`InitiatorCycle`, :class:`ResponderCycle`), every
(state, trigger) pair either makes a move that :data:`INITIATOR_TRANSITIONS` /
:data:`RESPONDER_TRANSITIONS` lists for that source, or raises
:class:`swarm.errors.LocalProtocolError` and leaves the machine as it was. So does a
trigger pulled without what it needs (a message, a queued command). The tables
reference only the Enum's states and triggers, the machines have exactly those, and
``transitions`` added no ``to_<state>`` back doors.
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Callable, Sequence

import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from swarm.errors import LocalProtocolError
from swarm.protocol import CycleConfig, Kind, Message
from swarm.protocol.cycle import (
    INITIATOR_TRANSITIONS,
    RESPONDER_TRANSITIONS,
    Command,
    InitiatorCycle,
    InitiatorState,
    InitiatorTrigger,
    Input,
    Pending,
    ResponderCycle,
    ResponderState,
    ResponderTrigger,
    Row,
)
from swarm.protocol.events import Event
from tests.helpers.machines import check_table_names

CONFIG = CycleConfig(retry_interval_s=1.0, max_attempts=3, ack_interval_s=1.0, max_acks=2)
ME, PEER = 1, 2
ENQUEUE = "enqueue"
"""Not a trigger: put a command in the initiator's queue (what ``Endpoint.submit`` does)."""

Machine = InitiatorCycle | ResponderCycle
Trigger = InitiatorTrigger | ResponderTrigger
Table = Sequence[Row[enum.Enum, Trigger, Machine, Input]]


def _allowed(table: Table) -> dict[tuple[enum.Enum, Trigger], set[enum.Enum]]:
    """(state, trigger) -> the states the table allows after it (``dest: None`` stays)."""
    allowed: dict[tuple[enum.Enum, Trigger], set[enum.Enum]] = {}
    for row in table:
        for source in row.source:
            dest = source if row.dest is None else row.dest
            allowed.setdefault((source, row.trigger), set()).add(dest)
    return allowed


def _initiator() -> InitiatorCycle:
    return InitiatorCycle(ME, 5, CONFIG, [], deque().append)


def _responder() -> ResponderCycle:
    return ResponderCycle(ME, CONFIG, [], deque().append)


def _pending(attempts: int = 0) -> Pending:
    return Pending(Command(PEER, Kind.ASCEND_START, 7, b"x"), attempts)


def _message(trigger: Trigger, n: int) -> Message:
    """A message that could pull ``trigger``, varied by ``n`` (its seq and epoch)."""
    if trigger is InitiatorTrigger.STALE_ACK:
        return Message(Kind.ACK, PEER, ME, 1 + n % 9, 4 + n % 3)
    if trigger in (ResponderTrigger.STOP_ACK, ResponderTrigger.STALE_STOP_ACK):
        return Message(Kind.STOP_ACK, PEER, ME, 1 + n % 9, 3)
    return Message(Kind.ARRIVAL, PEER, ME, 1 + n % 9, 3, b"p")


def _input(trigger: Trigger, n: int, with_message: bool = True) -> Input:
    return Input(float(n), _message(trigger, n) if with_message else None)


MACHINES = [
    pytest.param(_initiator, InitiatorState, InitiatorTrigger, INITIATOR_TRANSITIONS, id="i"),
    pytest.param(_responder, ResponderState, ResponderTrigger, RESPONDER_TRANSITIONS, id="r"),
]


def _data(m: Machine) -> tuple[object, ...]:
    """The machine's state and memory, to check that a refused trigger changed nothing."""
    if isinstance(m, InitiatorCycle):
        return (
            m.state,
            m.current,
            m.deadline,
            m.retransmissions,
            tuple(m.queue),
            tuple(m.completed.items()),
        )
    return (m.state, m.cycle, m.acks, m.deadline, tuple(m.delivered.items()))


def _fire(m: Machine, trigger: Trigger, inp: Input) -> None:
    if isinstance(m, InitiatorCycle):
        assert isinstance(trigger, InitiatorTrigger)
        m.fire(trigger, inp)
    else:
        assert isinstance(trigger, ResponderTrigger)
        m.fire(trigger, inp)


def _pull(m: Machine, table: Table, trigger: Trigger, inp: Input, label: bool = True) -> bool:
    """Pull ``trigger``; check the outcome against the table. True unless it was refused."""
    allowed = _allowed(table)
    before, out = _data(m), list(m._out)
    source = m.state
    try:
        _fire(m, trigger, inp)
    except LocalProtocolError:
        assert _data(m) == before, f"a refused {trigger} from {source.name} changed the machine"
        assert list(m._out) == out
        if label:
            event(f"{type(m).__name__}: {source.name} --{trigger}--> refused")
        return False
    assert (source, trigger) in allowed, f"{trigger} moved from {source.name}: not in the table"
    assert m.state in allowed[(source, trigger)], (
        f"{trigger} from {source.name} went to {m.state.name}, "
        f"table allows {sorted(s.name for s in allowed[(source, trigger)])}"
    )
    if label:
        event(f"{type(m).__name__}: {source.name} --{trigger}--> {m.state.name}")
    return True


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
@given(
    steps=st.lists(
        st.tuples(st.integers(0, 71), st.integers(0, 50), st.booleans()), min_size=4, max_size=30
    )
)
def test_every_trigger_moves_by_the_table_or_raises(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
    steps: list[tuple[int, int, bool]],
) -> None:
    """Any sequence of triggers and inputs, from any reachable state: table moves or refusal."""
    m = make()
    choices: list[Trigger | str] = [*triggers]
    if isinstance(m, InitiatorCycle):
        choices.append(ENQUEUE)
    for which, n, with_message in steps:
        choice = choices[which % len(choices)]
        if choice is ENQUEUE and isinstance(m, InitiatorCycle):
            m.queue.append(_pending(n % 4))
        elif isinstance(choice, InitiatorTrigger | ResponderTrigger):
            _pull(m, table, choice, _input(choice, n, with_message))
        assert isinstance(m.state, states)


def _reach(make: Callable[[], Machine], state: enum.Enum) -> Machine:
    """A fresh machine driven into ``state`` by legal moves (an initiator with one queued)."""
    m = make()
    if isinstance(m, InitiatorCycle):
        m.queue.append(_pending())
        if state is InitiatorState.SENDING:
            m.fire(InitiatorTrigger.START, Input(0.0))
            m.queue.append(_pending())
    elif state is ResponderState.ACKING:
        m.fire(ResponderTrigger.COMMAND_NEW, _input(ResponderTrigger.COMMAND_NEW, 0))
    assert m.state is state
    return m


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
def test_every_state_trigger_pair(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
) -> None:
    """Exhaustively: a pair with no row raises; a pair with rows moves as they say."""
    allowed = _allowed(table)
    for state in states:
        for trigger in triggers:
            m = _reach(make, state)
            moved = _pull(m, table, trigger, _input(trigger, 1), label=False)
            assert moved == ((state, trigger) in allowed), (state, trigger)


@pytest.mark.parametrize(
    "trigger",
    [
        InitiatorTrigger.STALE_ACK,
        ResponderTrigger.COMMAND_NEW,
        ResponderTrigger.COMMAND_DUPLICATE,
    ],
)
@pytest.mark.parametrize("state", ["idle", "busy"])
def test_a_trigger_that_needs_the_message_refuses_none(trigger: Trigger, state: str) -> None:
    initiating = isinstance(trigger, InitiatorTrigger)
    make = _initiator if initiating else _responder
    busy = InitiatorState.SENDING if initiating else ResponderState.ACKING
    m = _reach(make, busy) if state == "busy" else make()
    table = INITIATOR_TRANSITIONS if isinstance(m, InitiatorCycle) else RESPONDER_TRANSITIONS
    assert not _pull(m, table, trigger, Input(1.0), label=False)


def test_start_refuses_an_empty_queue() -> None:
    m = _initiator()
    with pytest.raises(LocalProtocolError, match="queued command"):
        m.fire(InitiatorTrigger.START, Input(0.0))
    assert _data(m) == _data(_initiator())


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
def test_tables_name_only_the_enum_states_and_triggers(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
) -> None:
    m = make()
    check_table_names(m, states, triggers, table)
    assert set(m._machine.events) == {t.value for t in triggers}


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
def test_no_auto_transitions(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
) -> None:
    m = make()
    assert m._machine.auto_transitions is False
    for state in states:
        name = f"to_{state.name}"
        assert not hasattr(m._model, name)
        assert not hasattr(m, name)
        assert name not in m._machine.events
    for trigger in triggers:  # transitions binds its trigger methods to the model, not the facade
        assert not hasattr(m, trigger.value)


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
def test_triggers_agree_with_the_table(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
) -> None:
    allowed = _allowed(table)
    for state in states:
        m = _reach(make, state)
        assert set(m.triggers()) == {t.value for (s, t) in allowed if s is state}


def test_rows_name_their_guards_and_effects_for_diagrams() -> None:
    row = INITIATOR_TRANSITIONS[0]
    assert row.config() == {
        "trigger": "start",
        "source": [InitiatorState.IDLE],
        "dest": InitiatorState.SENDING,
        "conditions": "budget_left",
        "after": "_send_first",
    }
    bound = row.config(_initiator())
    assert callable(bound["conditions"])
    assert callable(bound["after"])


def test_events_are_only_emitted_by_effects() -> None:
    """A refused trigger emits nothing; a table move may (the outbox and emitter are shared)."""
    out: list[Message] = []
    events: deque[Event] = deque()
    m = InitiatorCycle(ME, 5, CONFIG, out, events.append)
    with pytest.raises(LocalProtocolError):
        m.fire(InitiatorTrigger.ACK, Input(0.0))
    assert out == []
    assert not events
    m.queue.append(_pending())
    m.fire(InitiatorTrigger.START, Input(0.0))
    assert [msg.kind for msg in out] == [Kind.ASCEND_START]
