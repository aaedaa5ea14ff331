"""Our ascent, decision by decision and in whole runs of the toy world."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.io import Finish, Halt, Measure, Move, Report, ReportKind, Start
from swarm.behaviour.navigators import ascent_approach, ascent_navigator, beacon_period_s
from swarm.behaviour.ours import OURS_CONFIG, OursAscent, OursState, ours_ascent
from swarm.behaviour.paper import PaperAscent
from swarm.errors import UsageError
from swarm.motion.commands import Drive, MotionDone, MotionReport, MotionStatus, Turn
from swarm.rssi.readings import Window, WindowResult, WindowStatus
from tests.helpers.behaviour import FakeWorld, PathLossField, Pose

TARGET = 1
TOY = dataclasses.replace(OURS_CONFIG, motor_lag_s=0.0, reading_latency_s=0.0)
"""The toy world's motors have no lag and its readings no latency."""


def ascent(**change: object) -> OursAscent:
    return ours_ascent(TARGET, 5, config=dataclasses.replace(TOY, **change))  # type: ignore[arg-type]


class Walk:
    """Answers our ascent by hand: spins with a cos2 pattern toward ``bearing_rad``."""

    def __init__(self, core: OursAscent) -> None:
        self.core = core
        self.now = 0.0
        self.move: Move | None = None
        self.measure: Measure | None = None
        self.out: list[object] = []

    def take(self, actions: list[object]) -> list[object]:
        for a in actions:
            if isinstance(a, Move):
                assert self.move is None, "a Move while another is unanswered"
                self.move = a
            elif isinstance(a, Measure):
                self.measure = a
        self.out += actions
        return [a for a in actions if not isinstance(a, Report)]

    def start(self) -> list[object]:
        return self.take(list(self.core.handle(Start(), now=self.now)))

    def finish_motion(self, status: MotionStatus = MotionStatus.DONE) -> list[object]:
        move = self.move
        assert move is not None
        self.move = None
        started = self.now
        self.now += move.motion.planned_s
        fraction = 1.0 if status is MotionStatus.DONE else 0.5
        report = MotionReport(1, move.motion, status, started, self.now, self.now + 0.4, fraction)
        self.now += 0.4
        return self.take(list(self.core.handle(MotionDone(move.tag, report), now=self.now)))

    def window(self, bearing_rad: float | None, *, n: int = 50) -> list[object]:
        m = self.measure
        assert m is not None
        assert m.duration_s is not None
        self.measure = None
        assert self.move is not None
        turn = self.move.motion
        assert isinstance(turn, Turn)
        t0 = self.now
        times = t0 + np.linspace(0.0, turn.planned_s, n)
        heading = turn.angle_rad * (times - t0) / turn.planned_s
        rng = np.random.default_rng(n)
        level = -60.0 + rng.normal(0.0, 0.5, n)
        if bearing_rad is not None:
            level = level - 6.0 * np.sin(bearing_rad - heading) ** 2
        readings = tuple(round(v) for v in level)
        window = Window(TARGET, None, WindowStatus.COMPLETE, readings, tuple(times), t0)
        return self.take(list(self.core.handle(WindowResult(m.tag, window), now=self.now)))

    def spin(self, bearing_rad: float | None) -> list[object]:
        """The window first (it ends before the motion's answer), then the motion."""
        self.window(bearing_rad)
        return self.finish_motion()

    def timer(self) -> list[object]:
        deadline = self.core.next_deadline()
        assert deadline is not None
        self.now = max(self.now, deadline)
        return self.take(list(self.core.handle_timer(now=self.now)))


def test_it_starts_with_a_spin_and_a_window_that_covers_it() -> None:
    walk = Walk(ascent())
    move, measure = walk.start()
    assert isinstance(move, Move)
    assert isinstance(measure, Measure)
    assert move.motion == Turn(math.pi, 6.0, answer_after_s=0.15)
    assert measure.sender == TARGET
    assert measure.count is None
    assert measure.include_moving
    assert measure.duration_s == pytest.approx(math.pi / 6 + 0.2)
    assert walk.core.state is OursState.SPINNING
    assert walk.core.next_deadline() == pytest.approx(math.pi / 6 + 5.0)


