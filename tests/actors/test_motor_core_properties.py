"""The motor core under any sequence of requests, failures and waits (Hypothesis).

Whatever happens: the motors never run past the lease of the motion they run for, they
are stopped whenever no motion is running, every move is answered exactly once, and the
sampler hears "moving" before any duties and "at rest" only after a stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hypothesis import given
from hypothesis import strategies as st

from swarm.actors.motor import (
    Answer,
    Halt,
    MotorAction,
    MotorCore,
    MotorState,
    Move,
    NoteMotion,
    PortFailed,
    Renew,
    SetDuties,
    StopMotors,
)
from swarm.motion.calibration import Calibration
from swarm.motion.commands import Drive, Turn


@dataclass(frozen=True)
class Wait:
    seconds: float


motions = st.one_of(
    st.builds(lambda d: Drive(0.2, distance_m=d), st.floats(-1.0, 1.0)),
    st.builds(
        lambda d, a: Drive(0.2, distance_m=d, answer_after_s=a),
        st.floats(-1.0, 1.0),
        st.floats(0.0, 1.0),
    ),
    st.builds(lambda t: Drive(-0.1, duration_s=t), st.floats(0.0, 2.0)),
    st.builds(lambda a: Turn(a), st.floats(-3.0, 3.0)),
)
ops = st.one_of(
    st.builds(
        lambda m, lease, tag: ("move", m, lease, tag),
        motions,
        st.floats(0.05, 1.0),
        st.integers(0, 3),
    ),
    st.builds(lambda tag: ("renew", tag), st.integers(0, 3)),
    st.just(("halt",)),
    st.just(("fail",)),
    st.builds(Wait, st.floats(0.0, 1.5)),
)


class Checker:
    def __init__(self) -> None:
        self.core = MotorCore(Calibration(), refresh_s=0.1, settle_s=0.3)
        self.now = 0.0
        self.asked = 0
        self.answered: list[int] = []
        self.running = False  # the last motor action was SetDuties
        self.moving_notice = False
        self.lease_until = -math.inf
        self.lease_s = 0.0
        self.tag: int | None = None

    def apply(self, actions: list[MotorAction]) -> None:
        for action in actions:
            if isinstance(action, SetDuties):
                assert self.moving_notice, "duties before the sampler heard of motion"
                self.running = True
            elif isinstance(action, StopMotors):
                self.running = False
            elif isinstance(action, NoteMotion):
                if action.notice.stationary:
                    assert not self.running, "at rest while the motors run"
                self.moving_notice = not action.notice.stationary
            elif isinstance(action, Answer):
                self.answered.append(action.done.tag)  # type: ignore[arg-type]
        self.check()

    def check(self) -> None:
        if self.running:
            assert self.core.state is MotorState.RUNNING
            assert self.now <= self.lease_until + 1e-9, "driving without a lease"
        else:
            assert self.core.state is not MotorState.RUNNING

    def wait(self, seconds: float) -> None:
        end = self.now + seconds
        while (deadline := self.core.next_deadline()) is not None and deadline <= end:
            self.now = max(self.now, deadline)
            self.apply(self.core.handle_timer(now=self.now))
        self.now = end
        self.check()

    def step(self, op: object) -> None:
        if isinstance(op, Wait):
            self.wait(op.seconds)
            return
        assert isinstance(op, tuple)
        if op[0] == "move":
            _, motion, lease, _tag = op
            self.asked += 1
            self.tag, self.lease_s = self.asked, lease
            self.lease_until = self.now + lease
            self.apply(self.core.handle(Move(motion, lease, self.asked), now=self.now))
        elif op[0] == "renew":
            tag = self.tag if op[1] == 0 else -op[1]
            if tag == self.tag and self.core.state is MotorState.RUNNING:
                self.lease_until = self.now + self.lease_s
            self.apply(self.core.handle(Renew(tag), now=self.now))
        elif op[0] == "halt":
            self.apply(self.core.handle(Halt(), now=self.now))
        else:
            self.apply(self.core.handle(PortFailed("lost"), now=self.now))


@given(st.lists(ops, max_size=40))
def test_any_sequence_keeps_the_lease_and_answers_every_move_once(steps: list[object]) -> None:
    checker = Checker()
    for op in steps:
        checker.step(op)
    checker.wait(30.0)  # nothing more is asked: everything ends
    assert sorted(checker.answered) == list(range(1, checker.asked + 1))
    assert not checker.running
    assert not checker.moving_notice
    assert checker.core.state is MotorState.IDLE
