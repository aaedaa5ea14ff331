"""The RSSI survey: its plan, its files, and the paper's Fig. 3 finding in the simulator."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

import pytest

from swarm.actors import vtime
from swarm.actors.sampler import Window, WindowStatus
from swarm.cli import main
from swarm.errors import ConfigError
from swarm.survey import (
    Direction,
    Stop,
    StopResult,
    SurveyPlan,
    format_table,
    linearity,
    write_outputs,
)
from swarm.survey_stations import simulated_survey


def test_plan_approaches_then_goes_away() -> None:
    stops = SurveyPlan(0.2, 1.0, 0.2).stops()
    assert [s.distance_m for s in stops] == [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert [s.direction for s in stops[:5]] == [Direction.APPROACH] * 5
    assert [s.direction for s in stops[5:]] == [Direction.AWAY] * 5


def test_stationary_plan_repeats_one_distance() -> None:
    stops = SurveyPlan(stationary_m=1.5, windows=3).stops()
    assert stops == [Stop(1.5, Direction.STATIONARY)] * 3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"from_m": 2.0, "to_m": 1.0}, "--from < --to"),
        ({"step_m": 0.0}, "--step"),
        ({"samples": 0}, "--samples"),
        ({"stationary_m": -1.0}, "--stationary"),
    ],
)
def test_bad_plans_are_config_errors(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        SurveyPlan(**kwargs)  # type: ignore[arg-type]


def _result(d: float, readings: tuple[int, ...], complete: bool = True) -> StopResult:
    status = WindowStatus.COMPLETE if complete else WindowStatus.TIMEOUT
    times = tuple(0.1 * i for i in range(len(readings)))
    window = Window(1, 30, status, readings, times, 0.0)
    return StopResult(Stop(d, Direction.APPROACH), window)


def test_linearity_separates_a_line_from_noise() -> None:
    results = [_result(d / 10, (int(-30 - 15 * d / 10),)) for d in range(2, 16, 2)]
    results += [_result(1.6, (-40,)), _result(1.8, (-75,)), _result(2.0, (-45,))]
    fit = linearity(results)
    assert fit.slope_db_per_m == pytest.approx(-15, abs=1.0)
    assert fit.r_squared_near > 0.95
    assert fit.residual_std_far_db > 5 * fit.residual_std_near_db


def test_files_have_the_documented_columns_and_no_padding(tmp_path: Path) -> None:
    results = [_result(0.4, (-40, -41, -42)), _result(0.2, (), complete=False)]
    summary, readings, png = write_outputs(tmp_path, results)
    rows = list(csv.reader(summary.open()))
    assert rows[0] == ["distance_m", "direction", "max", "min", "mean", "median", "mode", "std"]
    assert rows[1][:4] == ["0.400", "approach", "-40", "-42"]
    assert rows[2][2:] == [""] * 6
    lines = list(csv.reader(readings.open()))
    assert lines[0] == ["distance_m", "direction", "reading_index", "rssi_dbm", "t_s"]
    assert len(lines) == 1 + 3
    assert png.stat().st_size > 10_000
    assert "no readings" in format_table(results)


def test_simulated_survey_reproduces_fig3_shape() -> None:
    results = vtime.run(simulated_survey(SurveyPlan(0.2, 2.0, 0.2), seed=1))
    assert all(r.window.complete and len(r.window.readings) == 30 for r in results)
    fit = linearity(results)
    assert -25 < fit.slope_db_per_m < -10
    assert fit.r_squared_near > 0.7
    assert fit.residual_std_far_db > fit.residual_std_near_db


def test_same_seed_same_files(tmp_path: Path) -> None:
    args = ["survey", "--from", "0.4", "--to", "1.2", "--step", "0.4", "--samples", "10"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    for name in ("survey.csv", "readings.csv", "survey.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert main([*args, "--seed", "2", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "a" / "readings.csv").read_bytes() != (
        tmp_path / "c" / "readings.csv"
    ).read_bytes()


def test_stationary_readings_are_as_far_apart_as_the_real_data(tmp_path: Path) -> None:
    args = ["survey", "--stationary", "1.5", "--windows", "4", "--beacon-period-s", "0.3"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "readings.csv").open()))
    assert {r["direction"] for r in rows} == {"stationary"}
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times)
    gaps = [
        b - a
        for start in range(0, len(times), 30)
        for a, b in itertools.pairwise(times[start : start + 30])
    ]
    assert len(gaps) == 4 * 29
    assert sum(gaps) / len(gaps) == pytest.approx(0.3, abs=0.01)  # beacons jitter by +-10 %
