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
import math
import random
from collections.abc import Callable, Hashable, Sequence
from typing import TypeVar

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from swarm.behaviour.approach import Approach
from swarm.behaviour.bearing_filter import FilterNoise
from swarm.behaviour.io import (
    Action,
    Behaviour,
    Finish,
    Halt,
    Input,
    Measure,
    Move,
    Report,
    Send,
    Start,
)
from swarm.behaviour.measure import WindowPolicy
from swarm.behaviour.ours import OURS_CONFIG, OursAscent, ours_ascent
from swarm.behaviour.paper import ASCENT_CONFIG, DESCENT_CONFIG, PaperAscent, PaperDescent
from swarm.motion.commands import MotionDone, MotionReport, MotionStatus
from swarm.protocol.events import CommandResult, Completed, Delivered, Failed
from swarm.protocol.message import Kind
from swarm.rssi.readings import Window, WindowResult, WindowStatus

SMALL = WindowPolicy(timeout_s=3.0, max_failed_windows=2, answer_margin_s=1.0)
"""Small budgets, so that a whole run fits in one Hypothesis example."""
NAV = {"window": SMALL, "max_legs": 3, "max_motion_faults": 2}
STALE_CAP = 25
EXAMPLES = min(settings.default.max_examples, 150)
"""Whole runs are long examples: the CI profile's 600 would cost minutes."""
T = TypeVar("T")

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


