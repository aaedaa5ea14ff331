"""Reading LCM event logs of the swarm back: :func:`read_logs` merges one or more logs into a
:class:`Replay`.

A log is any file ``lcm.EventLog`` reads whose channels follow the table of
:mod:`swarm.experiments.mission_log`, ``<bot>/<suffix>``: ``sim``'s ``run.lcmlog`` (times
from 0), a bot's own log from ``run --bot N --log FILE`` and ``world``'s (both wall-clock
``utime`` in µs, as ``lcm-logger`` writes it). Every event of every log is read; each one on
a known channel is decoded with its type (``base_cmd``, ``carrier_state``, ``xbee``,
``state``, ``pose``) into the records of :mod:`swarm.experiments.mission_record` (and
:class:`Pose`), on one time axis: seconds since the earliest event of all the logs.

Merging: the events of all logs are ordered by ``utime`` (ties keep the order of the logs as
given, then of each log). One message logged twice, by two logs (a bot's log and the
world's both carry ``<bot>/base_cmd``), is kept once: an event is dropped when an event of
**another** log on the same channel carries the same sender's stamp, ``(header.seq,
header.time)``; the earliest copy is kept. Within one log nothing is dropped (its logger
wrote each event it saw), so a sender that leaves its headers at zero loses nothing unless
two logs hold it.

Bad content is counted, never raised: an event on a channel outside the table
(``unknown``), an event on a known channel that does not decode (``undecodable``: a wrong
type, truncated data), and an unreadable stretch of a file (``corrupt``: the reader skips to
the next event's sync word and goes on). Bad files are a :class:`~swarm.errors.ConfigError`
naming the file: missing or unreadable, empty, or not an LCM log (no event read at all).

Guaranteed: the same logs, given in the same order, give the same :class:`Replay`; every
list in it is in time order. Not guaranteed: that a sim log and a wall-clock log given
together mean anything on one axis (:attr:`Replay.warnings` says so); that an event cut off
at the very end of a file is noticed (``lcm`` drops it silently).
"""

from __future__ import annotations

import heapq
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from struct import error as struct_error
from typing import Any

import lcm

from swarm.errors import ConfigError
from swarm.experiments.mission_log import LOG_SUFFIXES
from swarm.experiments.mission_record import (
    BatteryReport,
    MotorCommandSent,
    Reading,
    StateChange,
)
from swarm.lcmtypes.fearing import base_cmd, carrier_state, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change

__all__ = [
    "WALL_CLOCK_US",
    "LogSummary",
    "Pose",
    "Replay",
    "check_logs",
    "read_logs",
    "split_channel",
]

WALL_CLOCK_US = 10**15
"""A ``utime`` at or above this (2001-09-09) is taken for the wall clock, below it for a
clock that started at 0 (a sim log)."""

_TYPES: dict[str, Any] = {
    "base_cmd": base_cmd,
    "carrier_state": carrier_state,
    "xbee": xbee,
    "state": state_change,
    "pose": pose,
}
assert tuple(_TYPES) == LOG_SUFFIXES

Progress = Callable[[int, int], None]
"""Called as ``(bytes read, bytes in all logs)`` while reading."""

_PROGRESS_EVERY = 20_000


@dataclass(frozen=True, slots=True)
class Pose:
    """Bot ``bot`` was at (``x_m``, ``y_m``) facing ``heading_rad`` (ground truth)."""

    time_s: float
    bot: str
    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class LogSummary:
    """What one file held."""

    path: Path
    events: int
    """Events read (every one, known or not)."""
    first_utime: int
    last_utime: int
    channels: dict[str, int]
    """Events per known channel, duplicates included."""
    unknown: dict[str, int]
    """Events per channel outside the table."""
    undecodable: int
    corrupt: int
    """Unreadable stretches skipped."""
    duplicates: int
    """Events dropped as copies of another log's."""

    @property
    def wall_clock(self) -> bool:
        return self.first_utime >= WALL_CLOCK_US


