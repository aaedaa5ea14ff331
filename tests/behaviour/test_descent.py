"""Our descent, rule by rule (driven by hand), and whole runs in the toy world."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Hashable, Sequence

import numpy as np
import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.descent import DescentState, OurDescent, make_descent
from swarm.behaviour.descent_config import DescentConfig
from swarm.behaviour.descent_fit import Trace, choose_turn, leg_positions, local_fit
from swarm.behaviour.io import Action, Finish, Halt, Measure, Move, Report, Start
from swarm.behaviour.paper import PaperDescent
from swarm.errors import UsageError
from swarm.motion.commands import Drive, MotionDone, MotionReport, MotionStatus, Turn
from swarm.motion.odometry import ORIGIN
from swarm.rssi.readings import Window, WindowResult, WindowStatus
from tests.helpers.behaviour import FakeWorld, PathLossField, Pose

REF = 1
Level = Callable[[int, float], float]
"""The RSSI a sender gives at a share (0..1) of the leg."""


class Hand:
    """Our descent, answered by hand: checks at rest, legs with readings along them."""

    def __init__(self, core: OurDescent) -> None:
        self.core = core
        self.now = 0.0
        self.windows: dict[Hashable, Measure] = {}
        self.move: Move | None = None
        self.out: list[Action] = []

    def take(self, actions: Sequence[Action]) -> list[Action]:
        self.out += actions
        for a in actions:
            if isinstance(a, Measure):
                self.windows[a.tag] = a
            elif isinstance(a, Move):
                assert self.move is None
                self.move = a
        return [a for a in actions if not isinstance(a, Report)]

    def start(self) -> list[Action]:
        return self.take(self.core.handle(Start(), now=self.now))

    def check(self, level: int, n: int = 30) -> list[Action]:
        (tag,) = [t for t, m in self.windows.items() if m.count is not None]
        m = self.windows.pop(tag)
        self.now += 3.0
        times = tuple(self.now - 0.1 * i for i in reversed(range(n)))
        window = Window(m.sender, m.count, WindowStatus.COMPLETE, (level,) * n, times, 0.0)
        return self.take(self.core.handle(WindowResult(tag, window), now=self.now))

    def motion(
        self, status: MotionStatus = MotionStatus.DONE, fraction: float = 1.0
    ) -> list[Action]:
        move = self.move
        assert move is not None
        self.move = None
        start = self.now
        self.now += move.motion.planned_s
        report = MotionReport(1, move.motion, status, start, self.now, self.now, fraction)
        return self.take(self.core.handle(MotionDone(move.tag, report), now=self.now))

    def leg(self, level: Level, status: MotionStatus = MotionStatus.DONE) -> list[Action]:
        """The motion, then every leg window with a reading each 0.05 s along it."""
        assert self.move is not None
        assert isinstance(self.move.motion, Drive)
        t0, planned = self.now, self.move.motion.planned_s
        out = self.motion(status)
        for tag, m in list(self.windows.items()):
            if m.count is not None:
                continue
            del self.windows[tag]
            assert m.duration_s is not None
            assert m.include_moving
            times = [t0 + 0.05 * (i + 1) for i in range(int(m.duration_s / 0.05))]
            values = tuple(round(level(m.sender, min(1.0, (t - t0) / planned))) for t in times)
            w = Window(m.sender, None, WindowStatus.COMPLETE, values, tuple(times), t0)
            out += self.take(self.core.handle(WindowResult(tag, w), now=self.now))
        return out

    def timer(self) -> list[Action]:
        deadline = self.core.next_deadline()
        assert deadline is not None
        self.now = max(self.now, deadline)
        return self.take(self.core.handle_timer(now=self.now))


def ramp(start_dbm: float, per_leg_db: float) -> Callable[[int], Level]:
    """Leg k falls from ``start - k * per_leg`` by ``per_leg`` along the leg."""

    def leg(k: int) -> Level:
        return lambda sender, share: start_dbm - per_leg_db * (k + share)

    return leg


def started(**config: object) -> Hand:
    h = Hand(OurDescent(REF, config=dataclasses.replace(DescentConfig(), **config)))  # type: ignore[arg-type]
    h.start()
    return h


def driving(level: int = -50, **config: object) -> Hand:
    h = started(**config)
    h.check(level)
    return h


def test_it_starts_with_a_check_of_the_reference_at_rest() -> None:
    h = Hand(OurDescent(REF, [REF, 2]))
    (m,) = h.start()
    assert isinstance(m, Measure)
    assert (m.sender, m.count, m.include_moving) == (REF, 30, False)


def test_a_heard_reference_starts_a_leg_with_moving_windows_of_every_sender() -> None:
    h = Hand(OurDescent(REF, [REF, 2]))
    h.start()
    move, *windows = h.check(-50)
    assert isinstance(move, Move)
    assert move.motion == Drive(0.2, distance_m=0.5)
    assert {m.sender for m in windows if isinstance(m, Measure)} == {REF, 2}
    for m in windows:
        assert isinstance(m, Measure)
        assert m.count is None
        assert m.include_moving
        assert m.duration_s == pytest.approx(move.motion.planned_s + 0.4)


def test_already_at_the_stop_level_it_does_not_move() -> None:
    (finish,) = started().check(-75)
    assert isinstance(finish, Finish)
    assert finish.outcome == "spread"
    (finish,) = started().check(-79)
    assert isinstance(finish, Finish)
    assert finish.outcome == "weak_link"


def test_an_unheard_reference_is_lost_after_its_window_budget() -> None:
    h = started(max_failed_windows=2)
    for _ in range(2):
        (again,) = h.check(-50, n=3)
        assert isinstance(again, Measure)
    (finish,) = h.check(-50, n=3)
    assert isinstance(finish, Finish)
    assert finish.outcome == "lost_reference"


def test_an_unanswered_check_counts_as_failed_and_is_asked_again() -> None:
    h = started()
    (again,) = [a for a in h.timer() if not isinstance(a, Report)]
    assert isinstance(again, Measure)
    assert again.sender == REF


def test_falling_readings_keep_the_heading() -> None:
    h = driving()
    legs = ramp(-50, 3)
    for k in range(3):
        actions = h.leg(legs(k))
        moves = [a for a in actions if isinstance(a, Move)]
        assert len(moves) == 1, actions
        assert isinstance(moves[0].motion, Drive), actions
    assert h.core.state is DescentState.DRIVING
    assert h.core.pose.x_m == pytest.approx(1.5)


def test_rising_readings_along_one_line_turn_a_right_angle() -> None:
    h = driving()
    h.leg(lambda sender, share: -60 + 4 * share)
    h.leg(lambda sender, share: -56 + 4 * share)
    (turn,) = [a for a in h.out if isinstance(a, Move) and isinstance(a.motion, Turn)]
    assert isinstance(turn.motion, Turn)
    assert turn.motion.angle_rad == pytest.approx(math.pi / 2)


def test_it_stops_at_the_margin_level_and_confirms_it_at_rest() -> None:
    h = driving()
    legs = ramp(-60, 4)
    k = 0
    while h.core.state is DescentState.DRIVING:
        h.leg(legs(k))
        k += 1
    assert h.core.state is DescentState.CHECKING
    assert h.core.link is not None
    assert h.core.link.level_dbm <= -74 < h.core.link.level_dbm + 4 + 1
    (finish,) = h.check(-76)
    assert isinstance(finish, Finish)
    assert finish.outcome == "spread"


def test_a_failed_check_nudges_back_then_finishes_weak_link() -> None:
    h = driving(max_nudges=2)
    legs = ramp(-60, 4)
    k = 0
    while h.core.state is DescentState.DRIVING:
        h.leg(legs(k))
        k += 1
    for _ in range(2):
        (back,) = h.check(-79)
        assert isinstance(back, Move)
        assert isinstance(back.motion, Drive)
        assert back.motion.planned_m == pytest.approx(-0.15)
        (check,) = h.motion()
        assert isinstance(check, Measure)
        assert check.count == 30
    (finish,) = h.check(-79)
    assert isinstance(finish, Finish)
    assert finish.outcome == "weak_link"


def test_past_the_floor_it_backs_the_whole_leg() -> None:
    h = driving()
    h.leg(lambda sender, share: -70 - 2 * share)
    assert h.core.state is DescentState.DRIVING
    actions = h.leg(lambda sender, share: -72 - 20 * share)
    (back,) = [a for a in actions if isinstance(a, Move)]
    assert isinstance(back.motion, Drive)
    assert back.motion.planned_m == pytest.approx(-0.5)
    assert h.core.state is DescentState.BACKING
    (check,) = h.motion()
    assert isinstance(check, Measure)
    assert check.count == 30


def test_blind_legs_go_back_and_check() -> None:
    h = driving(max_blind_legs=2)
    for _ in range(2):  # the leg windows bring nothing: their deadline passes
        assert h.core.state is DescentState.DRIVING
        h.motion()
        h.windows.clear()
        h.timer()
    assert h.core.state is DescentState.BACKING
    (check,) = h.motion()
    assert isinstance(check, Measure)
    (finish,) = h.check(-60)
    assert isinstance(finish, Finish)
    assert finish.outcome == "stalled"


def test_flat_legs_stall_and_stop_where_it_is() -> None:
    h = driving(max_stalled_legs=3)
    flat: Level = lambda sender, share: -60.0  # noqa: E731
    while h.core.state in (DescentState.DRIVING, DescentState.TURNING):
        if h.core.state is DescentState.TURNING:
            h.motion()
        else:
            h.leg(flat)
        assert h.core.legs < 10
    assert h.core.state is DescentState.CHECKING
    (finish,) = h.check(-60)
    assert isinstance(finish, Finish)
    assert finish.outcome == "stalled"


def test_motion_faults_count_and_end_in_gave_up() -> None:
    h = driving(max_motion_faults=1)
    legs = ramp(-50, 3)
    h.leg(legs(0), MotionStatus.LEASE_EXPIRED)
    assert h.core.faults == 1
    assert h.core.state is DescentState.DRIVING
    actions = h.leg(legs(1), MotionStatus.FAILED)
    (finish,) = [a for a in actions if isinstance(a, Finish)]
    assert finish.outcome == "gave_up"
    assert "motion failed" in str(finish.detail)


def test_an_overrun_is_halted_and_the_next_leg_follows_its_answer() -> None:
    h = driving()
    h.now += 0.5
    actions = [a for a in h.timer() if not isinstance(a, Report | Measure)]
    assert actions == []  # the leg windows expire first; the motion is still in time
    (halt,) = [a for a in h.timer() if not isinstance(a, Report)]
    assert isinstance(halt, Halt)
    assert h.core.state is DescentState.HALTING
    move, *_ = h.motion(MotionStatus.STOPPED, 0.3)
    assert isinstance(move, Move)
    assert isinstance(move.motion, Drive)
    assert h.core.faults == 1
    assert h.core.pose.x_m == pytest.approx(0.15)


def test_an_unanswered_halt_gives_up() -> None:
    h = driving()
    h.timer()
    h.timer()
    (finish,) = [a for a in h.timer() if not isinstance(a, Report)]
    assert isinstance(finish, Finish)
    assert "halt" in str(finish.detail)


def test_config_is_checked() -> None:
    with pytest.raises(UsageError, match="leg_m"):
        DescentConfig(leg_m=0)
    with pytest.raises(UsageError, match="confirm_db"):
        DescentConfig(margin_db=2, confirm_db=3)
    with pytest.raises(UsageError, match="max_legs"):
        DescentConfig(max_legs=0)
    with pytest.raises(UsageError, match="link_dbm"):
        DescentConfig(link_dbm=math.nan)
    with pytest.raises(UsageError, match="distinct"):
        OurDescent(1, [2, 2])


def test_the_factory_picks_the_algorithm() -> None:
    paper = make_descent(Algorithm.PAPER, reference=1, neighbours=[1, 2], link_dbm=-70)
    assert isinstance(paper, PaperDescent)
    assert paper.neighbours == (1, 2)
    ours = make_descent(Algorithm.OURS, reference=1, link_dbm=-70)
    assert isinstance(ours, OurDescent)
    assert ours.neighbours == (1,)
    assert ours.config.stop_dbm == -64


# The estimates.


def test_leg_positions_follow_the_share_of_the_motion_that_ran() -> None:
    drive = Drive(0.2, distance_m=1.0)
    report = MotionReport(1, drive, MotionStatus.STOPPED, 10.0, 12.5, 12.6, 0.5)
    start = dataclasses.replace(ORIGIN, heading_rad=math.pi / 2)
    xs, ys = leg_positions([9.0, 11.25, 12.5, 13.0], report, start)
    assert np.allclose(xs, 0.0, atol=1e-12)
    assert np.allclose(ys, [0.0, 0.25, 0.5, 0.5])


def test_the_local_fit_finds_level_and_gradient_despite_deep_fades() -> None:
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-0.5, 0.5, 300), rng.uniform(-0.5, 0.5, 300)
    rssi = -70 - 4 * x + 2 * y + rng.normal(0, 1.5, 300)
    rssi[::10] -= 18  # a deep fade in one reading of ten
    trace = Trace(1000)
    trace.add(x, y, list(np.round(rssi).astype(int)))
    fit = local_fit(trace, (0.0, 0.0), 0.6, 30)
    assert fit is not None
    assert not fit.on_a_line
    assert fit.level_dbm == pytest.approx(-70, abs=0.6)
    assert fit.gradient_db_m == pytest.approx((-4, 2), abs=0.8)
    assert local_fit(trace, (5.0, 5.0), 0.6, 30) is None


def test_readings_on_a_line_give_no_gradient_across_it() -> None:
    x = np.linspace(-0.5, 0, 60)
    trace = Trace(1000)
    trace.add(x, np.zeros(60), [round(-60 - 5 * v) for v in x])
    fit = local_fit(trace, (0.0, 0.0), 0.6, 30)
    assert fit is not None
    assert fit.on_a_line
    assert fit.gradient_db_m[1] == pytest.approx(0.0, abs=1e-9)
    assert choose_turn(fit, 0.0, -0.5, left=False) is None  # going down it
    assert choose_turn(fit, math.pi, -0.5, left=False) == pytest.approx(-math.pi / 2)


# Whole runs in the toy world.

FIELD = PathLossField(ref_dbm=-50, exponent=4.0, noise_db=3.0, ripple_db=4.0)
"""-74 dBm (the default stop level) at 4.0 m, -80 dBm at 5.6 m."""


@pytest.mark.parametrize("seed", range(5))
def test_it_stops_near_the_margin_level_and_not_beyond_the_floor(seed: int) -> None:
    world = FakeWorld(
        seed=seed, senders={REF: (0.0, 0.0)}, pose=Pose(0.4, 0.0, 1.3 * seed), field_=FIELD
    )
    finish = world.run(OurDescent(REF))
    level = FIELD.mean_dbm(world.distance_m(REF))
    assert finish.outcome == "spread", finish
    assert -77.0 <= level <= -71.0, (level, finish)


def test_its_final_link_estimate_is_of_where_it_stopped_even_after_backing_up() -> None:
    """Regression: after backing off past the floor, Finish gave the estimate at the end of
    the last leg, before the back-up (here, with 2 m legs that overshoot the floor, seeds 1
    and 4 reported -81.4 and -82.4 dBm where the mean was -74.6 and -74.9)."""
    long_legs = DescentConfig(leg_m=2.0)
    for seed in range(8):
        world = FakeWorld(
            seed=seed, senders={REF: (0.0, 0.0)}, pose=Pose(0.4, 0.0, 1.3 * seed), field_=FIELD
        )
        finish = world.run(OurDescent(REF, config=long_legs))
        estimate = dict(finish.detail).get("link_estimate_dbm")
        assert isinstance(estimate, float)
        assert abs(estimate - FIELD.mean_dbm(world.distance_m(REF))) < 4.0, (seed, finish)


def test_with_two_neighbours_it_leaves_both_behind() -> None:
    senders = {REF: (0.0, 0.0), 2: (0.0, 1.0)}
    world = FakeWorld(seed=7, senders=senders, pose=Pose(0.3, 0.5, 0.0), field_=FIELD)
    finish = world.run(OurDescent(REF, [REF, 2]))
    assert finish.outcome == "spread"
    assert min(world.distance_m(REF), world.distance_m(2)) > 3.0
    assert FIELD.mean_dbm(world.distance_m(REF)) >= -80.0


def test_held_by_walls_it_stalls_within_its_budget() -> None:
    world = FakeWorld(
        seed=2, senders={REF: (0.0, 0.0)}, pose=Pose(0.3, 0.0, 0.0), field_=FIELD, arena_m=1.5
    )
    core = OurDescent(REF)
    finish = world.run(core, until_s=3600)
    assert finish.outcome == "stalled", finish
    assert core.legs <= core.config.max_legs


def test_a_silent_reference_is_lost_not_waited_for() -> None:
    world = FakeWorld(
        seed=1, senders={REF: (0.0, 0.0)}, pose=Pose(0.4, 0.0, 0.0), silent=frozenset({REF})
    )
    assert world.run(OurDescent(REF)).outcome == "lost_reference"
