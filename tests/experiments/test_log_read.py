"""Reading logs back: sim's log from a record, live-style logs merged, bad content counted."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.errors import ConfigError
from swarm.experiments.log_read import read_logs, split_channel
from swarm.experiments.mission_log import write_lcm_log
from tests.helpers.lcm_logs import WALL_T0_US, message, write_log
from tests.helpers.mission_record import Leg, synthetic_record

T0_S = WALL_T0_US / 1e6
MAGIC = b"\xed\xa1\xda\x01"


def test_a_sim_log_reads_back_as_its_record(tmp_path: Path) -> None:
    record = synthetic_record(legs=(Leg(1, 2.0, 12.0, (6.0, 1.0)),), n_bots=3, end_s=20.25)
    path = tmp_path / "run.lcmlog"
    counts = write_lcm_log(record, path)
    replay = read_logs([path])
    assert replay.channels == counts
    assert replay.bots == record.names
    assert not replay.wall_clock
    assert replay.origin_utime == 0
    assert replay.end_s == pytest.approx(20.25)
    assert [(s.time_s, s.bot, s.machine, s.source, s.dest, s.trigger) for s in replay.states] == [
        (pytest.approx(s.time_s), s.bot, s.machine, s.source, s.dest, s.trigger)
        for s in record.states
    ]
    assert len(replay.readings) == len(record.readings)
    assert {(r.bot, r.sender, r.rssi_dbm) for r in replay.readings} == {
        (r.bot, r.sender, r.rssi_dbm) for r in record.readings
    }
    assert [(c.bot, c.left, c.right) for c in replay.motor_commands] == [
        (c.bot, c.left, c.right) for c in record.motor_commands
    ]
    assert len(replay.poses) == 3 * (len(record.trace_times_s) + 1)
    assert replay.poses[-1].time_s == pytest.approx(20.25)
    assert replay.as_json()["unknown"] == replay.as_json()["duplicates"] == 0


def _bot_log(path: Path) -> Path:
    """02's own log: what it heard, what it sent, its chain; plus a channel not in the table."""
    us = WALL_T0_US
    return write_log(
        path,
        [
            (us + 1_000_000, "02/xbee", message("xbee", 0, T0_S + 1.0, rssi=-60, addr=1)),
            (us + 1_500_000, "02/state", _state(0, T0_S + 1.5, "WAITING", "ASCENDING")),
            (us + 2_000_000, "02/base_cmd", _cmd(0, T0_S + 2.0, 0.4)),
            (us + 2_100_000, "02/base_cmd", _cmd(1, T0_S + 2.1, 0.0)),
            (us + 2_200_000, "02/debug", b"anything"),
            (us + 3_000_000, "02/xbee", message("xbee", 1, T0_S + 3.0, rssi=-61, addr=1)),
        ],
    )


def _world_log(path: Path) -> Path:
    """The world's log: poses, and 02's base_cmd as it received them (later utimes)."""
    us = WALL_T0_US
    return write_log(
        path,
        [
            (us + 500_000, "02/pose", message("pose", 0, T0_S + 0.5, bot="02", x_m=1.0)),
            (us + 2_003_000, "02/base_cmd", _cmd(0, T0_S + 2.0, 0.4)),
            (us + 2_103_000, "02/base_cmd", _cmd(1, T0_S + 2.1, 0.0)),
            (us + 2_500_000, "02/pose", message("pose", 1, T0_S + 2.5, bot="02", x_m=1.2)),
            (us + 2_600_000, "01/carrier_state", message("carrier_state", 0, T0_S + 2.6)),
        ],
    )


def _cmd(seq: int, time_s: float, duty: float) -> bytes:
    return message("base_cmd", seq, time_s, left_cmd=duty, right_cmd=duty)


def _state(seq: int, time_s: float, source: str, dest: str) -> bytes:
    return message(
        "state", seq, time_s, bot="02", machine="chain", source=source, dest=dest, trigger="go"
    )


