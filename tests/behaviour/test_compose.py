"""Parts: a behaviour inside another, its tags scoped, its finish kept for the composite."""

from __future__ import annotations

import enum
from collections.abc import Sequence

import pytest

from swarm.behaviour.compose import Part, Scoped
from swarm.behaviour.io import (
    Action,
    Beacons,
    Finish,
    Halt,
    Input,
    Measure,
    Move,
    Report,
    ReportKind,
    Send,
    Start,
)
from swarm.behaviour.paper import PaperAscent
from swarm.errors import UsageError
from swarm.motion.commands import MotionDone, MotionReport, MotionStatus, Turn
from swarm.protocol.events import CommandResult, Completed, Delivered
from swarm.protocol.message import Kind
from swarm.rssi.readings import Window, WindowResult, WindowStatus


class _State(enum.Enum):
    ON = "on"


class Echo:
    """A core that records its inputs and answers each with the actions it is told to."""

    name = "echo"

    def __init__(self, *replies: Sequence[Action]) -> None:
        self.replies = list(replies)
        self.heard: list[Input] = []
        self.finished = False

    @property
    def state(self) -> enum.Enum:
        return _State.ON

    def handle(self, item: Input, *, now: float) -> Sequence[Action]:
        self.heard.append(item)
        out = self.replies.pop(0) if self.replies else []
        self.finished = self.finished or any(isinstance(a, Finish) for a in out)
        return out

    def handle_timer(self, *, now: float) -> Sequence[Action]:
        return []

    def next_deadline(self) -> float | None:
        return 5.0


def window(tag: object) -> WindowResult:
    return WindowResult(tag, Window(1, 30, WindowStatus.COMPLETE, (-50,) * 30, (0.0,) * 30, 0.0))


def done(tag: object) -> MotionDone:
    report = MotionReport(1, Turn(1.0), MotionStatus.DONE, 0.0, 1.0, 1.0, 1.0)
    return MotionDone(tag, report)


def test_tagged_actions_leave_scoped_and_the_rest_unchanged() -> None:
    actions: list[Action] = [
        Measure("w", 1),
        Move("m", Turn(1.0)),
        Send("s", 2, Kind.ARRIVAL),
        Halt(),
        Beacons(on=True),
        Report.of(ReportKind.NOTE, x=1),
    ]
    part = Part("a", Echo(actions))
    out = part.start(now=0.0)
    assert out == [
        Measure(Scoped("a", "w"), 1),
        Move(Scoped("a", "m"), Turn(1.0)),
        Send(Scoped("a", "s"), 2, Kind.ARRIVAL),
        Halt(),
        Beacons(on=True),
        Report.of(ReportKind.NOTE, x=1),
    ]


def test_answers_come_back_unscoped_and_only_to_their_part() -> None:
    echo_a, echo_b = Echo([]), Echo([])
    a, b = Part("a", echo_a), Part("b", echo_b)
    a.start(now=0.0)
    b.start(now=0.0)
    answers: list[Input] = [
        window(Scoped("a", "w")),
        done(Scoped("a", "m")),
        CommandResult(Scoped("a", "s"), Completed(2, Kind.ARRIVAL, 1)),
    ]
    for answer in answers:
        assert a.owns(answer)
        assert a.wants(answer)
        assert not b.wants(answer)
        a.handle(answer, now=1.0)
        with pytest.raises(UsageError, match="not waiting"):
            b.handle(answer, now=1.0)
    assert echo_a.heard[1:] == [
        window("w"),
        done("m"),
        CommandResult("s", Completed(2, Kind.ARRIVAL, 1)),
    ]
    assert echo_b.heard == [Start()]


def test_unscoped_answers_belong_to_no_part_and_events_to_any() -> None:
    part = Part("a", Echo())
    part.start(now=0.0)
    assert not part.wants(window("w"))
    assert not part.wants(window(Scoped("b", "w")))
    assert not part.wants(Start())
    assert part.wants(Delivered(3, Kind.ARRIVAL, b"", 1))


def test_a_part_s_finish_is_kept_not_passed_on() -> None:
    part = Part("a", Echo([Report.of(ReportKind.NOTE), Finish.of("arrived", x=1)]))
    assert part.start(now=0.0) == [Report.of(ReportKind.NOTE)]
    assert part.result == Finish.of("arrived", x=1)
    assert part.finished
    assert part.next_deadline() is None
    assert part.handle_timer(now=9.0) == []
    assert not part.wants(Delivered(3, Kind.ARRIVAL, b"", 1))


def test_a_part_that_acts_after_its_finish_is_a_usage_error() -> None:
    part = Part("a", Echo([Finish.of("x"), Halt()]))
    with pytest.raises(UsageError, match="after it finished"):
        part.start(now=0.0)


def test_a_part_starts_once_and_is_given_nothing_before() -> None:
    part = Part("a", Echo())
    assert part.next_deadline() is None
    assert not part.wants(Delivered(3, Kind.ARRIVAL, b"", 1))
    part.start(now=0.0)
    assert part.next_deadline() == 5.0
    with pytest.raises(UsageError, match="twice"):
        part.start(now=0.0)


def test_a_real_navigator_runs_as_a_part() -> None:
    part = Part("nav", PaperAscent(1))
    (survey,) = [a for a in part.start(now=0.0) if isinstance(a, Measure)]
    assert isinstance(survey.tag, Scoped)
    out = part.handle(window(survey.tag), now=1.5)  # a max of -50: not there yet
    assert [type(a) for a in out if not isinstance(a, Report)] == [Measure]
    assert not part.finished
