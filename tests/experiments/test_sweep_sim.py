"""Sweeps of the sim experiment: the grid from a file, bad files, mission rows, resuming."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.cli import main
from swarm.errors import ConfigError
from swarm.experiments.mission import MissionConfig
from swarm.experiments.sweep import (
    SimRun,
    load_sweep,
    read_sim_results,
    run_sim_sweep,
    sim_runs,
    sweep_runs,
)
from swarm.experiments.sweep_plot import plot_sim_sweep, sim_cell_labels
from swarm.experiments.sweep_sim import (
    SimResult,
    SimSetup,
    parse_sim_row,
    sim_result,
    sim_result_row,
    sim_summaries,
)
from swarm.experiments.trials import Serial
from swarm.sim.simworld import Fidelity

PNG = b"\x89PNG\r\n\x1a\n"

GRID = """\
experiment = "sim"
scene = "corridor"
bots = [3, 4]
mission = ["explore", "leapfrog"]
algorithm = "paper"
link_dbm = -70
fidelity = "bytes"
hop_m = 1.5
until = 600.0
seeds = { start = 5, count = 2 }
"""

SHORT = """\
experiment = "sim"
bots = 2
link_dbm = -60.0
until = 400.0
scene = "corridor"
seeds = { start = 1, count = 2 }
"""


def _file(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_lists_are_axes_and_each_cell_runs_every_seed_as_one_mission(tmp_path: Path) -> None:
    sweep = load_sweep(_file(tmp_path, GRID))
    with pytest.raises(Exception, match="ascent sweep"):
        sweep_runs(sweep)  # type: ignore[arg-type]
    runs = sim_runs(sweep)  # type: ignore[arg-type]
    assert len(runs) == 2 * 2 * 2
    assert list(dict.fromkeys(run.cell for run in runs)) == [
        ("corridor", bots, mission, "paper", -70.0, "bytes", 1.5, 600.0)
        for bots in (3, 4)
        for mission in ("explore", "leapfrog")
    ]
    assert [run.setup.trial for run in runs] == list(range(8))
    assert [run.setup.seed for run in runs[:2]] == [5, 6]
    assert runs[3].setup.config == MissionConfig(
        scene="corridor",
        bots=3,
        mission=Mission.LEAPFROG,
        algorithm=Algorithm.PAPER,
        seed=6,
        link_dbm=-70.0,
        until_s=600.0,
        fidelity=Fidelity.BYTES,
        hop_m=1.5,
    )


def test_the_defaults_are_the_sim_commands(tmp_path: Path) -> None:
    path = _file(tmp_path, 'experiment = "sim"\nseeds = { count = 1 }\n')
    runs = sim_runs(load_sweep(path))  # type: ignore[arg-type]
    assert [run.setup.config for run in runs] == [MissionConfig(seed=1)]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (GRID.replace('"sim"', '"atoms"'), 'experiment: must be "ascent" or "sim"'),
        (GRID + "distance = 1.0\n", "distance: unknown field (allowed: algorithm, bots,"),
        (GRID + "timeout_s = 10.0\n", "timeout_s: unknown field"),
        (GRID.replace("[3, 4]", "1"), "bots: must be >= 2"),
        (GRID.replace("[3, 4]", "[]"), "bots: must not be an empty list"),
        (GRID.replace("[3, 4]", "3.0"), "bots"),
        (GRID.replace('"leapfrog"]', '"walk"]'), "mission[1]: must be"),
        (GRID.replace("-70", "-20"), "link_dbm: must be <= -30"),
        (GRID.replace("1.5", "0.1"), "hop_m: must be >= 0.3"),
        (GRID.replace("600.0", "[0.0]"), "until[0]: must be > 0"),
        (GRID.replace('"corridor"', '"nowhere"'), "scene: no scene named 'nowhere'"),
        (GRID.replace("[3, 4]", "[2, 3]"), "bots: leapfrog needs at least 3 bots, got 2"),
        (GRID.replace("[3, 4]", "9"), "bots: 9 bots, but the scene corridor has 8 start slots"),
        (GRID.replace("count = 2", "count = 0"), "seeds.count"),
    ],
)
def test_a_bad_sim_sweep_file_is_one_error_naming_the_field(
    tmp_path: Path, text: str, expected: str
) -> None:
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError, match=str(path)) as info:
        sim_runs(load_sweep(path), str(path))  # type: ignore[arg-type]
    assert expected in str(info.value)
    assert len(str(info.value).splitlines()) == 1


def test_a_row_is_the_summarys_scalars_and_reads_back() -> None:
    ascents = [{"success": True}, {"success": False}, {"success": True}, {"success": True}]
    data = {
        "completed": True,
        "sim_time_s": 37.371649,
        "wall_s": 13.8,
        "reach_m": 0.628749,
        "ideal_reach_m": 3.152272,
        "coverage_ratio": 0.199459,
        "connected_fraction": 0.959863,
        "swarm_connected_fraction": 1.0,
        "spread_area_m2": 8.5625,
        "collisions": 1,
        "commands_submitted": 6,
        "commands_failed": 0,
        "violations": ["one", "two"],
        "ascents": ascents,
    }
    setup = SimSetup(3, 9, MissionConfig(seed=9))
    result = sim_result(setup, data)
    assert (result.trial, result.seed, result.violations, result.ascents) == (3, 9, 2, 4)
    assert result.ascent_success_rate == 0.75
    row = dict(zip(SimResult.__dataclass_fields__, sim_result_row(result), strict=True))
    assert row["completed"] == "1"
    assert row["coverage_ratio"] == "0.1995"
    back = parse_sim_row(row)
    for name in SimResult.__dataclass_fields__:
        assert getattr(back, name) == pytest.approx(getattr(result, name), abs=5e-5)
    failed = SimResult(4, 10, error="RuntimeError: boom")
    again = parse_sim_row(
        dict(zip(SimResult.__dataclass_fields__, sim_result_row(failed), strict=True))
    )
    assert again.error == "RuntimeError: boom"
    assert math.isnan(again.coverage_ratio)
    assert not again.completed


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[SimRun]]:
    """One real sweep of two seeds of a short explore of two bots (the only missions run
    here but for the resume's one)."""
    base = tmp_path_factory.mktemp("sim_sweep")
    path = _file(base, SHORT)
    runs = sim_runs(load_sweep(path))  # type: ignore[arg-type]
    out = base / "out"
    notes: list[tuple[int, int, int]] = []
    new = run_sim_sweep(
        runs, out, executor=Serial(), progress=lambda k, n, r: notes.append((k, n, r.seed))
    )
    assert notes == [(1, 2, 1), (2, 2, 2)]
    assert [(run.setup.seed, result.seed) for run, result in new] == [(1, 1), (2, 2)]
    return path, out, runs


def test_each_run_of_the_sweep_is_a_row_of_its_cell_and_its_missions_figures(
    short_sweep: tuple[Path, Path, list[SimRun]],
) -> None:
    _, out, runs = short_sweep
    assert [run.setup.config for run in runs] == [
        MissionConfig(bots=2, link_dbm=-60.0, until_s=400.0, seed=s) for s in (1, 2)
    ]
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["1", "2"]
    assert {(r["scene"], r["bots"], r["mission"], r["algorithm"]) for r in rows} == {
        ("corridor", "2", "explore", "ours")
    }
    assert {(r["link_dbm"], r["fidelity"], r["hop_m"], r["until_s"]) for r in rows} == {
        ("-60.0", "frames", "1.0", "400.0")
    }
    results = [result for _, result in read_sim_results(out / "results.csv")]
    for result in results:
        assert result.error == ""
        assert 0.0 < result.sim_time_s <= 400.0 + 1.0
        assert 0.0 <= result.connected_fraction <= result.swarm_connected_fraction <= 1.0
        assert result.ideal_reach_m > 0.0
        assert result.spread_area_m2 > 0.0
        assert result.commands_submitted > 0
        assert result.violations == 0
        if result.completed:
            assert result.ascents >= 1  # the walker ascended to the anchor
    assert results[0].sim_time_s != results[1].sim_time_s  # two seeds, two worlds


def _without_wall(text: str) -> list[list[str]]:
    rows = list(csv.reader(text.splitlines()))
    column = rows[0].index("wall_s")
    return [row[:column] + row[column + 1 :] for row in rows]


def test_a_resume_runs_only_the_missing_mission(
    short_sweep: tuple[Path, Path, list[SimRun]], tmp_path: Path
) -> None:
    _, done, runs = short_sweep
    whole = (done / "results.csv").read_text()
    out = tmp_path / "out"
    out.mkdir()
    path = out / "results.csv"
    header, first, second = whole.splitlines()
    path.write_text(f"{header}\n{second}\n")  # as if seed 2 had finished first, then stopped
    again = run_sim_sweep(runs, out, executor=Serial(), resume=True)
    assert [run.setup.seed for run, _ in again] == [1]
    assert _without_wall(path.read_text()) == _without_wall(f"{header}\n{second}\n{first}\n")
    assert run_sim_sweep(runs, out, executor=Serial(), resume=True) == []


def test_resuming_into_the_results_of_another_experiment_is_refused(tmp_path: Path) -> None:
    runs = sim_runs(load_sweep(_file(tmp_path, SHORT)))  # type: ignore[arg-type]
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("distance_m,antenna_gain_dbi,fidelity,trial,seed\n")
    with pytest.raises(ConfigError, match="columns are not this sweep's experiment's"):
        run_sim_sweep(runs, out, executor=Serial(), resume=True)


def test_a_mission_that_fails_is_a_row_with_its_error_and_the_sweep_goes_on(
    tmp_path: Path,
) -> None:
    scene = tmp_path / "gone.toml"
    shutil.copy(Path("swarm/sim/scenes/corridor.toml"), scene)
    text = SHORT.replace('scene = "corridor"', f'scene = "{scene}"')
    runs = sim_runs(load_sweep(_file(tmp_path, text)))  # type: ignore[arg-type]
    scene.unlink()  # the scene was there when the file was read, not when the runs ran
    new = run_sim_sweep(runs, tmp_path / "out", executor=Serial())
    assert [result.seed for _, result in new] == [1, 2]
    assert all(result.error.startswith("ConfigError: ") for _, result in new)
    rows = read_sim_results(tmp_path / "out" / "results.csv")
    assert [r.error for _, r in rows] == [r.error for _, r in new]


def test_the_command_prints_the_cells_and_draws_the_distributions(
    short_sweep: tuple[Path, Path, list[SimRun]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path, done, _ = short_sweep
    out = tmp_path / "out"
    shutil.copytree(done, out)
    argv = ["sweep", str(path), "--out", str(out), "--jobs", "1", "--resume"]
    assert main([*argv, "--json"]) == 0  # every run is done: nothing runs
    summary = json.loads(capsys.readouterr().out)
    assert (summary["runs"], summary["new_runs"]) == (2, 0)
    (cell,) = summary["cells"]
    results = [r for _, r in read_sim_results(out / "results.csv")]
    assert cell["runs"] == 2
    assert cell["errors"] == 0
    assert cell["completed_rate"] == sum(r.completed for r in results) / 2
    median = (results[0].coverage_ratio + results[1].coverage_ratio) / 2
    assert cell["median_coverage_ratio"] == pytest.approx(median, abs=1e-4)
    assert {cell["mission"], cell["bots"], cell["link_dbm"]} == {"explore", 2, -60.0}
    assert json.loads((out / "summary.json").read_text()) == summary
    assert (out / "distributions.png").read_bytes().startswith(PNG)
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "explore ours" in printed
    assert f"{out / 'distributions.png'}" in printed


def test_the_summary_and_the_picture_of_cells_whose_runs_failed() -> None:
    cell = ("corridor", 2, "explore", "ours", -60.0, "frames", 1.0, 400.0)
    pairs = [(cell, SimResult(0, 1, error="RuntimeError: boom"))]
    (summary,) = sim_summaries(pairs)
    assert summary["runs"] == 1
    assert summary["errors"] == 1
    assert summary["completed_rate"] == 0.0
    assert summary["median_coverage_ratio"] is None


def test_the_picture_of_a_sim_sweep(tmp_path: Path) -> None:
    cells = [
        ("corridor", 2, "explore", "ours", -60.0, "frames", 1.0, 400.0),
        ("corridor", 3, "leapfrog", "ours", -60.0, "frames", 1.0, 400.0),
    ]
    ran = SimResult(0, 1, completed=True, sim_time_s=40.0, coverage_ratio=0.5)
    pairs = [(cells[0], ran), (cells[1], SimResult(1, 1, error="RuntimeError: boom"))]
    out = plot_sim_sweep(tmp_path / "distributions.png", pairs, title="two cells")
    assert out.read_bytes().startswith(PNG)
    assert plot_sim_sweep(tmp_path / "empty.png", [], title="none").read_bytes().startswith(PNG)
    assert sim_cell_labels(cells) == ["2 bots explore ours", "3 bots leapfrog ours"]
    assert sim_cell_labels(cells[:1]) == ["explore ours"]
