"""run.lcmlog: written from a record, read back with lcm.EventLog and decoded per channel."""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import lcm
import pytest

from swarm.errors import ConfigError
from swarm.experiments.mission_log import write_lcm_log
from swarm.lcmtypes.fearing import base_cmd, carrier_state, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change
from tests.helpers.mission_record import Leg, synthetic_record

TYPES: dict[str, Any] = {
    "base_cmd": base_cmd,
    "carrier_state": carrier_state,
    "xbee": xbee,
    "state": state_change,
    "pose": pose,
}


def _read(path: Path) -> list[tuple[int, str, Any]]:
    log = lcm.EventLog(str(path), "r")
    try:
        return [
            (e.timestamp, e.channel, TYPES[e.channel.split("/")[1]].decode(e.data)) for e in log
        ]
    finally:
        log.close()


@pytest.fixture(scope="module")
def record_and_events(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, list[Any]]:
    record = synthetic_record(legs=(Leg(1, 2.0, 12.0, (6.0, 1.0)),), n_bots=3, end_s=20.25)
    path = tmp_path_factory.mktemp("log") / "run.lcmlog"
    counts = write_lcm_log(record, path)
    events = _read(path)
    assert counts == dict(Counter(channel for _, channel, _ in events))
    return record, events


def test_every_record_entry_is_one_event_on_its_bots_channel(
    record_and_events: tuple[Any, list[Any]],
) -> None:
    record, events = record_and_events
    counts = Counter(channel for _, channel, _ in events)
    expect: Counter[str] = Counter()
    expect.update(f"{c.bot}/base_cmd" for c in record.motor_commands)
    expect.update(f"{b.bot}/carrier_state" for b in record.battery)
    expect.update(f"{r.bot}/xbee" for r in record.readings)
    expect.update(f"{s.bot}/state" for s in record.states)
    expect.update({f"{name}/pose": len(record.trace_times_s) + 1 for name in record.names})
    assert counts == expect
    assert counts["02/base_cmd"] > 0
    assert counts["01/base_cmd"] == 0


def test_events_are_in_time_order_and_each_channel_counts_from_zero(
    record_and_events: tuple[Any, list[Any]],
) -> None:
    _, events = record_and_events
    stamps = [utime for utime, _, _ in events]
    assert stamps == sorted(stamps)
    seqs: dict[str, list[int]] = defaultdict(list)
    for utime, channel, message in events:
        seqs[channel].append(message.header.seq)
        assert message.header.time == pytest.approx(utime / 1e6, abs=1e-6)
    assert all(s == list(range(len(s))) for s in seqs.values())


def test_the_values_are_the_records(record_and_events: tuple[Any, list[Any]]) -> None:
    record, events = record_and_events
    frames = [(u, m) for u, c, m in events if c == "02/xbee"]
    heard = [r for r in record.readings if r.bot == "02"]
    assert [(m.rssi, m.addr) for _, m in frames] == [(round(r.rssi_dbm), r.sender) for r in heard]
    assert [u for u, _ in frames] == [round(r.time_s * 1e6) for r in heard]
    changes = [m for _, c, m in events if c == "02/state"]
    assert [(m.machine, m.source, m.dest, m.trigger) for m in changes] == [
        (s.machine, s.source, s.dest, s.trigger) for s in record.states if s.bot == "02"
    ]
    poses = [(u, m) for u, c, m in events if c == "02/pose"]
    assert poses[-1][0] == 20_250_000  # the final pose closes the series at end_s
    assert (poses[-1][1].x_m, poses[-1][1].y_m) == pytest.approx((6.0, 1.0))
    assert poses[0][1].bot == "02"
    assert (poses[0][1].x_m, poses[0][1].y_m) == pytest.approx((0.3, 0.5))
    volts = [m.battery_voltage for _, c, m in events if c == "03/carrier_state"]
    assert volts == pytest.approx([b.voltage_v for b in record.battery if b.bot == "03"])
    duties = {(m.left_cmd, m.right_cmd) for _, c, m in events if c == "02/base_cmd"}
    assert duties == {(0.5, 0.5)}


def test_an_unwritable_path_is_a_config_error(tmp_path: Path) -> None:
    record = synthetic_record(legs=(), n_bots=2, end_s=1.0)
    with pytest.raises(ConfigError, match="cannot write"):
        write_lcm_log(record, tmp_path / "missing" / "run.lcmlog")
