"""A running bot's LCM event log (``run --log FILE``): the frames it heard, the motor
commands it sent and its machines' state changes, as they happen.

Channels and types follow :mod:`swarm.experiments.mission_log` (the one table every log
of this project follows): ``<bot>/xbee`` (``fearing.xbee``: ``rssi`` in dBm, ``addr`` the
sender's bot address), ``<bot>/base_cmd`` (``fearing.base_cmd``), ``<bot>/state``
(``swarm_msgs.state_change``). An event's timestamp is the wall clock in microseconds, as
``lcm-logger`` writes it, so logs of several bots and of ``world`` merge on one clock;
``header.seq`` counts each channel's events from 0 and ``header.time`` is the wall clock
in seconds, except on ``<bot>/base_cmd`` over LCM, which keeps the header the motor port
sent (so a command in this log and in the world's is known for one).

The file is LCM's event-log format (read by ``lcm.EventLog``, ``lcm-logplayer``), written
here rather than through ``lcm.EventLog`` so that every event reaches the kernel as it is
written: a bot killed with SIGKILL leaves a log complete up to its last event.

Guaranteed: the log is readable after any kill; it never blocks the bot for longer than a
``write`` to a local file. A log that cannot be opened is a
:class:`~swarm.errors.ConfigError` naming it; a write that fails later (disk full) stops
the logging, reported once through ``on_error``, and never stops the bot.
Not guaranteed: events are in the order they were logged, which is time order up to the
clock's own steps (the wall clock can be set back).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from swarm.errors import ConfigError
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, header, xbee
from swarm.lcmtypes.swarm_msgs import state_change
from swarm.motors import MotorCommand
from swarm.rssi.readings import RssiObservation

__all__ = ["LiveLog"]

_SYNC = 0xEDA1DA01
_EVENT_HEADER = struct.Struct(">IqqII")


class LiveLog:
    """One bot's live log at ``path``; also the bot's :class:`swarm.bot.Taps`."""

    def __init__(
        self,
        path: Path,
        *,
        clock: Callable[[], float] = time.time,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.path = path
        self._clock = clock
        self._on_error = on_error
        self._events = 0
        self._seq: dict[str, int] = {}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: BinaryIO | None = path.open("wb", buffering=0)
        except OSError as exc:
            raise ConfigError(f"--log {path}: cannot write the log: {exc}") from exc

    @property
    def events(self) -> int:
        """Events written so far."""
        return self._events

    def reading(self, bot: str, obs: RssiObservation) -> None:
        frame = new_message(xbee)
        frame.rssi, frame.addr = round(obs.rssi_dbm), obs.sender
        self._write(f"{bot}/xbee", frame)

    def motor_command(
        self, bot: str, command: MotorCommand, stamp: tuple[int, float] | None = None
    ) -> None:
        """One command sent; ``stamp`` is the header the port sent it with, kept so that
        ``replay`` knows it for the one the world heard."""
        cmd = new_message(base_cmd)
        wire = command.on_the_wire()
        cmd.left_cmd, cmd.right_cmd = wire.left, wire.right
        self._write(f"{bot}/base_cmd", cmd, stamp)

    def state(self, bot: str, machine: str, source: str, dest: str, trigger: str) -> None:
        """One state change of one of the bot's machines."""
        moved = new_message(state_change)
        moved.bot, moved.machine, moved.trigger = bot, machine, trigger
        moved.source, moved.dest = source, dest
        self._write(f"{bot}/state", moved)

    def close(self) -> None:
        file, self._file = self._file, None
        if file is not None:
            file.close()

    def _write(self, channel: str, message: Any, stamp: tuple[int, float] | None = None) -> None:
        if self._file is None:
            return
        now_s = self._clock()
        seq = self._seq.get(channel, 0)
        self._seq[channel] = seq + 1
        message.header = new_message(header)
        message.header.seq, message.header.time = stamp or (seq, now_s)
        data: bytes = message.encode()
        name = channel.encode()
        record = _EVENT_HEADER.pack(_SYNC, self._events, round(now_s * 1e6), len(name), len(data))
        try:
            self._file.write(record + name + data)
        except OSError as exc:
            self.close()
            if self._on_error is not None:
                self._on_error(f"--log {self.path}: logging stopped: {exc}")
            return
        self._events += 1
