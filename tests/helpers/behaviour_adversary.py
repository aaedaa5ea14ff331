"""An adversarial world for behaviour machines: it answers as Hypothesis draws and checks
the safety invariants after every step (see ``tests/behaviour/test_properties.py``)."""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Hashable, Sequence
from typing import TypeVar

from hypothesis import event, settings
from hypothesis import strategies as st

from swarm.behaviour.io import (
    Action,
    Behaviour,
    Finish,
    Halt,
    Input,
    Measure,
    Move,
    Send,
    Start,
)
from swarm.motion.commands import MotionDone, MotionReport, MotionStatus
from swarm.protocol.events import CommandResult, Completed, Delivered, Failed
from swarm.protocol.message import Kind
from swarm.rssi.readings import Window, WindowResult, WindowStatus

__all__ = ["EXAMPLES", "STALE_CAP", "Adversary"]

T = TypeVar("T")

STALE_CAP = 25
EXAMPLES = min(settings.default.max_examples, 150)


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