@dataclass(slots=True)
class Replay:
    """The logs merged; see the module docstring."""

    logs: tuple[LogSummary, ...]
    origin_utime: int
    """The earliest event's ``utime``: time 0 of every ``time_s``."""
    end_s: float
    """The latest event's time."""
    bots: tuple[str, ...]
    """Every ``<bot>`` of a known channel, sorted."""
    channels: dict[str, int] = field(default_factory=dict)
    """Events kept per known channel (after dropping duplicates)."""
    states: list[StateChange] = field(default_factory=list)
    readings: list[Reading] = field(default_factory=list)
    motor_commands: list[MotorCommandSent] = field(default_factory=list)
    battery: list[BatteryReport] = field(default_factory=list)
    poses: list[Pose] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def wall_clock(self) -> bool:
        return self.origin_utime >= WALL_CLOCK_US

    def as_json(self) -> dict[str, Any]:
        """What was read, for ``replay.json``."""
        return {
            "logs": [_log_json(s) for s in self.logs],
            "clock": "wall" if self.wall_clock else "from 0",
            "origin_utime": self.origin_utime,
            "span_s": round(self.end_s, 6),
            "bots": list(self.bots),
            "channels": dict(sorted(self.channels.items())),
            "events": sum(s.events for s in self.logs),
            "unknown": sum(sum(s.unknown.values()) for s in self.logs),
            "undecodable": sum(s.undecodable for s in self.logs),
            "corrupt": sum(s.corrupt for s in self.logs),
            "duplicates": sum(s.duplicates for s in self.logs),
            "warnings": list(self.warnings),
        }


def _log_json(log: LogSummary) -> dict[str, Any]:
    return {
        "path": str(log.path),
        "events": log.events,
        "first_utime": log.first_utime,
        "last_utime": log.last_utime,
        "channels": dict(sorted(log.channels.items())),
        "unknown": dict(sorted(log.unknown.items())),
        "undecodable": log.undecodable,
        "corrupt": log.corrupt,
        "duplicates": log.duplicates,
    }


def split_channel(channel: str) -> tuple[str, str] | None:
    """``(bot, suffix)`` of a channel of the table, or None for any other channel."""
    bot, sep, suffix = channel.rpartition("/")
    if not sep or not bot or suffix not in _TYPES:
        return None
    return bot, suffix


@dataclass(slots=True)
class _Tally:
    events: int = 0
    first_utime: int = -1
    last_utime: int = -1
    channels: Counter[str] = field(default_factory=Counter)
    unknown: Counter[str] = field(default_factory=Counter)
    undecodable: int = 0
    corrupt: int = 0
    duplicates: int = 0


_Decoded = tuple[int, int, int, str, Any]
"""(utime, log index, position in the log, channel, decoded message)."""


def read_logs(paths: Sequence[Path], progress: Progress | None = None) -> Replay:
    """Read and merge ``paths`` (see the module docstring)."""
    check_logs(paths)
    logs = [_open(path) for path in paths]
    total = sum(log.size() for log in logs)
    tallies = [_Tally() for _ in paths]
    streams: list[list[_Decoded]] = []
    done = 0
    for index, (log, tally) in enumerate(zip(logs, tallies, strict=True)):
        try:
            streams.append(sorted(_decoded(log, index, tally, done, total, progress)))
        finally:
            done += log.size()
            log.close()
        if tally.events == 0:
            raise ConfigError(_empty_message(paths[index], log_size=_size(paths[index])))
    if progress is not None:
        progress(total, total)
    return _merge(paths, streams, tallies)


def check_logs(paths: Sequence[Path]) -> None:
    """A ConfigError naming the first of ``paths`` that is not a file (before any work)."""
    if not paths:
        raise ConfigError("no log given")
    for path in paths:
        if not path.is_file():
            what = "is a folder, not a log" if path.is_dir() else "does not exist"
            raise ConfigError(f"{path}: {what}")


def _open(path: Path) -> lcm.EventLog:
    check_logs([path])
    try:
        return lcm.EventLog(str(path), "r")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: cannot read it: {exc}") from exc


def _size(path: Path) -> int:
    return path.stat().st_size


def _empty_message(path: Path, *, log_size: int) -> str:
    if log_size == 0:
        return f"{path}: empty file, no LCM events"
    return f"{path}: not an LCM event log (no event found in {log_size} bytes)"


