"""The cycle machines follow their tables, and only their tables (h2-style).

For each machine (:class:`InitiatorCycle`, :class:`ResponderCycle`), every
(state, trigger) pair either makes a move that :data:`INITIATOR_TRANSITIONS` /
:data:`RESPONDER_TRANSITIONS` lists for that source, or raises
:class:`swarm.errors.LocalProtocolError` and leaves the machine as it was. The
tables reference only the Enum's states, the machines have exactly those states,
and ``transitions`` added no ``to_<state>`` back doors.
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Callable
from typing import Any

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
    Pending,
    ResponderCycle,
    ResponderState,
)
from swarm.protocol.events import Event

CONFIG = CycleConfig(retry_interval_s=1.0, max_attempts=3, ack_interval_s=1.0, max_acks=2)
ME, PEER = 1, 2

Machine = InitiatorCycle | ResponderCycle


def _sources(row: dict[str, Any]) -> list[Any]:
    source = row["source"]
    return list(source) if isinstance(source, list | tuple) else [source]


def _allowed(table: list[dict[str, Any]]) -> dict[tuple[Any, str], set[Any]]:
    """(state, trigger) -> the states the table allows after it (``dest: None`` stays)."""
    allowed: dict[tuple[Any, str], set[Any]] = {}
    for row in table:
        for source in _sources(row):
            dest = source if row["dest"] is None else row["dest"]
            allowed.setdefault((source, row["trigger"]), set()).add(dest)
    return allowed


def _initiator() -> InitiatorCycle:
    return InitiatorCycle(ME, 5, CONFIG, [], deque())


def _responder() -> ResponderCycle:
    return ResponderCycle(ME, CONFIG, [], deque())


def _command(seq: int = 1) -> Message:
    return Message(Kind.ARRIVAL, PEER, ME, seq, 3, b"p")


def _pending(attempts: int = 0) -> Pending:
    return Pending(Command(PEER, Kind.ASCEND_START, 7, b"x"), attempts)


# trigger -> how to pull it on a machine, given a number to vary its arguments by
Call = Callable[[Any, int], object]
INITIATOR_CALLS: dict[str, Call] = {
    "start": lambda m, n: m.start(_pending(n % 4), float(n)),
    "retry_timeout": lambda m, n: m.retry_timeout(float(n)),
    "ack": lambda m, n: m.ack(float(n)),
    "stale_ack": lambda m, n: m.stale_ack(
        Message(Kind.ACK, PEER, ME, 1 + n % 9, 5), resend_stop=bool(n % 2)
    ),
    "yield_to": lambda m, n: m.yield_to(),
}
RESPONDER_CALLS: dict[str, Call] = {
    "command_new": lambda m, n: m.command_new(_command(1 + n % 9), float(n)),
    "command_duplicate": lambda m, n: m.command_duplicate(_command(1 + n % 9), float(n)),
    "command_stale": lambda m, n: m.command_stale(),
    "command_busy": lambda m, n: m.command_busy(),
    "command_same": lambda m, n: m.command_same(float(n)),
    "ack_timeout": lambda m, n: m.ack_timeout(float(n)),
    "stop_ack": lambda m, n: m.stop_ack(),
    "stale_stop_ack": lambda m, n: m.stale_stop_ack(),
}

MACHINES = [
    pytest.param(
        _initiator, InitiatorState, INITIATOR_TRANSITIONS, INITIATOR_CALLS, id="initiator"
    ),
    pytest.param(
        _responder, ResponderState, RESPONDER_TRANSITIONS, RESPONDER_CALLS, id="responder"
    ),
]


def _data(m: Machine) -> tuple[object, ...]:
    """The machine's state and cycle data, to check that a refused trigger changed nothing."""
    if isinstance(m, InitiatorCycle):
        return (m.state, m.current, m.deadline, m.retransmissions)
    return (m.state, m.cycle, m.acks, m.deadline)


