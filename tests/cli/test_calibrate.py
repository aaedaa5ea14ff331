"""``python -m swarm calibrate``: writes or updates one bot's section, reports the check
before and after, and refuses bad input in one line before the robot moves."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.cli import main
from swarm.motion.calibration import Calibration
from swarm.motion.calibration_file import load_calibrations, update_calibration

QUICK = ["--repeats", "1", "--checks", "1"]


def test_it_writes_the_bots_section_and_reports_before_and_after(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cal.toml"
    update_calibration(out, 9, Calibration(trim=0.1))
    assert main(["calibrate", "--bot", "2", "--out", str(out), "--seed", "3", *QUICK]) == 0
    cals = load_calibrations(out)
    assert set(cals) == {2, 9}
    assert cals[9] == Calibration(trim=0.1)
    assert cals[2] != Calibration()
    printed = capsys.readouterr()
    assert "before (nominal)" in printed.out
    assert "after" in printed.out
    assert f"calibration written to {out} [bot.2]" in printed.out
    assert "[4/4] spin 720° right at duty 0.18" in printed.err


def test_the_same_seed_gives_the_same_calibration(tmp_path: Path) -> None:
    files = [tmp_path / "a.toml", tmp_path / "b.toml"]
    for path in files:
        assert (
            main(["calibrate", "--bot", "5", "--out", str(path), "--checks", "0", "--repeats", "1"])
            == 0
        )
    assert files[0].read_text() == files[1].read_text()


def test_a_bad_calibration_file_is_one_line_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cal.toml"
    out.write_text("[bot.2]\ntrim = 2\n")
    assert main(["calibrate", "--bot", "2", "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"swarm calibrate: error: {out}: bot.2.trim: must be within (-0.5, 0.5), got 2")
    assert out.read_text() == "[bot.2]\ntrim = 2\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "x.toml"], "the following arguments are required: --bot"),
        (["--bot", "-1"], "argument --bot"),
        (["--bot", "2", "--repeats", "0"], "argument --repeats"),
    ],
)
def test_bad_options_are_refused(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["calibrate", *args]) == 2
    assert message in capsys.readouterr().err


def test_help_explains_the_procedure(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["calibrate", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "trim" in text
    assert "operator" in text
    assert "--seed" in text
