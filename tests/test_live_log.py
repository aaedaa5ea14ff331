"""The live log: LCM's event-log format, one event per fact, readable after a kill."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import lcm
import pytest

from swarm.errors import ConfigError
from swarm.lcmtypes.fearing import base_cmd, xbee
from swarm.lcmtypes.swarm_msgs import state_change
from swarm.live_log import LiveLog
from swarm.motors import MotorCommand
from swarm.rssi.readings import RssiObservation


def _events(path: Path) -> list[lcm.Event]:
    log = lcm.EventLog(str(path), "r")
    try:
        return list(log)
    finally:
        log.close()


def test_each_fact_is_one_event_on_the_table_s_channel(tmp_path: Path) -> None:
    clock = iter([100.0, 100.5, 101.25]).__next__
    log = LiveLog(tmp_path / "bot.lcmlog", clock=clock)
    log.motor_command("02", MotorCommand(0.3, -0.3))
    log.reading("02", RssiObservation(sender=1, rssi_dbm=-61, time_s=5.0, channel=0x0E))
    log.state("02", "chain", "WAITING", "WALKER_ASCENDING", "walk")
    log.close()
    events = _events(tmp_path / "bot.lcmlog")
    assert [(e.eventnum, e.timestamp, e.channel) for e in events] == [
        (0, 100_000_000, "02/base_cmd"),
        (1, 100_500_000, "02/xbee"),
        (2, 101_250_000, "02/state"),
    ]
    cmd, frame, moved = (
        base_cmd.decode(events[0].data),
        xbee.decode(events[1].data),
        state_change.decode(events[2].data),
    )
    assert (cmd.left_cmd, cmd.right_cmd) == pytest.approx((0.3, -0.3))
    assert cmd.header.time == 100.0
    assert cmd.header.seq == 0
    assert (frame.rssi, frame.addr) == (-61, 1)
    assert (moved.machine, moved.source, moved.dest, moved.trigger) == (
        "chain",
        "WAITING",
        "WALKER_ASCENDING",
        "walk",
    )


def test_a_log_written_by_a_killed_process_is_complete_to_its_last_event(tmp_path: Path) -> None:
    path = tmp_path / "killed.lcmlog"
    code = (
        "import os, signal\n"
        "from pathlib import Path\n"
        "from swarm.live_log import LiveLog\n"
        "from swarm.motors import MotorCommand\n"
        f"log = LiveLog(Path({str(path)!r}))\n"
        "for k in range(50): log.motor_command('01', MotorCommand(k / 100, 0.0))\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], check=False, env=os.environ.copy())
    assert done.returncode == -9
    events = _events(path)
    assert len(events) == 50
    assert base_cmd.decode(events[-1].data).left_cmd == pytest.approx(0.49)


def test_a_log_that_cannot_be_written_is_named(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match=r"--log .*file/x.lcmlog: cannot write the log"):
        LiveLog(tmp_path / "file" / "x.lcmlog")


def test_a_failed_write_stops_the_log_and_says_so_once(tmp_path: Path) -> None:
    said: list[str] = []
    log = LiveLog(Path("/dev/full"), on_error=said.append)
    log.motor_command("01", MotorCommand(0.1, 0.1))
    log.motor_command("01", MotorCommand(0.1, 0.1))
    assert len(said) == 1
    assert "logging stopped" in said[0]
    assert log.events == 0


def test_a_command_keeps_the_header_its_port_sent_it_with(tmp_path: Path) -> None:
    log = LiveLog(tmp_path / "bot.lcmlog", clock=lambda: 50.0)
    log.motor_command("02", MotorCommand(0.1, 0.1), (17, 42.5))
    log.motor_command("02", MotorCommand(0.0, 0.0))
    log.close()
    headers = [base_cmd.decode(e.data).header for e in _events(tmp_path / "bot.lcmlog")]
    assert [(h.seq, h.time) for h in headers] == [(17, 42.5), (1, 50.0)]
