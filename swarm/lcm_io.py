"""What every LCM user of the project does the same way: take what LCM has ready, and
read a motor command off the wire.

Guaranteed: :func:`handle_pending` never waits; :func:`decode_duties` never raises for
bytes that are not a ``fearing.base_cmd`` (it returns None).
"""

from __future__ import annotations

from typing import Any

import lcm

from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, header
from swarm.motors import MotorCommand

__all__ = ["decode_duties", "encode_duties", "handle_pending"]


def handle_pending(lc: lcm.LCM) -> None:
    """Run the handlers of every message LCM has ready, without waiting."""
    while lc.handle_timeout(0) > 0:
        pass


def decode_duties(data: bytes) -> tuple[float, float] | None:
    """``(left_cmd, right_cmd)`` of a ``fearing.base_cmd``, or None if ``data`` is not one."""
    decoder: Any = base_cmd
    try:
        msg = decoder.decode(data)
    except ValueError:
        return None
    return float(msg.left_cmd), float(msg.right_cmd)


def encode_duties(command: MotorCommand, seq: int, time_s: float) -> bytes:
    """A ``fearing.base_cmd`` of ``command`` (float32 on the wire), stamped ``seq``, ``time_s``."""
    wire = command.on_the_wire()
    msg: Any = new_message(base_cmd)
    msg.header = new_message(header)
    msg.header.seq, msg.header.time = seq, time_s
    msg.left_cmd, msg.right_cmd = wire.left, wire.right
    data: bytes = msg.encode()
    return data
