"""The behaviour machines follow their tables, and only their tables (h2-style).

For the paper's navigators and the approach, every (state, trigger) pair either makes a
move that :data:`PAPER_TRANSITIONS` / :data:`APPROACH_TRANSITIONS` lists for that source,
or raises the machine's error (:class:`~swarm.errors.UsageError`) and leaves the machine
as it was, its outbox included. Every pair the table lists has a row without a guard, so
it always moves (given what it needs). The tables name only their Enum's states and
triggers, and ``transitions`` added no ``to_<state>`` back doors.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from typing import Any

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from swarm.behaviour.approach import (
    APPROACH_TRANSITIONS,
    Approach,
    ApproachState,
    ApproachStep,
    ApproachTrigger,
)
from swarm.behaviour.paper import (
    PAPER_TRANSITIONS,
    PaperAscent,
    PaperDescent,
    PaperNavigator,
    PaperState,
    PaperTrigger,
    Step,
)
from swarm.errors import UsageError
from swarm.machines import Row
from swarm.motion.commands import MotionDone, MotionReport, MotionStatus, Turn
from tests.helpers.behaviour import Script
from tests.helpers.machines import check_table_names

TARGET = 3
EXAMPLES = min(settings.default.max_examples, 150)
Machine = PaperNavigator | Approach
Trigger = PaperTrigger | ApproachTrigger


def calm(max_dbm: int) -> list[int]:
    return [max_dbm - (i % 2) for i in range(30)]


Table = Sequence[Row[Any, Any, Any, Any]]


def _allowed(table: Table) -> dict[tuple[enum.Enum, enum.StrEnum], set[enum.Enum]]:
    allowed: dict[tuple[enum.Enum, enum.StrEnum], set[enum.Enum]] = {}
    for row in table:
        for source in row.source:
            dest = source if row.dest is None else row.dest
            allowed.setdefault((source, row.trigger), set()).add(dest)
    return allowed


def _data(m: Machine) -> tuple[object, ...]:
    """The machine's state and memory, to check that a refused trigger changed nothing."""
    if isinstance(m, PaperNavigator):
        return (
            m.state,
            m.stage,
            m.heading,
            m.legs,
            m.faults,
            m.reference_dbm,
            m.start_dbm,
            m.previous_end_dbm,
            m.refine,
            m._measurement,
            m._motion_tag,
            m._motion_deadline,
            m.result,
            tuple(m._out),
        )
    return (
        m.state,
        m._kind,
        m._attempts,
        m._command_tag,
        m._command_deadline,
        m.nav.started,
        m.nav.result,
        m.result,
        tuple(m._out),
    )


def _fire(m: Machine, trigger: Trigger, now: float, reading: float = -60.0) -> None:
    if isinstance(m, PaperNavigator):
        assert isinstance(trigger, PaperTrigger)
        report = MotionReport(1, Turn(1.0), MotionStatus.STOPPED, 0.0, now, now, 0.5)
        m.fire(trigger, Step(now, reading, MotionDone(("move", 0), report), "walk"))
    else:
        assert isinstance(trigger, ApproachTrigger)
        m.fire(trigger, ApproachStep(now, None, "walk"))


def _pull(m: Machine, table: Table, trigger: Trigger, now: float, **kw: float) -> bool:
    """Pull ``trigger``; check the outcome against the table. True unless it was refused."""
    allowed = _allowed(table)
    before, source = _data(m), m.state
    try:
        _fire(m, trigger, now, **kw)
    except UsageError:
        assert _data(m) == before, f"a refused {trigger} from {source.name} changed the machine"
        return False
    assert (source, trigger) in allowed, f"{trigger} moved from {source.name}: not in the table"
    assert m.state in allowed[(source, trigger)], (source, trigger, m.state)
    return True


# Reaching every state by legal inputs.

Path = Callable[[Script], object]
_NAV_PATHS: dict[PaperState, list[Path]] = {
    PaperState.IDLE: [],
    PaperState.SURVEYING: [Script.start],
    PaperState.FINISHED: [Script.start, lambda s: s.window(calm(-30))],
}
_to_start: list[Path] = [Script.start, lambda s: s.window(calm(-60))]
_NAV_PATHS[PaperState.MEASURING_START] = _to_start
_NAV_PATHS[PaperState.DRIVING] = [*_to_start, lambda s: s.window(calm(-60))]
_NAV_PATHS[PaperState.HALTING] = [*_NAV_PATHS[PaperState.DRIVING], Script.timer]
_NAV_PATHS[PaperState.MEASURING_END] = [*_NAV_PATHS[PaperState.DRIVING], Script.motion]
_NAV_PATHS[PaperState.BACKING] = [
    *_NAV_PATHS[PaperState.MEASURING_END],
    lambda s: s.window(calm(-62)),
]
_NAV_PATHS[PaperState.TURNING_LEFT] = [*_NAV_PATHS[PaperState.BACKING], Script.motion]
_NAV_PATHS[PaperState.TURNING_RIGHT] = [
    *_NAV_PATHS[PaperState.TURNING_LEFT],
    Script.motion,
    lambda s: s.window(calm(-60)),
    Script.motion,
    lambda s: s.window(calm(-64)),
    Script.motion,
]
_NAV_PATHS[PaperState.RETRACING] = [*_NAV_PATHS[PaperState.TURNING_RIGHT], Script.motion]


def _navigator(state: PaperState) -> Script:
    s = Script(PaperAscent(TARGET))
    for step in _NAV_PATHS[state]:
        step(s)
    assert s.core.state is state
    return s


