"""The ascent experiment: geometry, one trial through the whole stack, the command."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.cli import main
from swarm.errors import UsageError
from swarm.experiments.ascent import (
    WALL_MARGIN_M,
    AscentConfig,
    AscentSetup,
    run_trial,
    trial_geometry,
)
from swarm.experiments.ascent_results import TrialResult, summarize

PAPER_QUICK = AscentConfig(Algorithm.PAPER, timeout_s=30.0, calibrate=False)
"""Seed 3 of this: the paper's first window already reads above -38 dBm at 1 m (a fade)."""


@pytest.mark.parametrize("distance_m", [0.5, 1.0, 3.0, 8.0])
def test_the_geometry_keeps_the_distance_and_the_margins(distance_m: float) -> None:
    for seed in range(20):
        target, walker = trial_geometry(seed, distance_m, 14.0)
        gap = math.hypot(walker.x_m - target.x_m, walker.y_m - target.y_m)
        assert gap == pytest.approx(distance_m)
        for pose in (target, walker):
            assert WALL_MARGIN_M <= pose.x_m <= 14.0 - WALL_MARGIN_M
            assert WALL_MARGIN_M <= pose.y_m <= 14.0 - WALL_MARGIN_M
    assert trial_geometry(1, 1.0, 14.0) == trial_geometry(1, 1.0, 14.0)
    assert trial_geometry(1, 1.0, 14.0) != trial_geometry(2, 1.0, 14.0)


def test_a_config_out_of_range_is_refused() -> None:
    with pytest.raises(UsageError, match="distance"):
        AscentConfig(distance_m=11.0)
    with pytest.raises(UsageError, match="timeout"):
        AscentConfig(timeout_s=0.0)


def test_a_trial_is_judged_by_the_true_distance_and_repeats_exactly() -> None:
    setup = AscentSetup(0, 3, PAPER_QUICK, trace=True)
    run = run_trial(setup)
    r = run.result
    assert r.reported_arrival
    assert r.false_arrival
    assert not r.success
    assert r.final_distance_m == pytest.approx(1.0, abs=0.05)
    assert 0 < r.duration_s < 30.0
    assert run.trace is not None
    assert run.trace.field_dbm.ndim == 2
    again = run_trial(setup)
    assert again.result == r


def test_a_walker_that_never_arrives_times_out() -> None:
    config = AscentConfig(Algorithm.PAPER, distance_m=3.0, timeout_s=8.0, calibrate=False)
    r = run_trial(AscentSetup(0, 1, config)).result
    assert not r.reported_arrival
    assert r.duration_s == 8.0
    assert r.path_length_m > 0  # it drove
    summary = summarize([r], timeout_s=8.0, distance_m=3.0, wall_s=0.0)
    assert summary["timeout_rate"] == 1.0
    assert summary["median_s"] == 8.0


def test_the_summary_counts_failures_as_the_timeout() -> None:
    results = [
        TrialResult(0, 1, "ours", 10.0, True, 0.1, 1.0, 0),
        TrialResult(1, 2, "ours", 20.0, True, 0.9, 1.0, 0),
        TrialResult(2, 3, "ours", 100.0, False, 2.0, 1.0, 0),
        TrialResult.failed(3, 4, "ours", "boom"),
    ]
    s = summarize(results, timeout_s=100.0, distance_m=1.0, wall_s=1.0)
    assert s["success_rate"] == 0.25
    assert s["false_arrival_rate"] == 0.25
    assert s["median_s"] == 100.0
    assert s["median_reported_s"] == 60.0
    assert s["errors"] == 1
    assert s["timeout_rate"] == 0.25


def test_the_command_writes_its_files_and_prints_the_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["ascent", "--algorithm", "paper", "--trials", "2", "--seed", "3"]
    argv += ["--timeout-s", "5", "--jobs", "1", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    for key in (
        "algorithm", "trials", "distance_m", "median_s", "p90_s", "median_reported_s",
        "reported_rate", "success_rate", "false_arrival_rate", "timeout_rate", "wall_s",
    ):  # fmt: skip
        assert key in summary
    assert summary["trials"] == 2
    assert summary["algorithm"] == "paper"
    rows = list(csv.DictReader((tmp_path / "results.csv").open()))
    assert [int(r["seed"]) for r in rows] == [3, 4]
    assert (tmp_path / "ascent.png").stat().st_size > 10_000
    assert "trials 2/2" in err


def test_the_text_summary_shows_rates_as_percentages_and_missing_times_as_n_a() -> None:
    from swarm.cli.ascent import _table

    results = [TrialResult(0, 1, "ours", 10.0, True, 0.1, 1.0, 0)]
    summary = summarize(results, timeout_s=100.0, distance_m=1.0, wall_s=2.0)
    summary["median_final_distance_m"] = None
    cells = dict(_table(summary).rows)
    assert cells["true success (reported, within 0.3 m)"] == "100%"
    assert cells["no report before the timeout"] == "0%"
    assert cells["median final distance (m)"] == "n/a"
