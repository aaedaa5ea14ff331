"""The parts of our ascent on their own: the spin fit, the filter, the planner, the config."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from swarm.behaviour.bearing_filter import BearingFilter, FilterNoise
from swarm.behaviour.ours_config import OURS_CONFIG, OursConfig
from swarm.behaviour.ours_plan import Phase, Planner
from swarm.behaviour.spin_fit import fit_axis, wrap_half
from swarm.errors import UsageError


def spin_readings(
    axis_rad: float, *, null_db: float = 6.0, noise_db: float = 1.0, n: int = 50, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One half-turn spin: times, whole-dBm readings of a cos2 pattern with drift, headings."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.5, n)
    heading = 0.3 + math.pi * t / 0.5
    pattern = -null_db * np.sin(axis_rad - heading) ** 2
    drift = -60.0 + 2.0 * t - 3.0 * t**2
    return t, np.round(drift + pattern + rng.normal(0.0, noise_db, n)), heading


@pytest.mark.parametrize("axis", [-1.4, -0.5, 0.0, 0.7, 1.5])
def test_the_spin_fit_recovers_a_known_axis(axis: float) -> None:
    t, r, h = spin_readings(axis)
    fit = fit_axis(t, r, h)
    assert fit is not None
    error = wrap_half(fit.axis_rad - axis)
    assert abs(error) < 3 * fit.axis_sd_rad + 0.05
    assert fit.axis_sd_rad < math.radians(10)
    assert 1.5 < fit.amplitude_db < 5.0  # half the null's depth, give or take the drift
    assert fit.significance > 2.5


def test_the_axis_is_known_modulo_pi() -> None:
    t, r, h = spin_readings(0.4)
    behind = fit_axis(t, r, h + math.pi)
    ahead = fit_axis(t, r, h)
    assert ahead is not None
    assert behind is not None
    assert behind.axis_rad == pytest.approx(wrap_half(ahead.axis_rad + math.pi), abs=1e-9)


def test_no_pattern_gives_an_insignificant_fit() -> None:
    t, r, h = spin_readings(0.4, null_db=0.0, seed=3)
    fit = fit_axis(t, r, h)
    assert fit is not None
    assert fit.significance < 4.0
    assert fit.axis_sd_rad > math.radians(10)


def test_too_few_readings_give_no_fit_and_misuse_raises() -> None:
    t, r, h = spin_readings(0.4, n=10)
    assert fit_axis(t, r, h) is None
    assert fit_axis(t, r, h, min_readings=6) is not None
    with pytest.raises(UsageError):
        fit_axis(t, r[:-1], h)
    with pytest.raises(UsageError):
        fit_axis(t, r, h, min_readings=5)


def bearing_to(target: tuple[float, float], pose: tuple[float, float, float]) -> float:
    x, y, h = pose
    return math.atan2(target[1] - y, target[0] - x) - h


def test_the_filter_converges_on_bearings_from_a_few_places() -> None:
    """A walker that steps about and takes noisy axes localises a target 1 m away."""
    rng = np.random.default_rng(7)
    f = BearingFilter(np.random.default_rng(1))
    target = (1.0, 0.4)
    pose = (0.0, 0.0, 0.0)
    steps = [(0.0, 0.3, 0.0), (0.3, 0.0, 0.6), (0.2, 0.0, -1.2), (0.0, 0.0, 0.9)]
    for dx, dy, dth in [(0.0, 0.0, 0.0), *steps, *steps]:
        x, y, h = pose
        pose = (
            x + dx * math.cos(h) - dy * math.sin(h),
            y + dx * math.sin(h) + dy * math.cos(h),
            h + dth,
        )
        f.move(dx, dy, dth)
        beta = bearing_to(target, pose) + rng.normal(0.0, math.radians(5))
        f.bearing(wrap_half(beta), math.radians(6))
    b = f.belief()
    x, y, h = pose
    true_body = (
        math.cos(-h) * (target[0] - x) - math.sin(-h) * (target[1] - y),
        math.sin(-h) * (target[0] - x) + math.cos(-h) * (target[1] - y),
    )
    assert math.hypot(b.x_m - true_body[0], b.y_m - true_body[1]) < 0.25
    assert b.minority < 0.2
    assert f.prob_range(0.0, 3.0) > 0.9


def test_the_filter_is_reproducible_and_has_no_belief_before_a_bearing() -> None:
    def run(seed: int) -> tuple[float, float]:
        f = BearingFilter(np.random.default_rng(seed), FilterNoise(particles=500))
        with pytest.raises(UsageError):
            f.belief()
        f.bearing(0.3, 0.1)
        f.move(0.2, 0.0, 0.5)
        f.bearing(0.1, 0.1)
        b = f.belief()
        return b.x_m, b.y_m

    assert run(4) == run(4)
    assert run(4) != run(5)


def test_a_leg_through_the_belief_is_a_likely_hit() -> None:
    f = BearingFilter(np.random.default_rng(2), FilterNoise(particles=500))
    for _ in range(3):
        f.bearing(0.0, math.radians(2))
    assert f.prob_hit(10.0, 0.0, 0.12) > 0.4  # the front ray (half the weight is behind)
    assert f.prob_hit(0.0, 0.5, 0.12) < 0.05


def test_the_planner_closes_in_then_arrives() -> None:
    """A belief centred 0.9 m ahead asks for a waypoint; one 0.2 m away, in the band, arrives."""
    planner = Planner(OURS_CONFIG)
    far = BearingFilter(np.random.default_rng(3), FilterNoise(particles=400))
    far.p = np.column_stack([np.full(400, 0.9), np.random.default_rng(0).normal(0, 0.02, 400)])
    far.w = np.full(400, 1 / 400)
    leg = planner.decide(far)
    assert leg.kind == "waypoint"
    assert math.hypot(leg.x_m - 0.9, leg.y_m) == pytest.approx(0.45, abs=0.02)
    assert planner.phase is Phase.CLOSE
    near = BearingFilter(np.random.default_rng(3), FilterNoise(particles=400))
    near.p = np.column_stack([np.full(400, 0.2), np.random.default_rng(0).normal(0, 0.01, 400)])
    near.w = np.full(400, 1 / 400)
    assert planner.decide(near).arrives


def test_the_planner_steps_sideways_while_the_side_is_unknown() -> None:
    planner = Planner(OURS_CONFIG)
    f = BearingFilter(np.random.default_rng(3), FilterNoise(particles=400))
    f.bearing(0.0, math.radians(3))  # two rays, front and back: half the weight behind
    leg = planner.decide(f)
    assert leg.kind == "step"
    assert abs(leg.x_m) < 0.05 * abs(leg.y_m)
    assert planner.phase is Phase.SEARCH


@pytest.mark.parametrize(
    "change",
    [
        {"spin_rate_rad_s": 0.0},
        {"speed_m_s": -0.1},
        {"p_report": 1.5},
        {"max_spins": 0},
        {"min_readings": 5},
        {"goal_m": 0.5},
        {"motor_lag_s": math.nan},
        {"step_min_m": 2.0},
    ],
)
def test_a_bad_config_is_misuse(change: dict[str, float]) -> None:
    with pytest.raises(UsageError):
        dataclasses.replace(OURS_CONFIG, **change)  # type: ignore[arg-type]


def test_the_defaults_are_the_prototypes() -> None:
    c = OursConfig()
    assert (c.spin_rate_rad_s, c.turn_rate_rad_s, c.speed_m_s) == (6.0, 7.0, 0.4)
    assert (c.goal_m, c.near_m, c.far_m, c.p_report) == (0.2, 0.33, 0.7, 0.9)
    assert c.spin_s == pytest.approx(math.pi / 6)
