"""``run.lcmlog``: a finished mission as an LCM event log, as a logger on the robots' network
would have written it, plus the judge's poses.

:func:`write_lcm_log` writes, per robot ``<bot>`` (its name in the scene):

========================  ==========================  =========================================
channel                   type                        one event per
========================  ==========================  =========================================
``<bot>/base_cmd``        ``fearing.base_cmd``        motor command the bot sent (left, right)
``<bot>/carrier_state``   ``fearing.carrier_state``   battery report its motor board gave
``<bot>/xbee``            ``fearing.xbee``            frame its radio heard: ``rssi`` the dBm
                                                      rounded to an integer, ``addr`` the
                                                      sender's bot address
``<bot>/state``           ``swarm_msgs.state_change``  transition of one of its machines
``<bot>/pose``            ``swarm_msgs.pose``          ground-truth sample of the trace, then
                                                      the final pose at ``end_s`` (if later)
========================  ==========================  =========================================

Times: an event's log timestamp (``utime``) is the record's time in microseconds since the
mission started (the record's clock, not the wall clock, rounded to the microsecond), and
its ``header.time`` the same time in seconds. ``header.seq`` counts each channel's events
from 0. The ``fearing`` types carry the Zumy's fingerprints (``tests/test_lcmtypes.py``), so
``lcm-logplayer`` replays the motor and radio channels to the robot's own tools.

Guaranteed: the events are in time order across all channels (ties keep the order of the
table above, then of the record); the same record gives the same bytes. Not guaranteed:
the poses are ground truth, which no bot could log; they are for viewers only.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import lcm

from swarm.errors import ConfigError
from swarm.experiments.mission_record import MissionRecord
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, carrier_state, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change

__all__ = ["LOG_SUFFIXES", "channel_name", "write_lcm_log"]

LOG_SUFFIXES = ("base_cmd", "carrier_state", "xbee", "state", "pose")
"""Each robot's channels, ``<bot>/<suffix>``, in the order ties are written."""

_Event = tuple[float, str, Any]
"""(time_s, channel, message without its header)."""


def channel_name(bot: str, suffix: str) -> str:
    """The log channel ``<bot>/<suffix>``."""
    return f"{bot}/{suffix}"


def write_lcm_log(record: MissionRecord, path: Path) -> dict[str, int]:
    """Write ``record`` to the LCM log ``path`` (overwritten); return the count per channel."""
    events = sorted(_events(record), key=lambda e: e[0])
    counts: dict[str, int] = {}
    try:
        log = lcm.EventLog(str(path), "w", overwrite=True)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot write {path}: {exc}") from exc
    try:
        for time_s, channel, message in events:
            message.header.seq = counts.get(channel, 0)
            message.header.time = time_s
            counts[channel] = message.header.seq + 1
            log.write_event(round(time_s * 1e6), channel, message.encode())
    finally:
        log.close()
    return counts


def _events(record: MissionRecord) -> Iterator[_Event]:
    """Every event, grouped by kind in the table's order, each kind in the record's order."""
    for command in record.motor_commands:
        cmd = new_message(base_cmd)
        cmd.left_cmd, cmd.right_cmd = command.left, command.right
        yield command.time_s, channel_name(command.bot, "base_cmd"), cmd
    for report in record.battery:
        state = new_message(carrier_state)
        state.battery_voltage = report.voltage_v
        yield report.time_s, channel_name(report.bot, "carrier_state"), state
    for reading in record.readings:
        frame = new_message(xbee)
        frame.rssi, frame.addr = round(reading.rssi_dbm), reading.sender
        yield reading.time_s, channel_name(reading.bot, "xbee"), frame
    for change in record.states:
        moved = new_message(state_change)
        moved.bot, moved.machine, moved.trigger = change.bot, change.machine, change.trigger
        moved.source, moved.dest = change.source, change.dest
        yield change.time_s, channel_name(change.bot, "state"), moved
    yield from _poses(record)


def _poses(record: MissionRecord) -> Iterator[_Event]:
    samples = [
        (float(t), record.trace_positions_m[k], record.trace_headings_rad[k])
        for k, t in enumerate(record.trace_times_s)
    ]
    if len(record.final_positions_m) and (not samples or record.end_s > samples[-1][0]):
        samples.append((record.end_s, record.final_positions_m, record.final_headings_rad))
    for time_s, positions, headings in samples:
        for i, name in enumerate(record.names):
            where = new_message(pose)
            where.bot = name
            where.x_m, where.y_m = float(positions[i, 0]), float(positions[i, 1])
            where.heading_rad = float(headings[i])
            yield time_s, channel_name(name, "pose"), where
