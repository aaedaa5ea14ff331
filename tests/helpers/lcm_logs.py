"""Hand-written LCM event logs, as ``run --bot N --log`` and ``world`` write them live.

:func:`message` builds one message of a channel's type with its header stamped as a sender
stamps it (``seq``, ``time`` in seconds); :func:`write_log` writes ``(utime, channel,
data)`` events as they are given (no sorting), so a test chooses every byte's order.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lcm

from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, carrier_state, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change

WALL_T0_US = 1_765_000_000_000_000
"""A wall-clock utime (December 2025) that live-style logs start from."""

TYPES: dict[str, Any] = {
    "base_cmd": base_cmd,
    "carrier_state": carrier_state,
    "xbee": xbee,
    "state": state_change,
    "pose": pose,
}

Event = tuple[int, str, bytes]


def message(suffix: str, seq: int, time_s: float, **fields: Any) -> bytes:
    """One encoded message of ``<bot>/<suffix>``'s type, header ``(seq, time_s)``."""
    msg = new_message(TYPES[suffix])
    msg.header.seq, msg.header.time = seq, time_s
    for name, value in fields.items():
        setattr(msg, name, value)
    return bytes(msg.encode())


def write_log(path: Path, events: Sequence[Event]) -> Path:
    """Write ``events`` to the LCM log ``path`` in the order given."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    try:
        for utime, channel, data in events:
            log.write_event(utime, channel, data)
    finally:
        log.close()
    return path
