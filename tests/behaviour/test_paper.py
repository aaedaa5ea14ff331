"""The paper's gradient ascent and descent follow the authors' code, rule by rule.

Each test drives a navigator by hand (:class:`tests.helpers.behaviour.Script`) through
one rule of ``GAscent_beta.py`` / ``GDscent_multiBot.py`` (docs/hardware.md §4.4, §4.5),
then a few whole runs in the toy world (:class:`tests.helpers.behaviour.FakeWorld`)
check that the routine converges where the RSSI field is clean.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import pytest

from swarm.behaviour.io import Finish, Halt, Measure, Move, Report, ReportKind
from swarm.behaviour.measure import WindowPolicy
from swarm.behaviour.paper import (
    ASCENT_CONFIG,
    DESCENT_CONFIG,
    PAPER_SPEED_M_S,
    PaperAscent,
    PaperConfig,
    PaperDescent,
    PaperState,
)
from swarm.errors import UsageError
from swarm.motion.calibration import Calibration
from swarm.motion.commands import Drive, MotionStatus, Turn
from tests.helpers.behaviour import FakeWorld, Pose, Script

TARGET = 7


def flat(max_dbm: int) -> list[int]:
    """A calm window of 30 whose maximum is ``max_dbm`` (std well under 4.4 dB)."""
    return [max_dbm - (i % 3) for i in range(30)]


def drive_of(actions: Sequence[object]) -> Drive:
    moves = [a for a in actions if isinstance(a, Move)]
    assert len(moves) == 1, actions
    motion = moves[0].motion
    assert isinstance(motion, Drive)
    return motion


def turn_of(actions: Sequence[object]) -> Turn:
    moves = [a for a in actions if isinstance(a, Move)]
    assert len(moves) == 1, actions
    motion = moves[0].motion
    assert isinstance(motion, Turn)
    return motion


def measures(actions: Sequence[object]) -> list[Measure]:
    return [a for a in actions if isinstance(a, Measure)]


def ascent(**config: object) -> Script[PaperAscent]:
    s = Script(PaperAscent(TARGET, config=dataclasses.replace(ASCENT_CONFIG, **config)))
    first = s.start()
    assert [(m.sender, m.count) for m in measures(first)] == [(TARGET, 30)]
    return s


def at_first_drive(reading: int = -60, **config: object) -> tuple[Script[PaperAscent], Drive]:
    """An ascent that surveyed ``reading``, measured it again and drove out."""
    s = ascent(**config)
    assert measures(s.window(flat(reading)))  # the survey; then the start of heading 0
    return s, drive_of(s.window(flat(reading)))


def heading_fails(s: Script[PaperAscent] | Script[PaperDescent], end: int) -> list[object]:
    """From a drive out: reach the end, read ``end`` (no better), back up; the next move."""
    assert measures(s.motion())
    back = drive_of(s.window(flat(end)))
    assert back.speed_m_s < 0
    return list(s.motion())


# --- the drive -------------------------------------------------------------------------


def test_the_drive_time_is_the_code_s() -> None:
    c = ASCENT_CONFIG
    assert c.drive_s(-60, 0) == pytest.approx((60 - 40) * 0.05 + 0.2)
    assert c.drive_s(-60, 1) == pytest.approx(1.2 + 0.3)
    assert c.drive_s(-38, 0) == pytest.approx(0.1)
    assert DESCENT_CONFIG.drive_s(-60, 0) == pytest.approx(1.4)  # GDscent_multiBot: + 0.4
    assert DESCENT_CONFIG.drive_s(-30, 0) == pytest.approx(DESCENT_CONFIG.min_drive_s)


def test_speed_and_turn_are_the_code_s_duties_on_the_nominal_robot() -> None:
    assert pytest.approx(Calibration().speed_at(0.21)) == PAPER_SPEED_M_S
    assert 0.13 < PAPER_SPEED_M_S < 0.15
    s, drive = at_first_drive()
    assert (drive.speed_m_s, drive.duration_s, drive.curvature_1_m) == (
        PAPER_SPEED_M_S,
        pytest.approx(1.2),
        0.0,
    )
    turn = turn_of(heading_fails(s, -60))
    assert turn.angle_rad == pytest.approx(math.pi / 2)  # left by default
    assert turn.planned_s == pytest.approx(0.55)


# --- the routine -----------------------------------------------------------------------


def test_a_first_reading_above_minus_38_is_an_arrival() -> None:
    s = ascent()
    out = s.window(flat(-37))
    assert out == [Finish.of("arrived", legs=0, rssi_dbm=-37.0, stage=0)]
    assert Report.of(ReportKind.ARRIVED, target=TARGET) in s.log
    assert s.core.finished
    assert s.core.next_deadline() is None


def test_minus_38_itself_is_no_arrival() -> None:
    s = ascent()
    assert measures(s.window(flat(-38)))


def test_every_reading_is_tested_for_arrival_the_end_included() -> None:
    s, _ = at_first_drive()
    s.motion()
    out = s.window(flat(-35))
    assert isinstance(out[-1], Finish)
    assert out[-1].outcome == "arrived"


def test_a_better_end_is_the_new_place_measured_again_with_a_shorter_drive() -> None:
    s, first = at_first_drive(-60)
    s.motion()
    out = s.window(flat(-55))
    assert measures(out)  # the code measures the start of the next routine anew
    assert not [a for a in out if isinstance(a, Move)]
    assert s.core.state is PaperState.MEASURING_START
    drive = drive_of(s.window(flat(-55)))
    assert first.duration_s == pytest.approx(1.2)
    assert drive.duration_s == pytest.approx((55 - 40) * 0.05 + 0.2)


def test_no_better_end_backs_up_the_same_time_then_turns_left() -> None:
    s, out_drive = at_first_drive(-60)
    s.motion()
    back = drive_of(s.window(flat(-60)))  # equal is no better
    assert back.speed_m_s == -out_drive.speed_m_s
    assert back.duration_s == out_drive.duration_s
    turn = turn_of(s.motion())
    assert turn.angle_rad > 0
    assert measures(s.motion())
    assert s.core.state is PaperState.MEASURING_START
    assert s.core.heading == 1


def test_four_headings_then_the_next_stage_cycling_0_1_0() -> None:
    s, drive = at_first_drive(-60)
    durations = [drive.duration_s]
    for _ in range(8):
        heading_fails(s, -60)  # ends with the turn left
        assert measures(s.motion())
        durations.append(drive_of(s.window(flat(-60))).duration_s)
    assert durations == pytest.approx([1.2] * 4 + [1.5] * 4 + [1.2])


def test_the_right_turn_refinement_of_gascent_beta() -> None:
    s, drive = at_first_drive(-60)
    heading_fails(s, -62)
    s.motion()  # the left turn
    s.window(flat(-60))  # heading 1 starts at -60
    turn = turn_of(heading_fails(s, -64))  # worse than the start, and than heading 0's end
    assert turn.angle_rad == pytest.approx(-math.pi / 2)
    forward = drive_of(s.motion())
    assert forward == drive
    assert measures(s.motion())
    assert (s.core.state, s.core.heading, s.core.stage) == (PaperState.MEASURING_START, 0, 0)


def test_no_refinement_when_the_end_beats_the_previous_heading_s_end() -> None:
    s, _ = at_first_drive(-60)
    heading_fails(s, -64)
    s.motion()
    s.window(flat(-60))
    assert turn_of(heading_fails(s, -62)).angle_rad > 0


def test_the_descent_has_the_refinement_off_as_in_its_code() -> None:
    s = Script(PaperDescent([TARGET]))
    s.start()
    s.window(flat(-45))
    s.window(flat(-45))
    heading_fails(s, -43)
    s.motion()
    s.window(flat(-45))
    assert turn_of(heading_fails(s, -41)).angle_rad > 0


# --- readings --------------------------------------------------------------------------


def test_a_high_spread_window_is_measured_again_and_the_calmer_one_counts() -> None:
    s = ascent()
    wild = [-50 if i % 2 else -65 for i in range(30)]  # std 7.5 dB, max -50
    again = measures(s.window(wild))
    assert [m.sender for m in again] == [TARGET]
    assert any(
        isinstance(r, Report) and r.kind is ReportKind.NOTE and r.get("distrusted") == TARGET
        for r in s.log
    )
    s.window(flat(-60))  # calm: its maximum is the reading
    assert s.core.reference_dbm == -60
    assert s.core.state is PaperState.MEASURING_START


def test_a_second_high_spread_window_is_used_if_it_spread_less() -> None:
    s = ascent()
    s.window([-50 if i % 2 else -65 for i in range(30)])
    s.window([-52 if i % 2 else -62 for i in range(30)])
    assert s.core.reference_dbm == -52


def test_distrust_can_be_turned_off() -> None:
    s = ascent(window=WindowPolicy(distrust_std_db=None))
    s.window([-50 if i % 2 else -65 for i in range(30)])
    assert s.core.reference_dbm == -50


def test_partial_windows_are_asked_again_then_it_gives_up() -> None:
    s = ascent(window=WindowPolicy(max_failed_windows=2))
    assert measures(s.window(flat(-60)[:5]))
    assert measures(s.window([]))
    out = s.window(flat(-60)[:29])
    assert len(out) == 1
    assert isinstance(out[0], Finish)
    assert out[0].outcome == "gave_up"
    assert "3 failed windows" in str(out[0].detail)


def test_a_window_has_the_sampler_s_timeout_and_a_deadline_after_it() -> None:
    s = ascent(window=WindowPolicy(timeout_s=10.0, answer_margin_s=2.0))
    (m,) = s.windows.values()
    assert m.timeout_s == 10.0
    assert s.core.next_deadline() == pytest.approx(12.0)
    assert s.core.handle_timer(now=11.9) == []
    assert s.core.next_deadline() == pytest.approx(12.0)


def test_a_lost_window_is_asked_again_and_its_late_answer_is_stale() -> None:
    s = ascent(window=WindowPolicy(timeout_s=10.0, answer_margin_s=2.0))
    (lost,) = s.windows.values()
    again = measures(s.timer())
    assert len(again) == 1
    assert again[0].tag != lost.tag
    assert s.core.next_deadline() == pytest.approx(24.0)
    state = s.core.state
    assert s.core.handle(s.result(lost, flat(-30)), now=s.now) == []
    assert s.core.state is state
    assert not s.core.finished


def test_readings_taken_while_moving_do_not_count() -> None:
    s = ascent()
    (m,) = s.windows.values()
    result = s.result(m, flat(-60))
    moving = dataclasses.replace(result.window, motions=(3,) * 10 + (None,) * 20)
    s.windows.clear()
    out = s.core.handle(dataclasses.replace(result, window=moving), now=1.0)
    assert measures(out)  # 20 at rest of 30: a failed window, asked again
    assert s.core.state is PaperState.SURVEYING


def test_the_descent_averages_each_neighbour_s_maximum_and_stops_below_minus_50() -> None:
    s = Script(PaperDescent([1, 2]))
    first = measures(s.start())
    assert sorted(m.sender for m in first) == [1, 2]  # asked side by side
    s.window({1: flat(-45), 2: flat(-52)})
    assert s.core.reference_dbm == pytest.approx(-48.5)
    out = s.window({1: flat(-49), 2: flat(-52)})
    assert isinstance(out[-1], Finish)
    assert out[-1].outcome == "spread"
    assert out[-1].detail == Finish.of("spread", legs=0, rssi_dbm=-50.5, stage=0).detail
    assert not [r for r in s.log if isinstance(r, Report) and r.kind is ReportKind.ARRIVED]


def test_the_descent_threshold_is_the_paper_s_minus_50_and_lower_is_better() -> None:
    d = PaperDescent([1])
    assert d.goal_dbm == -50.0
    s = Script(d)
    s.start()
    s.window(flat(-50))  # -50 itself has not spread
    drive_of(s.window(flat(-45)))
    s.motion()
    assert measures(s.window(flat(-48)))  # lower: the new place
    assert s.core.reference_dbm == -48


# --- faults and budgets ----------------------------------------------------------------


@pytest.mark.parametrize(
    "status",
    [
        MotionStatus.STOPPED,
        MotionStatus.PREEMPTED,
        MotionStatus.LEASE_EXPIRED,
        MotionStatus.FAILED,
    ],
)
def test_a_motion_fault_resumes_by_measuring_here_until_the_budget(status: MotionStatus) -> None:
    s, _ = at_first_drive(max_motion_faults=1)
    assert measures(s.motion(status))
    assert (s.core.state, s.core.heading, s.core.faults) == (PaperState.MEASURING_START, 0, 1)
    drive_of(s.window(flat(-60)))
    out = s.motion(status)
    assert len(out) == 1
    assert isinstance(out[0], Finish)
    assert out[0].outcome == "gave_up"
    assert status.value in str(out[0].detail)


def test_a_motion_that_overruns_is_halted_and_its_end_awaited() -> None:
    s, drive = at_first_drive()
    assert s.core.next_deadline() == pytest.approx(s.now + drive.planned_s + 5.0)
    assert s.timer() == [Halt()]
    assert s.core.state is PaperState.HALTING
    assert measures(s.motion(MotionStatus.STOPPED))
    assert s.core.faults == 1


def test_motors_that_never_answer_a_halt_end_the_run() -> None:
    s, _ = at_first_drive()
    s.timer()
    out = s.timer()
    assert len(out) == 1
    assert isinstance(out[0], Finish)
    assert out[0].outcome == "gave_up"
    assert "halt" in str(out[0].detail)


def test_it_gives_up_after_max_legs() -> None:
    world = FakeWorld(seed=1, senders={TARGET: (30.0, 0.0)}, pose=Pose(0.0, 0.0, 0.0))
    nav = PaperAscent(TARGET, config=dataclasses.replace(ASCENT_CONFIG, max_legs=3))
    finish = world.run(nav)
    assert finish.outcome == "gave_up"
    assert nav.legs == 3
    assert len(world.of_type(Move)) >= 3


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(UsageError, match="stages"):
        PaperConfig(stages=0)
    with pytest.raises(UsageError, match="speed_m_s"):
        PaperConfig(speed_m_s=0.0)
    with pytest.raises(UsageError, match="distinct senders"):
        PaperDescent([1, 1])
    with pytest.raises(UsageError, match="distinct senders"):
        PaperDescent([])
    with pytest.raises(UsageError, match="min_readings"):
        WindowPolicy(min_readings=31)


# --- whole runs in the toy world -------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_the_ascent_converges_in_a_clean_field(seed: int) -> None:
    world = FakeWorld(seed=seed, senders={TARGET: (0.0, 0.0)}, pose=Pose(1.5, 0.0, seed * 1.3))
    finish = world.run(PaperAscent(TARGET))
    assert finish.outcome == "arrived"
    assert world.distance_m(TARGET) < 0.8  # the toy field's -38 dBm max lies about 0.5 m out
    assert world.now < 3600


@pytest.mark.parametrize("seed", range(3))
def test_the_descent_spreads_in_a_clean_field(seed: int) -> None:
    world = FakeWorld(
        seed=seed, senders={1: (0.0, 0.0), 2: (0.5, 0.0)}, pose=Pose(0.25, 0.2, seed * 1.3)
    )
    finish = world.run(PaperDescent([1, 2]))
    assert finish.outcome == "spread"
    field = world.field
    mean = (field.mean_dbm(world.distance_m(1)) + field.mean_dbm(world.distance_m(2))) / 2
    assert mean < -50 + 6  # below the threshold but for the max-of-30's lift over the mean
    assert min(world.distance_m(1), world.distance_m(2)) > 0.8
