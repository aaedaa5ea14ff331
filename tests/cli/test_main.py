"""The command line: every subcommand has a real --help; user errors give no traceback."""

from __future__ import annotations

import argparse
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


def test_the_readme_s_command_table_has_a_row_for_every_command() -> None:
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    table = readme.split("## The command line", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| `")]
    missing = [
        name for name in _subcommands() if not any(r.strip("`").split()[0] == name for r in rows)
    ]
    assert not missing, f"README's command table has no row for {missing}"


@pytest.mark.parametrize("name", _subcommands())
def test_each_subcommand_has_a_real_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: python -m swarm {name}" in out
    assert len(out.splitlines()) >= 4


def _help_of(parser: argparse.ArgumentParser, name: str) -> str:
    action = next(a for a in parser._actions if a.dest == "command")
    sub: argparse.ArgumentParser = action.choices[name]  # type: ignore[index]
    return sub.format_help()


@pytest.mark.parametrize("name", _subcommands())
def test_a_command_named_first_is_parsed_by_its_module_alone_as_by_all(name: str) -> None:
    alone = build_parser([name])
    action = next(a for a in alone._actions if a.dest == "command")
    assert list(action.choices) == [name]  # type: ignore[arg-type]
    assert _help_of(alone, name) == _help_of(build_parser(), name)


def test_a_name_that_is_no_command_is_refused_naming_every_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["motor_guard"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'motor_guard'" in err
    for name in _subcommands():
        assert f"'{name}'" in err


def test_the_guard_command_does_not_import_the_simulator() -> None:
    code = (
        "import sys; from swarm.cli import build_parser; build_parser(['motor-guard']); "
        "print(sorted(m for m in sys.modules if m.startswith(('swarm.sim', 'swarm.bot'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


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


def _defaults(argv: list[str]) -> dict[str, object]:
    parser = build_parser()
    args = parser.parse_args([*argv, "--port", "/dev/x"] if "listen" in argv else argv)
    return vars(args)


def test_radio_emulate_and_listen_agree_on_the_first_address(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from swarm.actors.radio_config import RadioConfig

    emulate = _defaults(["radio", "emulate"])
    listen = _defaults(["radio", "listen"])
    config = RadioConfig(address=listen["address"], mac_base=listen["mac_base"])  # type: ignore[arg-type]
    assert config.my_address == emulate["first_address"]
    shown_defaults = ((["radio", "emulate"], "default 0x0001"), (["radio", "listen"], "default 1"))
    for argv, shown in shown_defaults:
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        assert shown in " ".join(capsys.readouterr().out.split())


def test_hex_addresses_are_accepted_everywhere() -> None:
    assert _defaults(["survey", "--tx-address", "0x10", "--address", "0b11"])["tx_address"] == 16
    assert _defaults(["radio", "listen", "--address", "0x10"])["address"] == 16
    assert _defaults(["radio", "emulate", "--first-address", "010"])["first_address"] == 10


def test_survey_help_states_the_simulated_limit(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["survey", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "simulated: at most 4.95" in out
    assert "can be 0.1 to 4.95 m apart" in out
    assert "simulated: at least 0.1" in out


def test_field_creates_the_folder_of_its_out(tmp_path: Path) -> None:
    out = tmp_path / "new" / "sub" / "field.png"
    assert main(["field", "--out", str(out), "--resolution-cm", "10", "--size-m", "2"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("command", [["diagram"], ["survey", "--from", "0.2", "--to", "0.4"]])
def test_a_reader_that_goes_away_loses_no_file_and_prints_no_traceback(
    command: list[str], tmp_path: Path
) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarm", *command, "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    proc.stdout.close()  # like `| head -0`
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141
    assert "Traceback" not in err
    assert "error" not in err
    assert len(list(tmp_path.iterdir())) >= 2