class Adversary:
    """Answers one machine as Hypothesis draws, checking the invariants after every step."""

    def __init__(
        self,
        core: Behaviour,
        kinds: tuple[type, ...],
        draw: Callable[..., object],
        levels: Sequence[int],
    ) -> None:
        self.core = core
        self.levels = levels
        self.troubled = draw(st.integers(0, 3)) == 0
        self.kinds = kinds
        self.draw = draw
        self.now = 0.0
        self.windows: dict[Hashable, Measure] = {}
        self.move: Move | None = None
        self.halted = False
        self.sends: dict[Hashable, Send] = {}
        self.answered: list[Input] = []
        self.counted = 0
        self.stale = 0
        self.finishes = 0

    # The invariants, on every batch of actions.

    def take(self, actions: Sequence[Action]) -> None:
        for action in actions:
            assert isinstance(action, self.kinds), action
            assert self.finishes == 0, f"{action!r} after the Finish"
            if isinstance(action, Measure):
                self.windows = {t: m for t, m in self.windows.items() if m.sender != action.sender}
                self.windows[action.tag] = action
            elif isinstance(action, Move):
                assert self.move is None, f"a Move while {self.move} is unanswered"
                self.move, self.halted = action, False
                self.windows.clear()
            elif isinstance(action, Halt):
                assert self.move is not None, "a Halt with no motion"
                self.halted = True
                event("halted")
            elif isinstance(action, Send):
                self.sends = {action.tag: action}
                self.windows.clear()
            elif isinstance(action, Finish):
                self.finishes += 1
                why = str(dict(action.detail).get("reason", ""))
                event(f"{self.core.name}: {action.outcome} {why.split(',')[0][:24]}")
        if self.core.finished:
            assert self.finishes == 1
            assert self.core.next_deadline() is None
        else:
            assert self.core.next_deadline() is not None, f"waits forever in {self.core.state}"

    # Steps.

    def run(self, budget: int) -> None:
        self.take(self.core.handle(Start(), now=self.now))
        self.counted = 1
        while not self.core.finished:
            assert self.counted <= budget, f"{self.counted} inputs and still running"
            self.step()

    def step(self) -> None:
        answers = []
        if self.windows:
            answers.append("window")
        if self.move is not None:
            answers.append("motion")
        if self.sends:
            answers.append("command")
        other = ["timer"]
        if self.stale < STALE_CAP:
            other += ["stale", "early"]
        choice = self.pick(answers, other)
        if choice == "timer":
            deadline = self.core.next_deadline()
            assert deadline is not None
            self.due(deadline)
        elif choice in ("stale", "early"):
            self.stale += 1
            self.noise(choice)
        else:
            self.answer(str(choice))

    def pick(self, usual: Sequence[T], trouble: Sequence[T]) -> T:
        """One of ``usual`` or ``trouble``: in a calm world (drawn once) trouble is rare."""
        calm = [*usual] * (1 if self.troubled else 12)
        options = [*calm, *trouble, *calm]  # Hypothesis favours the ends of a list
        if not options:
            options = [*usual, *trouble]
        value: T = self.draw(st.sampled_from(options))
        return value

    def due(self, at: float) -> None:
        """Serve every timer due by ``at``, as the shell does, then move the clock there."""
        while not self.core.finished:
            deadline = self.core.next_deadline()
            assert deadline is not None
            if deadline > at:
                break
            self.now = max(self.now, deadline)
            self.counted += 1
            self.take(self.core.handle_timer(now=self.now))
            later = self.core.next_deadline()
            assert later is None or later > self.now, "a timer left the machine due"
        self.now = max(self.now, at)

    def answer(self, choice: str) -> None:
        after = self.pick([0.3, 1.5], [0.0, 3.5, 8.0])
        assert isinstance(after, float)
        self.due(self.now + after)
        if self.core.finished:
            return
        item: Input
        if choice == "window" and self.windows:
            tag = self.draw(st.sampled_from(sorted(self.windows, key=repr)))
            item = self.window(self.windows.pop(tag))
        elif choice == "motion" and self.move is not None:
            item = self.motion(self.move)
            self.move = None
        elif choice == "command" and self.sends:
            (send,) = self.sends.values()
            self.sends.clear()
            ok = self.pick([True], [False])
            outcome: Completed | Failed = Completed(send.dst, send.kind, 1)
            if not ok:
                outcome = Failed(send.dst, send.kind, 1, "lost")
            event(f"command: {type(outcome).__name__}")
            item = CommandResult(send.tag, outcome)
        else:
            return  # what it was to answer was given up on while the timers ran
        self.counted += 1
        self.answered.append(item)
        self.take(self.core.handle(item, now=self.now))

    def window(self, m: Measure) -> WindowResult:
        if m.count is None:
            return self.spin_window(m)
        n = self.pick([m.count], [0, 1, 10, m.count - 1])
        level = self.draw(st.sampled_from(self.levels))
        spread = self.draw(st.sampled_from([0, 2, 9]))
        moving = self.pick([False], [True])
        assert isinstance(n, int)
        assert isinstance(level, int)
        assert isinstance(spread, int)
        rng = random.Random(level * 1000 + spread)
        readings = tuple(level - rng.randint(0, spread) for _ in range(n))
        motions = tuple(7 if moving and i % 5 == 0 else None for i in range(n))
        status = WindowStatus.COMPLETE if n == m.count else WindowStatus.TIMEOUT
        event(f"window: {status.name}, {n} readings")
        times = tuple(self.now for _ in range(n))
        return WindowResult(m.tag, Window(m.sender, m.count, status, readings, times, 0.0, motions))

    def spin_window(self, m: Measure) -> WindowResult:
        """A window by duration: a pattern toward a drawn bearing, or noise, or too few."""
        assert m.duration_s is not None
        n = self.pick([50], [0, 5, 14, 200])
        bearing = self.draw(st.sampled_from([None, 0.0, 0.8, -1.3]))
        assert isinstance(n, int)
        rng = random.Random(n)
        times = tuple(self.now - m.duration_s + m.duration_s * i / max(n, 1) for i in range(n))
        level = self.draw(st.sampled_from(self.levels))
        assert isinstance(level, int)
        readings = tuple(
            level
            - (0 if bearing is None else round(6 * math.sin(bearing - 6.0 * (t - times[0])) ** 2))
            - rng.randint(0, 2)
            for t in times
        )
        event(f"spin window: {n} readings, bearing {bearing}")
        motions = tuple(7 for _ in range(n))
        window = Window(m.sender, None, WindowStatus.COMPLETE, readings, times, 0.0, motions)
        return WindowResult(m.tag, window)

    def motion(self, move: Move) -> MotionDone:
        done, faults = [MotionStatus.DONE], [s for s in MotionStatus if s is not MotionStatus.DONE]
        status = self.pick(done, faults)
        assert isinstance(status, MotionStatus)
        if self.halted:
            event(f"motion after a halt: {status.name}")
        event(f"motion: {status.name}")
        fraction = 1.0 if status is MotionStatus.DONE else 0.4
        report = MotionReport(1, move.motion, status, 0.0, self.now, self.now, fraction)
        return MotionDone(move.tag, report)

    def noise(self, choice: str) -> None:
        """An input the machine must ignore: it returns nothing, and the state stays."""
        state = self.core.state
        if choice == "early":
            deadline = self.core.next_deadline()
            assert deadline is not None
            if deadline > self.now:
                assert self.core.handle_timer(now=self.now) == []
            return
        options: list[Input] = [
            Start(),
            Delivered(9, Kind.ASCEND_START, b"", 1),
            Completed(9, Kind.ARRIVAL, 2),
            Failed(9, Kind.ARRIVAL, 2, "x"),
            *self.answered[-6:],
        ]
        item = self.draw(st.sampled_from(options))
        assert isinstance(item, Input)
        assert self.core.handle(item, now=self.now) == [], f"{item!r} was not stale"
        assert self.core.state is state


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