def _nav_finishing_unnoticed(s: Script) -> None:
    """Give the approach's navigator an arrival by pulling FORWARD directly, bypassing the
    router that would pull NAVIGATED next."""
    core = s.core
    assert isinstance(core, Approach)
    (m,) = s.windows.values()
    s.windows.clear()
    core.fire(ApproachTrigger.FORWARD, ApproachStep(s.now, s.result(m, calm(-30))))
    assert core.nav.finished


def _approach(state: ApproachState) -> Script:
    s = Script(Approach(TARGET, PaperAscent(TARGET)))
    order = list(ApproachState)
    if state is not ApproachState.IDLE:
        s.start()
    if order.index(state) >= order.index(ApproachState.NAVIGATING):
        s.command(ok=True)
    if order.index(state) >= order.index(ApproachState.ANNOUNCING):
        s.window(calm(-30))
    if order.index(state) >= order.index(ApproachState.RELEASING):
        s.command(ok=True)
    if state is ApproachState.FINISHED:
        s.command(ok=True)
    assert s.core.state is state
    return s


def test_the_walks_reach_every_state() -> None:
    assert set(_NAV_PATHS) == set(PaperState)
    for state in ApproachState:
        _approach(state)


@pytest.mark.parametrize("state", list(PaperState), ids=lambda s: s.name)
def test_every_navigator_state_trigger_pair(state: PaperState) -> None:
    allowed = _allowed(PAPER_TRANSITIONS)
    for trigger in PaperTrigger:
        s = _navigator(state)
        moved = _pull(s.core, PAPER_TRANSITIONS, trigger, s.now + 100.0)
        assert moved == ((state, trigger) in allowed), (state, trigger)


def test_measured_needs_a_reading() -> None:
    s = _navigator(PaperState.SURVEYING)
    before = _data(s.core)
    with pytest.raises(UsageError, match="needs a reading"):
        s.core.fire(PaperTrigger.MEASURED, Step(1.0))
    assert _data(s.core) == before


@pytest.mark.parametrize("state", list(ApproachState), ids=lambda s: s.name)
def test_every_approach_state_trigger_pair(state: ApproachState) -> None:
    allowed = _allowed(APPROACH_TRANSITIONS)
    for trigger in ApproachTrigger:
        s = _approach(state)
        core = s.core
        assert isinstance(core, Approach)
        if (state, trigger) == (ApproachState.NAVIGATING, ApproachTrigger.NAVIGATED):
            assert not _pull(core, APPROACH_TRANSITIONS, trigger, s.now)  # nav not finished
            _nav_finishing_unnoticed(s)
        moved = _pull(core, APPROACH_TRANSITIONS, trigger, s.now + 100.0)
        assert moved == ((state, trigger) in allowed), (state, trigger)


MACHINES = [
    pytest.param(lambda: PaperAscent(TARGET), PaperState, PaperTrigger, PAPER_TRANSITIONS, id="a"),
    pytest.param(lambda: PaperDescent([1, 2]), PaperState, PaperTrigger, PAPER_TRANSITIONS, id="d"),
    pytest.param(
        lambda: Approach(TARGET, PaperAscent(TARGET)),
        ApproachState,
        ApproachTrigger,
        APPROACH_TRANSITIONS,
        id="approach",
    ),
]


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
@settings(max_examples=EXAMPLES)
@given(
    steps=st.lists(
        st.tuples(st.integers(0, 50), st.sampled_from([-70.0, -60.0, -55.0, -30.0])),
        min_size=4,
        max_size=40,
    )
)
def test_random_triggers_move_by_the_table_or_raise(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
    steps: list[tuple[int, float]],
) -> None:
    """Any sequence of triggers, from any reachable state: a table move or a refusal."""
    m = make()
    choices = list(triggers)
    for n, (which, reading) in enumerate(steps):
        trigger = choices[which % len(choices)]
        kw = {"reading": reading} if isinstance(m, PaperNavigator) else {}
        moved = _pull(m, table, trigger, float(n), **kw)
        event(f"{type(m).__name__}: {trigger} {'moved' if moved else 'refused'}")
        assert isinstance(m.state, states)


@pytest.mark.parametrize(("make", "states", "triggers", "table"), MACHINES)
def test_tables_name_only_the_enum_states_and_triggers(
    make: Callable[[], Machine],
    states: type[enum.Enum],
    triggers: type[Trigger],
    table: Table,
) -> None:
    m = make()
    check_table_names(m, states, triggers, table)
    assert m._machine.auto_transitions is False
    for state in states:
        assert not hasattr(m._model, f"to_{state.name}")
        assert not hasattr(m, f"to_{state.name}")
    for trigger in triggers:
        assert not hasattr(m, trigger.value)


@pytest.mark.parametrize("state", list(PaperState), ids=lambda s: s.name)
def test_navigator_triggers_agree_with_the_table(state: PaperState) -> None:
    allowed = _allowed(PAPER_TRANSITIONS)
    s = _navigator(state)
    assert set(s.core.triggers()) == {t.value for (src, t) in allowed if src is state}


def test_every_guarded_pair_has_a_fallback_row() -> None:
    """So a pair the table lists never refuses for a guard alone."""
    for table in (PAPER_TRANSITIONS, APPROACH_TRANSITIONS):
        pairs = {(src, row.trigger) for row in table for src in row.source}
        for source, trigger in pairs:
            rows = [r for r in table if r.trigger is trigger and source in r.source]
            assert rows[-1].when is None, (source, trigger)
            assert rows[-1].unless is None, (source, trigger)
