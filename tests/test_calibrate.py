"""The calibration procedure: its fit on exact legs, the simulated station end to end,
and the operator station on a simulated robot with scripted answers on a pipe."""

from __future__ import annotations

import io
import math
import os

import pytest

from swarm.actors import vtime
from swarm.calibrate import (
    CalibrationPlan,
    LegKind,
    LegResult,
    Placement,
    calibrate,
    check,
    fit,
)
from swarm.calibrate_stations import OperatorStation, SimulatedStation, simulated_station
from swarm.cli.prompt import Prompter
from swarm.errors import ConfigError, LinkError
from swarm.motion.calibration import Calibration
from swarm.motion.commands import Drive, Turn
from swarm.motion.odometry import displacement
from swarm.sim.robot import RobotParams
from tests.helpers.motor import ROBOT, rig

TRUE = Calibration(trim=0.08, speed_m_s_per_duty=0.7, saturation_speed_m_s=0.55, turn_track_m=0.091)
PLAN = CalibrationPlan(repeats=1)


def exact_leg(leg_kind: LegKind, duty: float, run_s: float, motion: Turn | Drive) -> LegResult:
    """What a robot that is exactly ``TRUE`` does on a leg driven with raw duties."""
    f = TRUE.speed_at(duty)
    if leg_kind is LegKind.SPIN:
        assert isinstance(motion, Turn)
        turned = math.copysign(2 * f / TRUE.turn_track_m * run_s, motion.angle_rad)
        return LegResult(_leg(leg_kind, duty, motion), run_s, turned_rad=turned, voltage_v=8.2)
    left, right = (1 - TRUE.trim / 2) * f, (1 + TRUE.trim / 2) * f
    path = (left + right) / 2 * run_s
    turn = (right - left) / TRUE.turn_track_m * run_s
    forward, side, _ = displacement(Drive(0.1, distance_m=path, curvature_1_m=turn / path))
    return LegResult(_leg(leg_kind, duty, motion), run_s, Placement(forward, side), voltage_v=8.2)


def _leg(kind: LegKind, duty: float, motion: Turn | Drive) -> object:
    return next(leg for leg in PLAN.legs() if leg.kind is kind and leg.duty == duty)


def test_the_fit_recovers_an_exact_robot() -> None:
    results = []
    for leg in PLAN.legs():
        run_s = leg.motion.planned_s
        results.append(exact_leg(leg.kind, leg.duty, run_s, leg.motion))  # type: ignore[arg-type]
    got = fit(results)
    assert got.trim == pytest.approx(TRUE.trim, rel=1e-9)
    assert got.speed_m_s_per_duty == pytest.approx(TRUE.speed_m_s_per_duty, rel=1e-6)
    assert got.saturation_speed_m_s == pytest.approx(TRUE.saturation_speed_m_s, rel=1e-6)
    assert got.turn_track_m == pytest.approx(TRUE.turn_track_m, rel=1e-6)
    assert got.reference_voltage_v == 8.2


MISMATCHED = RobotParams(left_gain=0.92, right_gain=1.02, turn_gain=0.95, initial_charge=0.9)


def test_calibrating_a_mismatched_robot_on_a_clean_floor_makes_it_drive_true() -> None:
    async def main() -> tuple[list[object], list[object]]:
        station = SimulatedStation(rig(MISMATCHED).world, ROBOT)
        calibration, _ = await calibrate(station, PLAN)
        return await check(station, Calibration()), await check(station, calibration)

    (before,), (after,) = vtime.run(main())
    assert abs(before.lateral_m) > 0.3  # type: ignore[attr-defined]
    assert abs(before.turn_error_rad) > math.radians(3)  # type: ignore[attr-defined]
    assert abs(after.distance_error_m) < 0.01  # type: ignore[attr-defined]
    assert abs(after.lateral_m) < 0.01  # type: ignore[attr-defined]
    assert abs(after.heading_error_rad) < math.radians(1)  # type: ignore[attr-defined]
    assert abs(after.turn_error_rad) < math.radians(1)  # type: ignore[attr-defined]


def test_the_simulated_station_of_a_seed_is_the_same_robot_every_time() -> None:
    a, b = simulated_station(4, 2), simulated_station(4, 2)
    assert (
        a.world.truth.params == b.world.truth.params != simulated_station(4, 3).world.truth.params
    )


def test_the_operator_station_asks_for_each_measure_and_fits_the_answers() -> None:
    answers = [
        "",
        "abc",
        "0.95",
        "0.10",  # leg 1: straight at 0.2 (Enter, a typo, forward, left)
        "",
        "0.9",
        "0.09",  # leg 2: straight at 0.5
        "",
        "700",  # leg 3: spin left
        "",
        "-690",  # leg 4: spin right (the sign is the station's, not the operator's)
    ]
    read_fd, write_fd = os.pipe()
    os.write(write_fd, ("\n".join(answers) + "\n").encode())
    os.close(write_fd)
    shown = io.StringIO()

    async def main() -> tuple[Calibration, list[LegResult], bool]:
        r = rig()
        prompter = Prompter(read_fd, shown)
        station = OperatorStation(r.port, prompter.ask, bot=7)
        calibration, legs = await calibrate(station, PLAN)
        return calibration, legs, r.truth_pose().x_m > 2.5

    try:
        calibration, legs, moved = vtime.run(main())
    finally:
        os.close(read_fd)
    assert moved  # the legs really drove the robot
    assert [leg.placement for leg in legs[:2]] == [Placement(0.95, 0.10), Placement(0.9, 0.09)]
    assert [leg.turned_rad for leg in legs[2:]] == pytest.approx(
        [math.radians(700), -math.radians(690)]
    )
    assert calibration == fit(legs)
    text = shown.getvalue()
    assert "put bot 7 on the start mark" in text
    assert "'abc' is not a number" in text
    assert "asked to turn 720° to the right" in text


def test_a_leg_cut_short_by_the_port_is_a_link_error_and_the_robot_stops() -> None:
    async def main() -> None:
        r = rig()
        station = SimulatedStation(r.world, ROBOT)
        r.port.fail_set = True
        station._port = r.port  # type: ignore[assignment]
        with pytest.raises(LinkError, match="failed"):
            await calibrate(station, PLAN)
        assert r.commanded() == (0.0, 0.0)

    vtime.run(main())


def test_measurements_that_cannot_be_right_are_a_config_error() -> None:
    still = [
        LegResult(leg, leg.motion.planned_s, Placement(0.0, 0.0))
        if leg.kind is LegKind.DRIVE
        else LegResult(leg, 1.0, turned_rad=1.0)
        for leg in PLAN.legs()
    ]
    with pytest.raises(ConfigError, match="hardly moved"):
        fit(still)
