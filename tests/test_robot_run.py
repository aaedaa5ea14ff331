"""``run``'s stack in process: two bots of a swarm file on emulated ptys, the protocol's
lines on their outputs, the epoch rising across restarts, the log written."""

from __future__ import annotations

import asyncio
import io
import re
from pathlib import Path

import lcm
import pytest

from swarm.cli import main
from swarm.robot_run import RunOptions, run_robot
from swarm.sim.linkmodel import StaticPositions
from swarm.sim.medium import Medium
from swarm.sim.pty_host import PtyHost
from swarm.swarm_file import BotEntry, MissionSettings, SwarmConfig, format_swarm_file

WAIT_S = 20.0


def _config(urls: list[str]) -> SwarmConfig:
    bots = tuple(BotEntry(i + 1, f"{i + 1:02d}", url) for i, url in enumerate(urls))
    return SwarmConfig("swarm.toml", bots, lcm="memq://", mission=MissionSettings(link_dbm=-55.0))


class _Output(io.StringIO):
    """A bot's stdout, that says when it was written to."""

    def __init__(self) -> None:
        super().__init__()
        self.written = asyncio.Event()

    def write(self, text: str) -> int:
        self.written.set()
        return super().write(text)


async def _until(out: _Output, pattern: str) -> re.Match[str]:
    async with asyncio.timeout(WAIT_S):
        while (found := re.search(pattern, out.getvalue(), re.M)) is None:
            out.written.clear()
            await out.written.wait()
    return found


@pytest.mark.asyncio
async def test_the_anchor_dispatches_the_walker_and_a_restart_raises_the_epoch(
    tmp_path: Path,
) -> None:
    medium = Medium(StaticPositions.line(2, 1.0), seed=4)
    hosts = [PtyHost(medium, i) for i in range(2)]
    config = _config([h.url for h in hosts])
    outs = [_Output() for _ in hosts]
    options = [
        RunOptions(config, a, tmp_path / f"bot{a}", guard=False, log=tmp_path / f"{a}.lcmlog")
        for a in (1, 2)
    ]
    try:
        async with asyncio.TaskGroup() as tg:
            for host in hosts:
                tg.create_task(host.run())
            stops = [asyncio.Event(), asyncio.Event()]
            walker = tg.create_task(run_robot(options[1], stops[1], outs[1]))
            await _until(outs[1], r"^02 t=\S+ running$")
            anchor = tg.create_task(run_robot(options[0], stops[0], outs[0]))
            await _until(outs[1], r"delivered ASCEND_START from 1 epoch=1 seq=1$")
            await _until(outs[1], r"state chain WAITING -> ASCENDING \(walk\)$")
            stops[0].set()
            await anchor
            again = asyncio.Event()
            restarted = _Output()
            tg.create_task(run_robot(options[0], again, restarted))
            await _until(restarted, r"starting bot 1 epoch=2 ")
            await _until(outs[1], r"delivered ASCEND_START from 1 epoch=2 seq=1$")
            await _until(outs[1], r"note .*event=ignored .*src=1")
            again.set()
            stops[1].set()
            await walker
            for host in hosts:
                host.unplug()
    finally:
        for host in hosts:
            host.close()
    assert "stopped; motors stopped" in outs[0].getvalue()
    assert outs[1].getvalue().count("delivered ASCEND_START") == 2
    assert (tmp_path / "bot1" / "epoch").read_text() == "2\n"
    log = lcm.EventLog(str(tmp_path / "2.lcmlog"), "r")
    channels = {e.channel for e in log}
    log.close()
    assert {"02/state", "02/base_cmd", "02/xbee"} <= channels


def _write(tmp_path: Path) -> Path:
    path = tmp_path / "swarm.toml"
    path.write_text(format_swarm_file(_config(["serial:///nonexistent/tty0", "/nonexistent/tty1"])))
    return path


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--bot", "9"], "swarm run: error: {toml}: bots: no bot 9; the file has bots 1, 2\n"),
        (["--bot", "1", "--mission", "leapfrog"], "mission: leapfrog needs at least 3 bots"),
        (["--bot", "1"], "/nonexistent/tty0"),
        (["--bot", "1", "--lcm", "udpm://300.1.1.1:7667"], "udpm://300.1.1.1:7667"),
    ],
)
def test_bad_inputs_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    toml = _write(tmp_path)
    state = ["--state-dir", str(tmp_path / "state")]
    assert main(["run", "--config", str(toml), "--no-guard", *state, *extra]) == 2
    err = capsys.readouterr().err
    assert message.format(toml=toml) in err
    assert err.startswith("swarm run: error: ")
    assert err.count("\n") == 1


def test_a_missing_swarm_file_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--bot", "1", "--config", str(tmp_path / "none.toml")]) == 2
    assert "none.toml: cannot read swarm file" in capsys.readouterr().err
