"""Sweeps: the grid from a file, bad files, rows as runs finish, resuming."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.errors import ConfigError
from swarm.experiments.sweep import load_sweep, read_results, run_sweep, sweep_runs

GRID = """\
experiment = "ascent"
algorithm = ["paper", "ours"]
distance = [1.0, 3.0]
antenna_gain_dbi = -6.0
timeout_s = 4.0
seeds = { start = 7, count = 3 }
"""


def _file(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_lists_are_axes_scalars_are_fixed_and_each_cell_runs_every_seed(tmp_path: Path) -> None:
    runs = sweep_runs(load_sweep(_file(tmp_path, GRID)))
    assert len(runs) == 2 * 2 * 3
    cells = list(dict.fromkeys(run.cell for run in runs))
    assert cells == [
        ("paper", 1.0, -6.0, "bytes"),
        ("paper", 3.0, -6.0, "bytes"),
        ("ours", 1.0, -6.0, "bytes"),
        ("ours", 3.0, -6.0, "bytes"),
    ]
    assert [run.setup.seed for run in runs[:3]] == [7, 8, 9]
    assert [run.setup.trial for run in runs] == list(range(12))
    assert {run.setup.config.timeout_s for run in runs} == {4.0}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (GRID.replace('"ascent"', '"sim"'), "experiment"),
        (GRID + "bogus = 1\n", "bogus"),
        (GRID.replace("[1.0, 3.0]", "[]"), "distance: must not be an empty list"),
        (GRID.replace("[1.0, 3.0]", "0.0"), "distance"),
        (GRID.replace("[1.0, 3.0]", "30.0"), "distance must be within"),
        (GRID + 'fidelity = "atoms"\n', "fidelity"),
        (GRID.replace("start = 7", "start = 4294967295"), "seeds"),
        (GRID.replace("count = 3", "count = 0"), "seeds.count"),
        ("experiment = [", "not valid TOML"),
    ],
)
def test_a_bad_sweep_file_is_one_error_naming_the_field(
    tmp_path: Path, text: str, expected: str
) -> None:
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError, match=str(path)) as info:
        sweep_runs(load_sweep(path), str(path))
    assert expected in str(info.value)


def test_rows_are_written_as_runs_finish_and_a_resume_runs_only_what_is_missing(
    tmp_path: Path,
) -> None:
    grid = GRID.replace('["paper", "ours"]', '"paper"').replace("[1.0, 3.0]", "1.0")
    grid = grid.replace("count = 3", "count = 2").replace("timeout_s = 4.0", "timeout_s = 2.0")
    runs = sweep_runs(load_sweep(_file(tmp_path, grid)))
    out = tmp_path / "out"
    first = run_sweep(runs, out, jobs=1)
    assert len(first) == 2
    path = out / "results.csv"
    whole = path.read_text()
    lines = whole.splitlines()
    path.write_text("\n".join(lines[:2]) + "\n")  # as if stopped after the first run
    again = run_sweep(runs, out, jobs=1, resume=True)
    assert [run.setup.seed for run, _ in again] == [8]
    assert path.read_text() == whole  # the same rows, whatever was resumed
    assert run_sweep(runs, out, jobs=1, resume=True) == []
    assert [r.seed for _, r in read_results(path)] == [7, 8]


def test_a_results_file_that_is_not_a_sweeps_is_refused(tmp_path: Path) -> None:
    path = _file(tmp_path, "a,b\n1,2\n", "results.csv")
    with pytest.raises(ConfigError, match="line 2: not a row of a sweep's results"):
        read_results(path)


def test_the_command_prints_the_cells_and_refuses_a_cluster_for_now(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = GRID.replace('["paper", "ours"]', '"paper"').replace("[1.0, 3.0]", "1.0")
    grid = grid.replace("count = 3", "count = 1").replace("timeout_s = 4.0", "timeout_s = 2.0")
    path = _file(tmp_path, grid)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 1
    assert summary["cells"][0]["algorithm"] == "paper"
    assert json.loads((out / "summary.json").read_text()) == summary
    assert main(["sweep", str(path), "--cluster", "tcp://h:8786"]) == 2
    assert "--cluster" in capsys.readouterr().err
