"""Sweeps: the grid from a file, bad files, rows as runs finish, resuming, the plot."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.errors import ConfigError
from swarm.experiments.ascent_results import TrialResult
from swarm.experiments.sweep import load_sweep, read_results, run_sweep, sweep_runs
from swarm.experiments.sweep_plot import cell_labels, plot_sweep
from swarm.experiments.trials import Serial
from swarm.sim.simworld import Fidelity

PNG = b"\x89PNG\r\n\x1a\n"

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


def test_the_fidelity_axis_reaches_each_trial(tmp_path: Path) -> None:
    text = GRID.replace("[1.0, 3.0]", "1.0") + 'fidelity = ["bytes", "frames"]\n'
    runs = sweep_runs(load_sweep(_file(tmp_path, text)))
    assert {run.cell[3]: run.setup.config.fidelity for run in runs} == {
        "bytes": Fidelity.BYTES,
        "frames": Fidelity.FRAMES,
    }


def test_lists_are_axes_scalars_are_fixed_and_each_cell_runs_every_seed(tmp_path: Path) -> None:
    runs = sweep_runs(load_sweep(_file(tmp_path, GRID)))
    assert len(runs) == 2 * 2 * 3
    cells = list(dict.fromkeys(run.cell for run in runs))
    assert cells == [
        ("paper", 1.0, -6.0, "frames"),
        ("paper", 3.0, -6.0, "frames"),
        ("ours", 1.0, -6.0, "frames"),
        ("ours", 3.0, -6.0, "frames"),
    ]
    assert [run.setup.seed for run in runs[:3]] == [7, 8, 9]
    assert [run.setup.trial for run in runs] == list(range(12))
    assert {run.setup.config.timeout_s for run in runs} == {4.0}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (GRID.replace('"ascent"', '"atoms"'), 'experiment: must be "ascent" or "sim"'),
        (GRID + "bots = 3\n", "bots: unknown field (allowed: algorithm, antenna_gain_dbi,"),
        (GRID.replace("[1.0, 3.0]", "[1.0, 0.0]"), "distance[1]: must be > 0, got 0.0"),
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
    first = run_sweep(runs, out, executor=Serial())
    assert len(first) == 2
    path = out / "results.csv"
    whole = path.read_text()
    lines = whole.splitlines()
    path.write_text("\n".join(lines[:2]) + "\n")  # as if stopped after the first run
    again = run_sweep(runs, out, executor=Serial(), resume=True)
    assert [run.setup.seed for run, _ in again] == [8]
    assert path.read_text() == whole  # the same rows, whatever was resumed
    assert run_sweep(runs, out, executor=Serial(), resume=True) == []
    assert [r.seed for _, r in read_results(path)] == [7, 8]


def test_a_results_file_that_is_not_a_sweeps_is_refused(tmp_path: Path) -> None:
    path = _file(tmp_path, "a,b\n1,2\n", "results.csv")
    with pytest.raises(ConfigError, match="line 2: not a row of a sweep's results"):
        read_results(path)


def test_the_command_prints_the_cells_and_draws_the_distributions(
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
    assert (out / "distributions.png").read_bytes().startswith(PNG)
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1", "--resume"]) == 0
    assert f"{out / 'distributions.png'}" in capsys.readouterr().out


def test_a_sweep_whose_runs_all_failed_still_gets_its_picture(tmp_path: Path) -> None:
    cells = [("ours", 1.0, 0.0, "bytes"), ("paper", 1.0, 0.0, "bytes")]
    pairs = [(c, TrialResult.failed(k, 7, c[0], "RuntimeError: boom")) for k, c in enumerate(cells)]
    out = plot_sweep(tmp_path / "distributions.png", pairs, timeout_s=2.0, title="failed")
    assert out.read_bytes().startswith(PNG)
    empty = plot_sweep(tmp_path / "empty.png", [], timeout_s=2.0, title="no rows")
    assert empty.read_bytes().startswith(PNG)


def test_the_cells_are_labelled_by_the_axes_that_vary() -> None:
    cells = [("ours", 1.0, 0.0, "bytes"), ("ours", 3.0, 0.0, "bytes")]
    assert cell_labels(cells) == ["ours 1 m", "ours 3 m"]
    assert cell_labels(cells[:1]) == ["ours"]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--cluster", "h:8786"], "--cluster: expected a scheduler as tcp://HOST:PORT"),
        (["--cluster", "tcp://h:99999"], "--cluster: expected a scheduler"),
        (["--cluster", "tcp://h:8786", "--jobs", "2"], "--jobs: the cluster's workers"),
    ],
)
def test_a_bad_cluster_option_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    path = _file(tmp_path, GRID)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), *argv]) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert len(err.strip().splitlines()) == 1


def test_without_dask_the_cluster_option_says_what_to_install(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    path = _file(tmp_path, GRID)
    argv = ["sweep", str(path), "--out", str(tmp_path / "out"), "--cluster", "tcp://h:8786"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--cluster" in err
    assert "pip install 'swarm[cluster]'" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "results.csv").exists()
