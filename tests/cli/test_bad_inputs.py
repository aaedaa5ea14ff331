"""Bad input to any subcommand: exit status 2, one line naming the option, no traceback.

Each case runs the real ``main([...])``. The message must name what the user wrote (the
option, or the file), never an internal field name, and nothing may have started: no
progress on stderr, nothing on stdout.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.cli import main

# (argv, text the one-line error must contain); "{tmp}" is a fresh folder, "{file}" a file in it.
CASES: list[tuple[list[str], list[str]]] = [
    # soak
    (["soak", "--loss", "x"], ["--loss", "expected a number"]),
    (["soak", "--loss", "1.5"], ["--loss", "within 0..1"]),
    (["soak", "--duplicate", "-0.1"], ["--duplicate"]),
    (["soak", "--crossing", "nan"], ["--crossing", "finite"]),
    (["soak", "--bots", "1"], ["--bots"]),
    (["soak", "--bots", "100000"], ["--bots"]),
    (["soak", "--commands", "-1"], ["--commands"]),
    (["soak", "--commands", "ten"], ["--commands", "whole number"]),
    (["soak", "--gap-s", "0"], ["--gap-s", "> 0"]),
    (["soak", "--gap-s", "inf"], ["--gap-s", "finite"]),
    (["soak", "--min-delay-s", "-1"], ["--min-delay-s"]),
    (["soak", "--min-delay-s", "0.5", "--max-delay-s", "0.1"], ["--min-delay-s", "--max-delay-s"]),
    (["soak", "--seed", "-1"], ["--seed"]),
    (["soak", "--no-codec", "--authenticated"], ["--authenticated", "--no-codec"]),
    # diagram
    (["diagram", "--format", "svg"], ["--format"]),
    (["diagram", "--out", "{file}"], ["--out"]),
    (["diagram", "--out", "{file}/sub"], ["--out"]),
    # radio emulate
    (["radio", "emulate", "--bots", "0"], ["--bots"]),
    (["radio", "emulate", "--bots", "65"], ["--bots"]),
    (["radio", "emulate", "--spacing-m", "0"], ["--spacing-m"]),
    (["radio", "emulate", "--first-address", "zz"], ["--first-address"]),
    (["radio", "emulate", "--first-address", "0xFFFD"], ["--first-address", "--bots"]),
    (["radio", "emulate", "--api", "3"], ["--api"]),
    (["radio", "emulate", "--seed", "-1"], ["--seed"]),
    # radio listen
    (["radio", "listen"], ["--port"]),
    (["radio", "listen", "--port", "tcp://localhost:1"], ["--port", "unknown scheme"]),
    (["radio", "listen", "--port", "/dev/x?bogus=1"], ["--port", "'bogus'"]),
    (["radio", "listen", "--port", "/dev/x?baud=9600&baud=1200"], ["--port", "twice"]),
    (["radio", "listen", "--port", "/dev/x", "--address", "0x10000"], ["--address", "0xFFFD"]),
    (["radio", "listen", "--port", "/dev/x", "--address", "-1"], ["--address"]),
    (["radio", "listen", "--port", "/dev/x", "--channel", "5"], ["--channel", "0x05"]),
    (["radio", "listen", "--port", "/dev/x", "--channel", "0x1B"], ["--channel", "0x1B"]),
    (["radio", "listen", "--port", "/dev/x", "--pan", "0x10000"], ["--pan"]),
    (["radio", "listen", "--port", "/dev/x", "--mac-base", "0xFFFD"], ["--mac-base", "--address"]),
    (["radio", "listen", "--port", "/dev/x", "--beacon", "--period", "0"], ["--period"]),
    (["radio", "listen", "--port", "/dev/x", "--period", "0.1"], ["--period", "--beacon"]),
    (["radio", "listen", "--port", "/dev/x", "--duration", "0"], ["--duration"]),
    (["radio", "listen", "--port", "/dev/x", "--interval", "-1"], ["--interval"]),
    (["radio", "listen", "--port", "/dev/x", "--interval", "0.001"], ["--interval"]),
    (["radio", "listen", "--port", "/dev/x", "--beacon", "--period", "1e-6"], ["--period"]),
    (["radio", "listen", "--port", "/dev/x", "--once", "--interval", "1"], ["--interval"]),
    # survey
    (["survey", "--seed", "-1"], ["--seed"]),
    (["survey", "--seed", "1.5"], ["--seed"]),
    (["survey", "--from", "0"], ["--from"]),
    (["survey", "--from", "0.2", "--to", "0.1"], ["--from", "--to"]),
    (["survey", "--step", "0"], ["--step"]),
    (["survey", "--step", "5"], ["--step"]),
    (["survey", "--step", "0.0001"], ["--step", "distances"]),
    (["survey", "--samples", "0"], ["--samples"]),
    (["survey", "--samples", "1001"], ["--samples", "1..1000"]),
    (["survey", "--windows", "3"], ["--windows", "--stationary"]),
    (["survey", "--stationary", "1", "--windows", "0"], ["--windows"]),
    (["survey", "--stationary", "0"], ["--stationary"]),
    (["survey", "--stationary", "6"], ["--stationary", "4.95"]),
    (["survey", "--stationary", "1", "--from", "0.5"], ["--from", "--stationary"]),
    (["survey", "--stationary", "1", "--plot-stats", "max"], ["--plot-stats"]),
    (["survey", "--to", "10"], ["--to", "4.95"]),
    (["survey", "--from", "0.05", "--to", "0.3", "--step", "0.05"], ["--from", "0.1"]),
    (["survey", "--stationary", "0.05"], ["--stationary", "0.1"]),
    (["survey", "--beacon-period-s", "1e-9"], ["--beacon-period-s", "0.01..10"]),
    (["survey", "--beacon-period-s", "1e6"], ["--beacon-period-s"]),
    (["survey", "--out", ""], ["--out", "empty"]),
    (["diagram", "--out", " "], ["--out", "empty"]),
    (["trend", "--data", ""], ["--data", "empty"]),
    (["soak", "--min-delay-s", "3", "--max-delay-s", "3"], ["--min-delay-s", "round trip"]),
    (["survey", "--beacon-period-s", "0"], ["--beacon-period-s"]),
    (["survey", "--plot-stats", "max,average"], ["--plot-stats", "'average'"]),
    (["survey", "--tx-port", "/dev/x"], ["--tx-port", "--port"]),
    (["survey", "--address", "1"], ["--address", "--tx-address"]),
    (["survey", "--tx-address", "0x10000"], ["--tx-address"]),
    (["survey", "--tx-address", "ten"], ["--tx-address"]),
    (["survey", "--port", "/dev/x?bogus=1"], ["--port", "'bogus'"]),
    (["survey", "--port", "emulated://rx"], ["--port", "radio emulate"]),
    (["survey", "--port", "/dev/x", "--seed", "3"], ["--seed", "--port"]),
    (["survey", "--port", "/dev/x", "--fidelity", "frames"], ["--fidelity", "--port"]),
    (["survey", "--fidelity", "atoms"], ["--fidelity"]),
    (["ascent", "--fidelity", "atoms"], ["--fidelity"]),
    (["survey", "--port", "/dev/x", "--tx-port", "serial:///dev/x"], ["--port", "--tx-port"]),
    (["survey", "--out", "{file}"], ["--out"]),
    (["survey", "--out", "{file}/sub"], ["--out"]),
    # field
    (["field", "--seed", "-1"], ["--seed"]),
    (["field", "--out", "{tmp}/f.txt"], ["--out", ".png"]),
    (["field", "--out", "{tmp}/noext"], ["--out"]),
    (["field", "--out", "{file}/f.png"], ["--out"]),
    (["field", "--out", "{tmp}"], ["--out"]),
    (["field", "--channel", "0x"], ["--channel", "whole number"]),
    (["field", "--channel", "5"], ["--channel", "0x05"]),
    (["field", "--pl", "5"], ["--pl"]),
    (["field", "--size-m", "0.1"], ["--size-m"]),
    (["field", "--resolution-cm", "0.1"], ["--resolution-cm"]),
    (["field", "--size-m", "20", "--resolution-cm", "0.5"], ["--size-m", "--resolution-cm"]),
    # trend
    (["trend", "--seed", "-1"], ["--seed"]),
    (["trend", "--k", "1"], ["--k"]),
    (["trend", "--k", "50"], ["--k"]),
    (["trend", "--covariance-weight", "-1"], ["--covariance-weight"]),
    (["trend", "--data", "{tmp}/missing"], ["--data", "does not exist"]),
    (["trend", "--data", "{file}"], ["--data", "not a directory"]),
    (["trend", "--data", "{tmp}"], ["{tmp}"]),
    # ascent
    (["ascent", "--algorithm", "magic"], ["--algorithm", "'magic'"]),
    # sim
    (["sim", "--bots", "1"], ["--bots", "2..32"]),
    (["sim", "--mission", "leapfrog", "--bots", "2"], ["leapfrog", "3"]),
    (["sim", "--scene", "nowhere"], ["no scene named 'nowhere'"]),
    (["sim", "--mission", "leapfrog", "--bots", "12", "--hop-m", "5"], ["--hop-m"]),
    (["sim", "--until", "0"], ["--until"]),
    (["sim", "--link-dbm", "-20"], ["--link-dbm"]),
    (["sim", "--fidelity", "atoms"], ["--fidelity"]),
    (["sim", "--out", "{file}"], ["--out"]),
    # run
    (["run", "--config", "{tmp}/swarm.toml"], ["--bot"]),
    (["run", "--bot", "1"], ["--config"]),
    (["run", "--bot", "0", "--config", "{file}"], ["--bot", "0x0001..0xFFFD"]),
    (["run", "--bot", "1", "--config", "{tmp}/none.toml"], ["none.toml: cannot read swarm file"]),
    (["run", "--bot", "1", "--config", "{file}"], ["{file}", "not valid TOML"]),
    (["run", "--bot", "1", "--config", "{file}", "--guard-quiet-s", "0"], ["--guard-quiet-s"]),
    (["run", "--bot", "1", "--config", "{file}", "--link-dbm", "-10"], ["--link-dbm"]),
    # up
    (["up"], ["--out"]),
    (["up", "--out", "{file}"], ["--out", "not a directory"]),
    (["up", "--out", "{tmp}", "--bots", "1"], ["--bots", "2..32"]),
    (["up", "--out", "{tmp}", "--duration-s", "0"], ["--duration-s"]),
    # motor-guard
    (["motor-guard", "--lcm", "memq://"], ["--bot"]),
    (["motor-guard", "--bot", "01", "--lcm", "memq://", "--quiet-s", "-1"], ["--quiet-s"]),
    # world
    (["world", "--out", "{tmp}"], ["--lcm"]),
    (["world", "--lcm", "memq://"], ["--out"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--bots", "1"], ["--bots", "2..32"]),
    (["world", "--lcm", "udpm://nowhere:x", "--out", "{tmp}"], ["--lcm udpm://nowhere:x"]),
    (["world", "--lcm", "memq://", "--out", "{file}"], ["--out", "cannot create"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--scene", "nowhere"], ["'nowhere'"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--duration-s", "0"], ["--duration-s"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--unplug", "02"], ["--unplug", "NAME@"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--unplug", "02@1:0"], ["--unplug"]),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--unplug", "09@1:1"], ["--unplug", "'09'"]),
    (
        ["world", "--lcm", "memq://", "--out", "{tmp}", "--mission", "leapfrog", "--bots", "2"],
        ["leapfrog", "3"],
    ),
    (["world", "--lcm", "memq://", "--out", "{tmp}", "--link-dbm", "-20"], ["--link-dbm"]),
    (["ascent", "--trials", "0"], ["--trials"]),
    (["ascent", "--distance", "0.1"], ["--distance", "0.2..10 m"]),
    (["ascent", "--distance", "11"], ["--distance"]),
    (["ascent", "--timeout-s", "0"], ["--timeout-s"]),
    (["ascent", "--jobs", "0"], ["--jobs"]),
    (["ascent", "--antenna-gain-dbi", "-30"], ["--antenna-gain-dbi"]),
    (["ascent", "--seed", "4294967295", "--trials", "2"], ["--seed", "--trials"]),
    (["ascent", "--out", "{file}"], ["--out"]),
    (["ascent", "--seed", "-1"], ["--seed"]),
    (["ascent", "--antenna-null-db", "-1"], ["--antenna-null-db"]),
    # sweep
    (["sweep"], ["SWEEP"]),
    (["sweep", "{tmp}/missing.toml"], ["missing.toml", "cannot read sweep file"]),
    (["sweep", "{file}", "--jobs", "0"], ["--jobs"]),
    # replay
    (["replay"], ["LOG"]),
    (["replay", "{tmp}/missing.lcmlog"], ["{tmp}/missing.lcmlog", "does not exist"]),
    (["replay", "{tmp}/missing.lcmlog", "--out", "{file}"], ["missing.lcmlog", "does not exist"]),
    (["replay", "{file}"], ["{file}", "not an LCM event log"]),
    (["replay", "{tmp}"], ["{tmp}", "folder"]),
    (["replay", ""], ["LOG", "empty"]),
    (["replay", "{file}", "--out", "{file}"], ["--out"]),
    (["replay", "{file}", "--config", "{tmp}/none.toml"], ["none.toml"]),
    # no command, unknown command
    ([], ["<command>"]),
    (["fly"], ["'fly'"]),
]

INTERNAL_NAMES = (
    "Traceback",
    "LinkModel",
    "<lambda>",
    "_probability",
    "invalid int value",
    "invalid float value",
    "_s must",
    "beacon_period_s",
    "gap_s",
    "min_delay_s",
    "address must",
    "mac_base",
    "pan_id",
    "power_level",
)


def _fill(text: str, tmp: Path) -> str:
    return text.replace("{tmp}", str(tmp)).replace("{file}", str(tmp / "file"))


@pytest.mark.parametrize(("argv", "expected"), CASES, ids=lambda v: " ".join(v) or "-")
def test_bad_input_is_one_line_naming_the_option(
    argv: list[str],
    expected: list[str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Default outputs (out/...) go under this test's own folder: two workers probing one
    # out/ in the repository at once remove each other's folders.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("a file, not a folder")
    status = main([_fill(arg, tmp_path) for arg in argv])
    out, err = capsys.readouterr()
    assert status == 2, err
    assert out == ""
    assert err.count("\n") == 1, err
    command = " ".join(a for a in argv[:2] if not a.startswith("-") and a in _COMMANDS)
    assert err.startswith(f"swarm {command}: error: " if command else "swarm: error: "), err
    for text in expected:
        assert _fill(text, tmp_path) in err
    for name in INTERNAL_NAMES:
        assert name not in err


_COMMANDS = {
    "soak",
    "diagram",
    "radio",
    "emulate",
    "listen",
    "survey",
    "field",
    "trend",
    "calibrate",
    "ascent",
    "sweep",
    "sim",
    "world",
    "replay",
    "run",
    "up",
    "motor-guard",
}


def test_nothing_is_left_behind_by_a_refused_output(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper"
    assert main(["survey", "--port", "/dev/ttyNOPE-swarm", "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()