def _decoded(
    log: lcm.EventLog, index: int, tally: _Tally, done: int, total: int, progress: Progress | None
) -> Iterator[_Decoded]:
    for position, event in enumerate(_events(log, tally)):
        if progress is not None and position % _PROGRESS_EVERY == 0:
            progress(done + log.tell(), total)
        tally.events += 1
        utime = int(event.timestamp)
        tally.first_utime = utime if tally.first_utime < 0 else min(tally.first_utime, utime)
        tally.last_utime = max(tally.last_utime, utime)
        parts = split_channel(event.channel)
        if parts is None:
            tally.unknown[event.channel] += 1
            continue
        try:
            message = _TYPES[parts[1]].decode(event.data)
        except (ValueError, KeyError, IndexError, UnicodeDecodeError, struct_error):
            tally.undecodable += 1
            continue
        tally.channels[event.channel] += 1
        yield utime, index, position, event.channel, message


def _events(log: lcm.EventLog, tally: _Tally) -> Iterator[lcm.Event]:
    """Every readable event; past an unreadable stretch, on from the next sync word."""
    size = log.size()
    while True:
        event = log.read_next_event()
        if event is not None:
            yield event
            continue
        stopped = log.tell()
        if stopped >= size:
            return
        tally.corrupt += 1
        log.seek(stopped + 1)
        if log.tell() <= stopped:
            return


def _merge(paths: Sequence[Path], streams: list[list[_Decoded]], tallies: list[_Tally]) -> Replay:
    origin = min(t.first_utime for t in tallies)
    end = max(t.last_utime for t in tallies)
    replay = Replay(logs=(), origin_utime=origin, end_s=(end - origin) / 1e6, bots=())
    holders = Counter(c for t in tallies for c in t.channels)
    shared = {c for c, n in holders.items() if n > 1}
    seen: dict[tuple[str, int, float], int] = {}
    kept: Counter[str] = Counter()
    for utime, index, _, channel, message in heapq.merge(*streams):
        if channel in shared:
            stamp = (channel, int(message.header.seq), float(message.header.time))
            if seen.setdefault(stamp, index) != index:
                tallies[index].duplicates += 1
                continue
        kept[channel] += 1
        _add(replay, (utime - origin) / 1e6, channel, message)
    replay.channels = dict(kept)
    replay.bots = tuple(sorted({c.rpartition("/")[0] for t in tallies for c in t.channels}))
    replay.logs = tuple(_summary(p, t) for p, t in zip(paths, tallies, strict=True))
    replay.warnings = _warnings(replay.logs)
    return replay


def _add(replay: Replay, time_s: float, channel: str, message: Any) -> None:
    bot, _, suffix = channel.rpartition("/")
    if suffix == "xbee":
        replay.readings.append(Reading(time_s, bot, int(message.addr), float(message.rssi)))
    elif suffix == "base_cmd":
        replay.motor_commands.append(
            MotorCommandSent(time_s, bot, float(message.left_cmd), float(message.right_cmd))
        )
    elif suffix == "state":
        replay.states.append(
            StateChange(time_s, bot, message.machine, message.source, message.dest, message.trigger)
        )
    elif suffix == "carrier_state":
        replay.battery.append(BatteryReport(time_s, bot, float(message.battery_voltage)))
    else:
        replay.poses.append(
            Pose(time_s, bot, float(message.x_m), float(message.y_m), float(message.heading_rad))
        )


def _summary(path: Path, tally: _Tally) -> LogSummary:
    return LogSummary(
        path=path,
        events=tally.events,
        first_utime=tally.first_utime,
        last_utime=tally.last_utime,
        channels=dict(tally.channels),
        unknown=dict(tally.unknown),
        undecodable=tally.undecodable,
        corrupt=tally.corrupt,
        duplicates=tally.duplicates,
    )


def _warnings(logs: Sequence[LogSummary]) -> list[str]:
    out: list[str] = []
    if len({log.wall_clock for log in logs}) > 1:
        out.append("logs on the wall clock and logs from 0 mixed: their times do not line up")
    for log in logs:
        if log.corrupt:
            out.append(f"{log.path}: {log.corrupt} unreadable stretch(es) skipped")
        if log.undecodable:
            out.append(f"{log.path}: {log.undecodable} event(s) did not decode")
    return out
