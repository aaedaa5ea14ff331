"""The RSSI survey: its plan, its files, and the paper's Fig. 3 finding in the simulator."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path
from typing import Any

import pytest

from swarm.actors import vtime
from swarm.actors.sampler import Window, WindowStatus
from swarm.cli import main
from swarm.cli.survey import stop_table
from swarm.errors import ConfigError
from swarm.sim.simworld import Fidelity
from swarm.survey import (
    STATISTICS,
    Direction,
    Stop,
    StopResult,
    SurveyPlan,
    linearity,
    survey_figure,
    write_outputs,
)
from swarm.survey_stations import simulated_range_m, simulated_survey


def test_plan_approaches_then_goes_away() -> None:
    stops = SurveyPlan(0.2, 1.0, 0.2).stops()
    assert [s.distance_m for s in stops] == [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert [s.direction for s in stops[:5]] == [Direction.APPROACH] * 5
    assert [s.direction for s in stops[5:]] == [Direction.AWAY] * 5


@pytest.mark.parametrize(
    ("start", "end", "step", "distances"),
    [
        (1.0, 1.2, 0.2, [1.0, 1.2]),  # 1.2 - 1.0 < 0.2 in floating point
        (0.1, 0.3, 0.1, [0.1, 0.2, 0.3]),
        (0.7, 1.0, 0.1, [0.7, 0.8, 0.9, 1.0]),
        (0.2, 1.0, 0.3, [0.2, 0.5, 0.8]),
    ],
)
def test_ranges_are_counted_with_a_tolerance(
    start: float, end: float, step: float, distances: list[float]
) -> None:
    stops = SurveyPlan(start, end, step).stops()
    assert [s.distance_m for s in stops] == distances[::-1] + distances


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


def test_no_fit_without_three_heard_stops_up_to_the_split() -> None:
    assert linearity([_result(0.2, (-40,)), _result(0.4, (-45,)), _result(1.6, (-60,))]) is None
    assert linearity([_result(d, ()) for d in (0.2, 0.4, 0.6, 0.8)]) is None
    assert linearity([_result(0.4, (-40,)), _result(0.4, (-41,)), _result(0.4, (-42,))]) is None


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
    assert "no readings" in stop_table(results).plain()


def test_files_are_written_when_the_transmitter_was_never_heard(tmp_path: Path) -> None:
    results = [_result(d, (), complete=False) for d in (0.2, 0.4, 0.6)]
    summary, readings, png = write_outputs(tmp_path, results)
    assert len(list(csv.reader(summary.open()))) == 1 + 3
    assert len(list(csv.reader(readings.open()))) == 1
    assert png.read_bytes()[:4] == b"\x89PNG"


def _texts(fig: Any) -> list[str]:
    texts = [fig.get_suptitle()]
    for ax in fig.axes:
        texts.append(ax.get_title())
        legend = ax.get_legend()
        if legend is not None:
            texts += [t.get_text() for t in legend.get_texts()]
    return texts


def test_the_sweep_plot_names_its_samples_statistics_and_split() -> None:
    results = [_result(d / 10, (int(-30 - 15 * d / 10), -70)) for d in range(2, 20, 2)]
    texts = _texts(survey_figure(results))
    assert "RSSI against distance, 30 readings per stop" in texts
    assert set(STATISTICS) <= set(texts)
    assert any("1.5 m" in t and "fit" in t for t in texts)
    assert any(t.startswith("max fit: -15.0 dB/m") for t in texts)
    chosen = _texts(survey_figure(results, ("max", "median")))
    assert "median" in chosen
    assert "mean" not in chosen


def test_the_stationary_plot_shows_readings_in_time_and_a_histogram() -> None:
    window = Window(1, 5, WindowStatus.COMPLETE, (-50, -52, -51, -50, -55), (0, 1, 2, 3, 4), 0.0)
    results = [StopResult(Stop(1.5, Direction.STATIONARY), window)] * 2
    texts = _texts(survey_figure(results))
    assert "Stationary at 1.50 m: 2 windows of 5 readings" in texts
    assert "Histogram of all readings" in texts
    assert not any("distance" in t for t in texts)


def test_cli_title_follows_samples(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["survey", "--from", "0.4", "--to", "0.8", "--step", "0.4", "--samples", "7"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "readings.csv").open()))
    assert len(rows) == 4 * 7
    assert "max of 7 vs distance" in capsys.readouterr().out


def test_a_survey_without_a_fit_still_writes_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["survey", "--from", "1.6", "--to", "2.0", "--step", "0.2", "--samples", "3"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "unavailable (it needs readings at three or more stops up to 1.5 m)" in out
    assert len(list(csv.DictReader((tmp_path / "survey.csv").open()))) == 6
    assert (tmp_path / "survey.png").is_file()


def test_an_unwritable_out_is_refused_before_the_first_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["survey", "--samples", "3", "--out", str(blocker / "sub")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("swarm survey: error: --out: cannot")
    assert "[1/" not in err


@pytest.mark.parametrize("end", [0, 1])
def test_both_ends_of_the_simulated_range_work(end: int) -> None:
    plan = SurveyPlan(stationary_m=simulated_range_m()[end], samples=2, windows=1)
    results = vtime.run(simulated_survey(plan, seed=1))
    assert len(results) == 1


def test_a_distance_outside_the_simulated_range_is_refused_up_front() -> None:
    low, high = simulated_range_m()
    with pytest.raises(ConfigError, match=r"can be 0\.1 to 4\.95 m apart"):
        vtime.run(simulated_survey(SurveyPlan(low / 2, high, 0.5), seed=1))


def test_simulated_survey_uses_the_given_addresses() -> None:
    plan = SurveyPlan(stationary_m=0.5, samples=3, windows=1)
    results = vtime.run(simulated_survey(plan, seed=1, tx_address=0x10, rx_address=0x20))
    assert results[0].window.sender == 0x10
    assert results[0].window.complete


def test_a_simulated_survey_reads_the_same_at_both_radio_fidelities() -> None:
    plan = SurveyPlan(0.4, 2.0, 0.4)
    readings = {
        fidelity: [r.window.readings for r in vtime.run(simulated_survey(plan, fidelity=fidelity))]
        for fidelity in Fidelity
    }
    assert readings[Fidelity.FRAMES] == readings[Fidelity.BYTES]
    assert len(readings[Fidelity.FRAMES]) == 10  # five stops, approaching and going away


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
