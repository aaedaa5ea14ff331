"""Our descent under an adversarial world (Hypothesis), and its table.

The world of ``test_properties.Adversary`` (windows of any size, level and spread, lost
answers, motions ending any way, stale answers, early timers), extended to answer the
descent's moving windows by duration. The same invariants after every step: never
waiting forever, one motion at a time, nothing after a Halt until its answer, only its
own kinds of action, stale inputs ignored, finished within :attr:`input_budget`.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from swarm import diagrams
from swarm.behaviour.descent import (
    DESCENT_TRANSITIONS,
    DescentState,
    DescentStep,
    DescentTrigger,
    OurDescent,
)
from swarm.behaviour.descent_config import DescentConfig
from swarm.behaviour.io import Finish, Halt, Measure, Move, Report
from swarm.errors import UsageError
from swarm.rssi.readings import Window, WindowResult, WindowStatus
from tests.helpers.behaviour_adversary import EXAMPLES, Adversary

SMALL = DescentConfig(
    max_legs=4,
    max_motion_faults=2,
    max_nudges=1,
    max_failed_windows=1,
    max_stalled_legs=3,
    check_timeout_s=3.0,
    answer_margin_s=1.0,
    min_fit_readings=5,
)
KINDS = (Measure, Move, Halt, Report, Finish)
LEVELS = [-60, -55, -50, -45, -40, -78, -85]


class DescentAdversary(Adversary):
    """Also answers windows by duration, with readings spread over the window."""

    def window(self, m: Measure) -> WindowResult:
        if m.count is not None:
            return super().window(m)
        assert m.duration_s is not None
        n = self.pick([30], [0, 1, 4])
        level = self.draw(st.sampled_from(self.levels))
        slope = self.draw(st.sampled_from([-6, 0, 6]))
        assert isinstance(n, int)
        assert isinstance(level, int)
        assert isinstance(slope, int)
        rng = random.Random(level * 100 + slope)
        readings = tuple(level + slope * i // 30 - rng.randint(0, 4) for i in range(n))
        start = self.now - m.duration_s
        times = tuple(start + m.duration_s * (i + 1) / (n + 1) for i in range(n))
        event(f"moving window: {n} readings")
        window = Window(m.sender, None, WindowStatus.COMPLETE, readings, times, start)
        return WindowResult(m.tag, window)


def descent() -> OurDescent:
    return OurDescent(1, [1, 2], config=SMALL)


@settings(max_examples=EXAMPLES)
@given(data=st.data())
def test_safe_and_finished_within_the_budget_whatever_the_world_says(
    data: st.DataObject,
) -> None:
    core = descent()
    adversary = DescentAdversary(core, KINDS, data.draw, LEVELS)
    adversary.run(core.input_budget)
    assert core.finished
    event(f"outcome: {core.result.outcome if core.result else None}")


def test_the_budget_is_what_the_docstring_says() -> None:
    c = SMALL
    check = c.max_failed_windows + 1
    legs = c.max_legs + c.max_motion_faults + 1
    assert descent().input_budget == check + legs * (2 + 4) + (c.max_nudges + 2) * (2 + check)


# The table.


def test_the_table_names_only_its_enum_states_and_triggers() -> None:
    for row in DESCENT_TRANSITIONS:
        assert all(isinstance(s, DescentState) for s in row.source), row
        assert row.dest is None or isinstance(row.dest, DescentState)
    assert {row.trigger for row in DESCENT_TRANSITIONS} == set(DescentTrigger)
    m = descent()
    assert m._machine.auto_transitions is False
    for state in DescentState:
        assert not hasattr(m, f"to_{state.name}")


def test_every_guarded_pair_has_a_fallback_row() -> None:
    pairs = {(s, row.trigger) for row in DESCENT_TRANSITIONS for s in row.source}
    for source, trigger in pairs:
        rows = [r for r in DESCENT_TRANSITIONS if r.trigger is trigger and source in r.source]
        assert rows[-1].when is None, (source, trigger)
        assert rows[-1].unless is None, (source, trigger)


@pytest.mark.parametrize("trigger", list(DescentTrigger), ids=lambda t: t.value)
def test_a_trigger_the_table_lacks_is_refused_and_changes_nothing(
    trigger: DescentTrigger,
) -> None:
    m = descent()
    listed = any(
        trigger is row.trigger and DescentState.IDLE in row.source for row in DESCENT_TRANSITIONS
    )
    if listed:
        return
    with pytest.raises(UsageError):
        m.fire(trigger, DescentStep(1.0, level_dbm=-60.0))
    assert m.state is DescentState.IDLE
    assert m._drain() == []


def test_heard_needs_a_level() -> None:
    m = descent()
    m.fire(DescentTrigger.START, DescentStep(0.0))
    with pytest.raises(UsageError, match="needs a level"):
        m.fire(DescentTrigger.HEARD, DescentStep(1.0))
    assert m.state is DescentState.SURVEYING


def test_the_diagram_draws_every_trigger_and_guard() -> None:
    (spec,) = [s for s in diagrams.registered() if s.name == "ours_descent"]
    assert spec.states is DescentState
    assert spec.initial is descent().state
    text = diagrams.render(spec)
    for row in DESCENT_TRANSITIONS:
        assert row.trigger.value in text
        if row.when is not None:
            assert f"[{row.when.__name__}]" in text
