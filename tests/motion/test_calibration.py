"""The motor model: speed curve, trim, turns, battery compensation, and its fits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.motion.calibration import (
    MAX_SATURATION_SPEED_M_S,
    Calibration,
    fit_speed_curve,
    trim_for,
)
from swarm.motion.commands import Drive, Turn
from swarm.sim.robot import RobotParams, wheel_speed_m_s
from tests.helpers.errors import raises_usage_error

NOMINAL = Calibration()


def sim_speed(params: RobotParams, duty: float, gain: float = 1.0) -> float:
    one = np.array([duty])
    return float(
        wheel_speed_m_s(
            one,
            gain=np.array([gain]),
            deadband_duty=np.array([params.deadband_duty]),
            low_duty_gain_m_s=np.array([params.low_duty_gain_m_s]),
            saturation_speed_m_s=np.array([params.saturation_speed_m_s]),
            voltage_v=np.array([8.4]),
        )[0]
    )


def test_the_defaults_are_the_nominal_simulated_robot() -> None:
    robot = RobotParams()
    for duty in (0.05, 0.2, 0.5, 1.0):
        assert NOMINAL.speed_at(duty) == pytest.approx(sim_speed(robot, duty), rel=1e-12)
    assert NOMINAL.turn_track_m == robot.track_m
    assert NOMINAL.top_speed_m_s == pytest.approx(0.5, abs=1e-3)  # docs/hardware.md §2.3


@given(st.floats(-0.999, 0.999))
def test_duty_for_inverts_the_curve(duty: float) -> None:
    if abs(duty) <= NOMINAL.deadband_duty:
        assert NOMINAL.speed_at(duty) == 0.0
        return
    assert NOMINAL.duty_for(NOMINAL.speed_at(duty)) == pytest.approx(duty, abs=1e-9)


def test_a_speed_beyond_full_duty_is_refused() -> None:
    with raises_usage_error("top speed"):
        NOMINAL.duty_for(0.6)


def test_a_straight_drive_and_a_spin_run_the_wheels_alike_and_opposite() -> None:
    d = NOMINAL.motion_duties(Drive(0.2, distance_m=-1.0))
    assert d.left == d.right == pytest.approx(-NOMINAL.duty_for(0.2))
    t = NOMINAL.motion_duties(Turn(-1.0, rate_rad_s=2.0))
    assert t.left == -t.right == pytest.approx(NOMINAL.duty_for(2.0 * 0.085 / 2))


def test_an_arc_runs_the_outer_wheel_faster() -> None:
    left, right = NOMINAL.wheel_speeds(Drive(0.2, distance_m=1.0, curvature_1_m=2.0))
    assert (right - left) / NOMINAL.turn_track_m == pytest.approx(0.2 * 2.0)
    assert (left + right) / 2 == pytest.approx(0.2)


def test_trim_gives_the_weaker_left_motor_more_duty() -> None:
    d = Calibration(trim=0.1).duties(0.2, 0.2)
    assert d.left > NOMINAL.duty_for(0.2) > d.right


def test_a_low_battery_is_compensated_up_to_the_cap() -> None:
    cal = Calibration(reference_voltage_v=8.4, max_compensation=1.3)
    assert cal.compensation(None) == 1.0
    assert cal.compensation(8.4 / 1.1) == pytest.approx(1.1)
    assert cal.compensation(5.0) == 1.3
    assert cal.compensation(8.4 * 2) == pytest.approx(1 / 1.3)
    low = cal.duties(0.1, 0.1, 8.4 / 1.1)
    assert low.left == pytest.approx(cal.duty_for(0.11))


def test_a_pair_beyond_full_duty_is_scaled_down_together() -> None:
    d = NOMINAL.duties(0.45, 0.9)
    assert d.right == pytest.approx(1.0)
    assert d.speed_scale == pytest.approx(NOMINAL.top_speed_m_s / 0.9)
    assert d.left == pytest.approx(NOMINAL.duty_for(0.45 * d.speed_scale))


def test_fitting_two_points_of_the_simulated_curve_recovers_it() -> None:
    robot = RobotParams(saturation_speed_m_s=0.62, low_duty_gain_m_s=0.7, deadband_duty=0.03)
    points = [(d, sim_speed(robot, d, gain=0.93)) for d in (0.2, 0.5)]
    slope, v_sat = fit_speed_curve(points, 0.03)
    assert v_sat == pytest.approx(0.62 * 0.93, rel=1e-6)
    assert slope == pytest.approx(0.7 * 0.93, rel=1e-6)


def test_one_point_or_a_straight_line_fits_a_line() -> None:
    slope, v_sat = fit_speed_curve([(0.3, 0.2)], 0.0)
    assert v_sat == MAX_SATURATION_SPEED_M_S
    assert slope == pytest.approx(0.2 / 0.3)
    slope, v_sat = fit_speed_curve([(0.2, 0.1), (0.4, 0.2)], 0.0)
    assert v_sat == MAX_SATURATION_SPEED_M_S
    assert slope == pytest.approx(0.5, rel=1e-3)


def test_a_fit_needs_points_above_the_deadband() -> None:
    with raises_usage_error():
        fit_speed_curve([], 0.02)
    with raises_usage_error():
        fit_speed_curve([(0.01, 0.1)], 0.02)


@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_the_trim_from_an_imbalance_balances_the_wheels(true_trim: float, trim: float) -> None:
    """A robot whose wheels really are (1 -/+ true_trim/2) f, driven with ``trim``."""
    left = (1 - true_trim / 2) / (1 - trim / 2)
    right = (1 + true_trim / 2) / (1 + trim / 2)
    imbalance = (right - left) / ((left + right) / 2)
    assert trim_for(imbalance, trim) == pytest.approx(true_trim, abs=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("trim", 0.5),
        ("deadband_duty", -0.1),
        ("speed_m_s_per_duty", 0.0),
        ("saturation_speed_m_s", math.inf),
        ("turn_track_m", 2.0),
        ("max_compensation", 0.9),
        ("trim", True),
    ],
)
def test_bad_fields_are_refused(field: str, value: float) -> None:
    with raises_usage_error(f"Calibration.{field}"):
        Calibration(**{field: value})