def test_live_logs_merge_on_the_wall_clock_and_a_shared_channel_is_drawn_once(
    tmp_path: Path,
) -> None:
    bot, world = _bot_log(tmp_path / "bot02.lcmlog"), _world_log(tmp_path / "world.lcmlog")
    replay = read_logs([bot, world])
    assert replay.wall_clock
    assert replay.origin_utime == WALL_T0_US + 500_000
    assert replay.bots == ("01", "02")
    assert replay.end_s == pytest.approx(2.5)
    assert [(c.time_s, c.left) for c in replay.motor_commands] == [
        (pytest.approx(1.5), pytest.approx(0.4)),
        (pytest.approx(1.6), 0.0),
    ]
    assert replay.channels["02/base_cmd"] == 2
    assert [log.duplicates for log in replay.logs] == [0, 2]
    assert [p.x_m for p in replay.poses] == [1.0, 1.2]
    assert [s.time_s for s in replay.states] == [pytest.approx(1.0)]
    assert replay.logs[0].unknown == {"02/debug": 1}
    assert replay.warnings == []
    swapped = read_logs([world, bot])  # the earliest copy is kept, whichever log is first
    assert swapped.motor_commands == replay.motor_commands
    assert [log.duplicates for log in swapped.logs] == [2, 0]


def test_one_log_keeps_every_event_even_with_identical_headers(tmp_path: Path) -> None:
    same = _cmd(0, 0.0, 0.3)
    path = write_log(tmp_path / "a.lcmlog", [(WALL_T0_US + k, "02/base_cmd", same) for k in (5, 9)])
    assert len(read_logs([path]).motor_commands) == 2
    assert read_logs([path, path]).as_json()["duplicates"] == 2


def test_undecodable_events_and_unreadable_stretches_are_counted(tmp_path: Path) -> None:
    events = [
        (WALL_T0_US + k * 100_000, "02/xbee", message("xbee", k, T0_S + k / 10, rssi=-50, addr=1))
        for k in range(10)
    ]
    events[2] = (events[2][0], "02/xbee", message("pose", 2, 0.0))  # the wrong type
    events[3] = (events[3][0], "02/state", b"\x00\x01")  # truncated
    path = write_log(tmp_path / "bad.lcmlog", events)
    data = bytearray(path.read_bytes())
    starts = [i for i in range(len(data) - 3) if data[i : i + 4] == MAGIC]
    data[starts[7] : starts[7] + 4] = b"XXXX"  # the 8th event's sync word
    path.write_bytes(bytes(data))
    replay = read_logs([path])
    log = replay.logs[0]
    assert (log.undecodable, log.corrupt) == (2, 1)
    # lcm checks the sync word after an event, so the 7th goes with the 8th
    assert [round(r.time_s * 10) for r in replay.readings] == [0, 1, 4, 5, 8, 9]
    assert len(replay.warnings) == 2


@pytest.mark.parametrize(
    ("content", "expected"),
    [(b"", "empty file"), (b"not a log at all\n" * 4, "not an LCM event log")],
)
def test_a_file_that_is_no_log_is_a_config_error_naming_it(
    tmp_path: Path, content: bytes, expected: str
) -> None:
    good = _bot_log(tmp_path / "good.lcmlog")
    bad = tmp_path / "bad.lcmlog"
    bad.write_bytes(content)
    with pytest.raises(ConfigError, match=f"{bad}: {expected}"):
        read_logs([good, bad])
    with pytest.raises(ConfigError, match=f"{tmp_path / 'nope'}: does not exist"):
        read_logs([good, tmp_path / "nope"])
    with pytest.raises(ConfigError, match="folder"):
        read_logs([tmp_path])


def test_channels_outside_the_table_are_not_split() -> None:
    assert split_channel("02/xbee") == ("02", "xbee")
    assert split_channel("a/b/pose") == ("a/b", "pose")
    assert split_channel("xbee") is None
    assert split_channel("/xbee") is None
    assert split_channel("02/debug") is None
