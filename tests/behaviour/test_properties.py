"""Whatever the world answers, the behaviour machines stay safe and finish (Hypothesis).

An adversarial world (:class:`Adversary`) answers a machine's requests as Hypothesis
chooses: windows of any size, level and spread (timeouts with partial readings, readings
tagged as taken in motion), motions ending DONE, STOPPED, PREEMPTED, LEASE_EXPIRED or
FAILED after any time, commands Completed or Failed, answers never given (the machine's
own deadline then passes), stale answers delivered again, other bots' commands and
protocol events, and early timers. Like the actor shell, it serves a due timer before
any input. After every step:

- **never waiting forever**: an unfinished machine has a deadline, and a timer at the
  deadline moves it past ``now`` (the shell would otherwise spin);
- **never driving without a lease**: it has at most one motion unanswered: no Move while
  an earlier Move has no MotionDone. The motor actor leases every Move
  (:mod:`swarm.actors.motor`), so one answered-or-pending Move at a time is what "never
  drive without a lease" means at this level: the behaviour never drops a motion it
  still depends on;
- **a Halt ends every motion**: after a Halt, no Move until the halted motion's
  MotionDone (the same check: the halted motion stays unanswered until then);
- only the machine's own kinds of action, nothing after its Finish, one Finish;
- stale inputs (answers it no longer waits for, events, early timers) return nothing
  and leave its state;
- it finishes within its stated :attr:`input_budget` of answers and due timers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from swarm.behaviour.approach import Approach
from swarm.behaviour.bearing_filter import FilterNoise
from swarm.behaviour.io import (
    Finish,
    Halt,
    Measure,
    Move,
    Report,
    Send,
)
from swarm.behaviour.measure import WindowPolicy
from swarm.behaviour.ours import OURS_CONFIG, OursAscent, ours_ascent
from swarm.behaviour.paper import ASCENT_CONFIG, DESCENT_CONFIG, PaperAscent, PaperDescent
from tests.helpers.behaviour_adversary import EXAMPLES, Adversary

SMALL = WindowPolicy(timeout_s=3.0, max_failed_windows=2, answer_margin_s=1.0)
"""Small budgets, so that a whole run fits in one Hypothesis example."""
NAV = {"window": SMALL, "max_legs": 3, "max_motion_faults": 2}
"""Whole runs are long examples: the CI profile's 600 would cost minutes."""

NAVIGATOR_ACTIONS = (Measure, Move, Halt, Report, Finish)
APPROACH_ACTIONS = (*NAVIGATOR_ACTIONS, Send)


def ascent() -> PaperAscent:
    return PaperAscent(1, config=dataclasses.replace(ASCENT_CONFIG, **NAV))  # type: ignore[arg-type]


def descent() -> PaperDescent:
    return PaperDescent([1, 2], config=dataclasses.replace(DESCENT_CONFIG, **NAV))  # type: ignore[arg-type]


def approach() -> Approach:
    return Approach(1, ascent(), command_attempts=2, command_timeout_s=4.0)


OURS_SMALL = dataclasses.replace(
    OURS_CONFIG,
    max_spins=6,
    max_motion_faults=2,
    max_blind_spins=3,
    motion_margin_s=2.0,
    halt_wait_s=2.0,
    answer_margin_s=1.0,
    filter=FilterNoise(particles=200),
)


def ours() -> OursAscent:
    return ours_ascent(1, 0, config=OURS_SMALL)


def ours_approach() -> Approach:
    return Approach(1, ours(), command_attempts=2, command_timeout_s=4.0)


UP = [*range(-80, -40, 2), -37]
"""Window levels for an ascent: one in 21 arrives."""
DOWN = [*range(-48, -28, 1), -65]
"""Window levels for a descent: one in 21 is below -50 dBm."""


@pytest.mark.parametrize(
    ("make", "kinds", "levels"),
    [
        pytest.param(ascent, NAVIGATOR_ACTIONS, UP, id="paper_ascent"),
        pytest.param(descent, NAVIGATOR_ACTIONS, DOWN, id="paper_descent"),
        pytest.param(approach, APPROACH_ACTIONS, UP, id="approach"),
        pytest.param(ours, NAVIGATOR_ACTIONS, UP, id="ours_ascent"),
        pytest.param(ours_approach, APPROACH_ACTIONS, UP, id="ours_approach"),
    ],
)
@settings(max_examples=EXAMPLES)
@given(data=st.data())
def test_safe_and_finished_within_the_budget_whatever_the_world_says(
    make: Callable[[], PaperAscent | PaperDescent | Approach | OursAscent],
    kinds: tuple[type, ...],
    levels: list[int],
    data: st.DataObject,
) -> None:
    core = make()
    adversary = Adversary(core, kinds, data.draw, levels)
    adversary.run(core.input_budget)
    assert core.finished
    event(f"inputs: {adversary.counted // 10 * 10}+ of {core.input_budget}")


def test_the_budgets_are_what_the_docstrings_say() -> None:
    a = ascent()
    reading = SMALL.windows_per_sender
    assert reading == SMALL.max_failed_windows + 2
    assert a.input_budget == 1 + 2 * reading + 3 * (2 * reading + 8)
    assert descent().input_budget == 1 + 4 * reading + 3 * (4 * reading + 8)
    assert approach().input_budget == 3 * 2 + a.input_budget
    assert ours().input_budget == 1 + 7 * 6
