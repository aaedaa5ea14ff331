"""Dead reckoning: exact arcs and turns, fractions, and an uncertainty that grows."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.errors import UsageError
from swarm.motion.commands import Drive, MotionReport, MotionStatus, Turn
from swarm.motion.odometry import ORIGIN, PoseEstimate, dead_reckon, displacement, motion_share
from tests.helpers.errors import raises_usage_error


def report(motion: Drive | Turn, fraction: float = 1.0) -> MotionReport:
    status = MotionStatus.DONE if fraction == 1.0 else MotionStatus.STOPPED
    return MotionReport(1, motion, status, 0.0, 1.0, 1.4, fraction)


def test_a_square_comes_back_to_the_start() -> None:
    side = [report(Drive(0.2, distance_m=1.0)), report(Turn(math.pi / 2))]
    end = dead_reckon(side * 4)
    assert (end.x_m, end.y_m, end.heading_rad) == pytest.approx((0, 0, 0), abs=1e-12)
    assert end.travelled_m == pytest.approx(4.0)
    assert end.turned_rad == pytest.approx(2 * math.pi)


def test_a_drive_by_duration_backwards_and_a_stopped_one() -> None:
    end = dead_reckon([report(Drive(-0.1, duration_s=3.0)), report(Drive(0.2, distance_m=1), 0.25)])
    assert end.x_m == pytest.approx(-0.05)


def test_a_half_circle_arc_ends_one_diameter_to_the_side() -> None:
    radius = 0.5
    arc = Drive(0.2, distance_m=math.pi * radius, curvature_1_m=1 / radius)
    end = ORIGIN.advance(arc)
    assert (end.x_m, end.y_m) == pytest.approx((0.0, 2 * radius), abs=1e-12)
    assert end.heading_rad == pytest.approx(-math.pi)  # wrapped into [-pi, pi)


@given(
    st.floats(-2.0, 2.0).filter(lambda d: abs(d) > 1e-3),
    st.floats(-5.0, 5.0),
    st.floats(0.0, 1.0),
)
def test_an_arc_matches_its_integration_in_small_steps(
    distance: float, curvature: float, fraction: float
) -> None:
    arc = Drive(0.3, distance_m=distance, curvature_1_m=curvature)
    x = y = heading = 0.0
    steps = 2000
    ds = distance * fraction / steps
    for _ in range(steps):
        mid = heading + curvature * ds / 2
        x, y = x + ds * math.cos(mid), y + ds * math.sin(mid)
        heading += curvature * ds
    forward, left, turn = displacement(arc, fraction)
    assert (forward, left, turn) == pytest.approx((x, y, heading), abs=1e-6)


def test_motions_compose_in_the_rotated_frame() -> None:
    start = PoseEstimate(1.0, 2.0, math.pi / 2)
    end = start.advance(Drive(0.1, distance_m=0.5))
    assert (end.x_m, end.y_m) == pytest.approx((1.0, 2.5))


def test_uncertainty_grows_with_distance_and_turns_and_resets() -> None:
    a = ORIGIN.advance(Drive(0.2, distance_m=1.0))
    b = a.advance(Drive(0.2, distance_m=1.0))
    c = b.advance(Turn(math.pi))
    assert 0 < a.position_sd_m < b.position_sd_m
    assert 0 < a.heading_sd_rad < b.heading_sd_rad < c.heading_sd_rad
    assert c.position_sd_m == b.position_sd_m
    assert c.reset_uncertainty().heading_sd_rad == 0.0


def test_relative_gives_distance_and_bearing() -> None:
    here = PoseEstimate(1.0, 1.0, math.pi / 2)
    distance, bearing = here.relative(0.0, 1.0)
    assert distance == pytest.approx(1.0)
    assert bearing == pytest.approx(math.pi / 2)


def test_a_fraction_outside_zero_to_one_is_misuse() -> None:
    with raises_usage_error("fraction"):
        ORIGIN.advance(Turn(1.0), 1.5)


def test_motion_share_without_lag_is_the_time_share() -> None:
    share = motion_share([-1.0, 0.0, 0.5, 1.0, 3.0], 0.0, 1.0, 0.0)
    assert share.tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]


def test_motion_share_with_a_lag_trails_then_catches_up() -> None:
    lag = 0.08
    share = motion_share([0.5, 1.0, 1.0 + 10 * lag], 0.0, 1.0, lag)
    assert share[0] == pytest.approx((0.5 - lag * (1 - math.exp(-0.5 / lag))) / 1.0)
    assert share[1] == pytest.approx(1.0 - lag, abs=1e-3)  # a lag behind at the stop
    assert share[2] == pytest.approx(1.0, abs=1e-4)  # the coast makes it up


def test_motion_share_matches_a_small_step_integration() -> None:
    lag, dt = 0.08, 1e-5
    speed = covered = 0.0
    for i in range(int(0.6 / dt)):
        command = 1.0 if 0.1 <= i * dt < 0.4 else 0.0
        covered += speed * dt
        speed += (command - speed) * dt / lag
    assert motion_share([0.6], 0.1, 0.4, lag)[0] == pytest.approx(covered / 0.3, abs=1e-3)


def test_motion_share_rejects_misuse() -> None:
    with pytest.raises(UsageError):
        motion_share([0.0], 1.0, 0.5, 0.0)
    with pytest.raises(UsageError):
        motion_share([0.0], 0.0, 1.0, -0.1)