def _pull(
    m: Machine, table: list[dict[str, Any]], call: Call, trigger: str, n: int, label: bool = True
) -> bool:
    """Pull ``trigger``; check the outcome against the table. True unless it was refused."""
    allowed = _allowed(table)
    before, out, events = _data(m), list(m._out), list(m._events)
    source = m.state
    try:
        call(m, n)
    except LocalProtocolError:
        assert _data(m) == before, f"a refused {trigger} from {source.name} changed the machine"
        assert (list(m._out), list(m._events)) == (out, events)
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


@pytest.mark.parametrize(("make", "states", "table", "calls"), MACHINES)
@given(steps=st.lists(st.tuples(st.integers(0, 7), st.integers(0, 50)), max_size=30))
def test_every_trigger_moves_by_the_table_or_raises(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    table: list[dict[str, Any]],
    calls: dict[str, Call],
    steps: list[tuple[int, int]],
) -> None:
    """Any sequence of triggers, from any reachable state: table moves or LocalProtocolError."""
    m = make()
    triggers = sorted(calls)
    for which, n in steps:
        _pull(m, table, calls[triggers[which % len(triggers)]], triggers[which % len(triggers)], n)
        assert isinstance(m.state, states)


def _reach(make: Callable[[], Machine], calls: dict[str, Call], state: enum.Enum) -> Machine:
    """A fresh machine driven into ``state`` by legal moves."""
    m = make()
    if state is InitiatorState.SENDING:
        calls["start"](m, 0)
    elif state is ResponderState.ACKING:
        calls["command_new"](m, 0)
    assert m.state is state
    return m


@pytest.mark.parametrize(("make", "states", "table", "calls"), MACHINES)
def test_every_state_trigger_pair(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    table: list[dict[str, Any]],
    calls: dict[str, Call],
) -> None:
    """Exhaustively: a pair with no row raises; a pair with rows moves as they say."""
    allowed = _allowed(table)
    for state in states:
        for trigger, call in calls.items():
            m = _reach(make, calls, state)
            moved = _pull(m, table, call, trigger, 1, label=False)
            assert moved == ((state, trigger) in allowed), (state, trigger)


@pytest.mark.parametrize(("make", "states", "table", "calls"), MACHINES)
def test_tables_name_only_the_enum_states(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    table: list[dict[str, Any]],
    calls: dict[str, Call],
) -> None:
    for row in table:
        for source in _sources(row):
            assert isinstance(source, states), row
        assert row["dest"] is None or isinstance(row["dest"], states), row
    m = make()
    assert set(m._machine.states) == {s.name for s in states}
    assert m.state is next(iter(states))
    assert {row["trigger"] for row in table} == set(calls) == set(m._machine.events)


@pytest.mark.parametrize(("make", "states", "table", "calls"), MACHINES)
def test_no_auto_transitions(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    table: list[dict[str, Any]],
    calls: dict[str, Call],
) -> None:
    m = make()
    assert m._machine.auto_transitions is False
    for state in states:
        name = f"to_{state.name}"
        assert not hasattr(m._model, name)
        assert not hasattr(m, name)
        assert name not in m._machine.events
        with pytest.raises(LocalProtocolError):
            m._fire(name)
    with pytest.raises(LocalProtocolError):
        m._fire("no_such_trigger")


@pytest.mark.parametrize(("make", "states", "table", "calls"), MACHINES)
def test_every_trigger_is_a_facade_method(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    table: list[dict[str, Any]],
    calls: dict[str, Call],
) -> None:
    """The endpoint pulls triggers through typed methods, never through the model."""
    m = make()
    for trigger in {row["trigger"] for row in table}:
        assert callable(getattr(type(m), trigger, None)), trigger
    # ``triggers()`` agrees with the table for the initial state.
    initial = next(iter(states))
    assert set(m.triggers()) == {t for (s, t) in _allowed(table) if s is initial}


def test_events_are_only_appended_by_effects() -> None:
    """A refused trigger emits nothing; a table move may (the outbox and queue are shared)."""
    out: list[Message] = []
    events: deque[Event] = deque()
    m = InitiatorCycle(ME, 5, CONFIG, out, events)
    with pytest.raises(LocalProtocolError):
        m.ack(0.0)
    assert out == []
    assert not events
    m.start(_pending(), 0.0)
    assert [msg.kind for msg in out] == [Kind.ASCEND_START]