def test_a_spin_waits_for_both_its_window_and_its_motion() -> None:
    walk = Walk(ascent())
    walk.start()
    assert walk.window(0.5) == []
    assert walk.core.state is OursState.SPINNING
    after = walk.finish_motion()
    assert walk.core.state is not OursState.SPINNING or isinstance(after[0], Move)
    estimates = [a for a in walk.out if isinstance(a, Report) and a.kind is ReportKind.ESTIMATE]
    assert len(estimates) == 1
    assert estimates[0].get("readings") == 50


def test_the_first_bearing_asks_for_a_sideways_step_and_spins_alternate() -> None:
    """One axis leaves front and back alike: a step across the line of sight."""
    walk = Walk(ascent())
    walk.start()
    (move,) = walk.spin(0.0)
    assert isinstance(move, Move)
    assert isinstance(move.motion, Turn)
    assert abs(abs(move.motion.angle_rad) - math.pi / 2) < 0.3  # across the line of sight
    assert walk.core.state is OursState.TURNING
    (drive,) = walk.finish_motion()
    assert isinstance(drive, Move)
    assert isinstance(drive.motion, Drive)
    assert walk.core.state is OursState.DRIVING
    spin, _ = walk.finish_motion()
    assert isinstance(spin, Move)
    assert spin.motion == Turn(-math.pi, 6.0, answer_after_s=0.15)


def test_a_spin_without_a_pattern_is_blind_and_blindness_has_a_budget() -> None:
    walk = Walk(ascent(max_blind_spins=3))
    walk.start()
    for _ in range(2):
        assert isinstance(walk.spin(None)[0], Move)
        assert walk.core.blind >= 1
    walk.spin(None)
    finish = walk.out[-1]
    assert isinstance(finish, Finish)
    assert finish.outcome == "gave_up"
    assert "no bearing in 3 spins" in str(dict(finish.detail)["reason"])
    assert walk.core.next_deadline() is None


def test_a_lost_window_is_a_blind_spin() -> None:
    walk = Walk(ascent())
    walk.start()
    assert walk.finish_motion() == []  # the spin is done; its window not yet in
    actions = walk.timer()  # the window's end plus its margin: lost
    assert isinstance(actions[0], Move)
    assert walk.core.blind == 1


@pytest.mark.parametrize(
    "status",
    [MotionStatus.STOPPED, MotionStatus.PREEMPTED, MotionStatus.LEASE_EXPIRED, MotionStatus.FAILED],
)
def test_a_motion_fault_spins_again_where_it_now_is_until_the_budget(status: MotionStatus) -> None:
    walk = Walk(ascent(max_motion_faults=2))
    walk.start()
    for faults in (1, 2):
        move, _ = walk.finish_motion(status)
        assert isinstance(move, Move)
        assert isinstance(move.motion, Turn)
        assert walk.core.faults == faults
        assert walk.core.state is OursState.SPINNING
    walk.finish_motion(status)
    finish = walk.out[-1]
    assert isinstance(finish, Finish)
    assert finish.outcome == "gave_up"
    assert status.value in str(dict(finish.detail)["reason"])


def test_a_half_spin_moves_the_dead_reckoning_by_the_half() -> None:
    walk = Walk(ascent())
    walk.start()
    walk.finish_motion(MotionStatus.STOPPED)
    assert walk.core.pose.heading_rad == pytest.approx(math.pi / 2)


def test_an_overrun_is_halted_and_an_unanswered_halt_gives_up() -> None:
    walk = Walk(ascent())
    walk.start()
    walk.window(0.3)
    assert walk.timer() == [Halt()]
    assert walk.core.state is OursState.HALTING
    (finish,) = walk.timer()
    assert isinstance(finish, Finish)
    assert "did not answer a halt" in str(dict(finish.detail))


