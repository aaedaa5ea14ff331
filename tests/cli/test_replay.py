"""``python -m swarm replay``: over a real sim run, over live-style logs, and its outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.cli import main
from tests.helpers.lcm_logs import WALL_T0_US, message, write_log

PNG = b"\x89PNG\r\n\x1a\n"


def test_replay_draws_a_short_sim_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = tmp_path / "sim"
    assert main(["sim", "--bots", "2", "--until", "4", "--out", str(sim), "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "replay"
    assert main(["replay", str(sim / "run.lcmlog"), "--out", str(out)]) == 0
    stdout, _ = capsys.readouterr()
    assert "events kept, per bot and channel" in stdout
    for name in ("trajectories.png", "rssi.png", "timeline.png"):
        assert (out / name).read_bytes()[:8] == PNG
    data = json.loads((out / "replay.json").read_text())
    assert data["bots"] == ["01", "02"]
    assert data["clock"] == "from 0"
    assert data["channels"] == data["logs"][0]["channels"]
    assert data["channels"]["02/pose"] > 0
    assert data["unknown"] == data["undecodable"] == data["corrupt"] == data["duplicates"] == 0
    assert sorted(data["outputs"]) == sorted(
        ["trajectories.png", "rssi.png", "timeline.png", "replay.json"]
    )
    assert not list(out.glob(".*"))  # no partial file left


def test_replay_of_live_logs_without_poses_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t0 = WALL_T0_US / 1e6
    cmd = message("base_cmd", 0, t0, left_cmd=0.5, right_cmd=0.5)
    bot = write_log(
        tmp_path / "bot.lcmlog",
        [
            (WALL_T0_US, "bot2/base_cmd", cmd),
            (WALL_T0_US + 10, "bot2/xbee", message("xbee", 0, t0, rssi=-70, addr=1)),
        ],
    )
    guard = write_log(tmp_path / "guard.lcmlog", [(WALL_T0_US + 900, "bot2/base_cmd", cmd)])
    out = tmp_path / "out"
    assert main(["replay", str(bot), str(guard), "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["clock"] == "wall"
    assert data["duplicates"] == 1
    assert data["channels"] == {"bot2/base_cmd": 1, "bot2/xbee": 1}
    assert data["outputs"] == ["rssi.png", "timeline.png", "replay.json"]
    assert not (out / "trajectories.png").exists()
    assert json.loads((out / "replay.json").read_text()) == data
    assert main(["replay", str(bot), "--out", str(out)]) == 0
    assert "no poses in the logs: trajectories.png not drawn" in capsys.readouterr().out


def test_an_empty_log_is_one_line_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty.lcmlog"
    empty.touch()
    assert main(["replay", str(empty), "--out", str(tmp_path / "out")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"swarm replay: error: {empty}: empty file, no LCM events\n"
    assert not (tmp_path / "out").exists()
