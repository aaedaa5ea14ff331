"""The command line: every subcommand has a real --help; user errors give no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from swarm.cli import build_parser, main


def _subcommands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return sorted(action.choices)  # type: ignore[arg-type]


def test_help_lists_subcommands() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "swarm", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for name in _subcommands():
        assert name in out
    assert "diagram" in _subcommands()


@pytest.mark.parametrize("name", _subcommands())
def test_each_subcommand_has_a_real_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: python -m swarm {name}" in out
    assert len(out.splitlines()) >= 4


def test_user_error_is_one_line_without_traceback(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    proc = subprocess.run(
        [sys.executable, "-m", "swarm", "diagram", "--out", str(blocker / "sub")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("swarm diagram: error:")