def test_a_halted_motion_that_answers_is_a_fault_and_it_spins_again() -> None:
    walk = Walk(ascent())
    walk.start()
    assert walk.timer() == [Halt()]  # the motion overran (before the window is lost)
    assert walk.core.state is OursState.HALTING
    move, _ = walk.finish_motion(MotionStatus.STOPPED)
    assert isinstance(move, Move)
    assert walk.core.faults == 1


def test_stale_answers_change_nothing() -> None:
    walk = Walk(ascent())
    walk.start()
    assert walk.measure is not None
    old = WindowResult(("spin", 99), Window(TARGET, None, WindowStatus.COMPLETE, (), (), 0.0))
    assert walk.core.handle(old, now=1.0) == []
    assert walk.core.handle(Start(), now=1.0) == []


def test_it_needs_a_generator() -> None:
    with pytest.raises(UsageError):
        OursAscent(TARGET, rng=5, config=TOY)  # type: ignore[arg-type]


def test_the_factories_pick_by_algorithm() -> None:
    assert isinstance(ascent_navigator(Algorithm.OURS, TARGET, seed=1), OursAscent)
    assert isinstance(ascent_navigator(Algorithm.PAPER, TARGET), PaperAscent)
    assert beacon_period_s(Algorithm.OURS) == 0.01
    assert beacon_period_s(Algorithm.PAPER) == 0.1
    assert ascent_approach(Algorithm.OURS, TARGET, seed=1).nav.core.name == "ours_ascent"


# Whole runs in the toy world.


def world(distance_m: float, seed: int, null_db: float = 6.0) -> FakeWorld:
    return FakeWorld(
        seed=seed,
        senders={TARGET: (distance_m, 0.0)},
        pose=Pose(0.0, 0.0, 0.7 * seed),
        field_=PathLossField(antenna_null_db=null_db),
        reading_period_s=0.01,
    )


@pytest.mark.parametrize(("distance_m", "seed"), [(1.0, 1), (1.0, 2), (2.5, 3)])
def test_it_arrives_in_the_toy_world(distance_m: float, seed: int) -> None:
    w = world(distance_m, seed)
    core = ours_ascent(TARGET, seed, config=TOY)
    finish = w.run(core, until_s=300.0)
    assert finish.outcome == "arrived"
    assert w.distance_m(TARGET) < 0.3
    assert any(isinstance(r, Report) and r.kind is ReportKind.ARRIVED for r in w.reports)
    estimates = [r for r in w.reports if r.kind is ReportKind.ESTIMATE]
    assert estimates  # the last estimate, in the odometry frame, is near the truth
    start = Pose(0.0, 0.0, 0.7 * seed)
    x, y = float(estimates[-1].get("target_x_m")), float(estimates[-1].get("target_y_m"))  # type: ignore[arg-type]
    c, s = math.cos(start.heading_rad), math.sin(start.heading_rad)
    assert math.hypot(c * x - s * y - distance_m, s * x + c * y) < 0.15


def test_a_silent_target_is_given_up_on_without_leaving_the_spot() -> None:
    w = world(1.0, 1)
    w.silent = frozenset({TARGET})
    finish = w.run(ours_ascent(TARGET, 1, config=TOY), until_s=300.0)
    assert finish.outcome == "gave_up"
    assert all(isinstance(m.motion, Turn) for m in w.of_type(Move))  # type: ignore[attr-defined]


def test_with_no_antenna_pattern_it_does_not_claim_a_false_arrival() -> None:
    """The method's dependency: no null, no bearing. It gives up, or happens to arrive."""
    for seed in (1, 2):
        w = world(1.0, seed, null_db=0.0)
        finish = w.run(ours_ascent(TARGET, seed, config=TOY), until_s=2000.0)
        assert finish.outcome == "gave_up" or w.distance_m(TARGET) < 0.3
