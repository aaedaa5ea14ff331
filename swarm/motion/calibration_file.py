"""The calibration file: one TOML section per bot, read and written here.

::

    # swarm motor calibration (python -m swarm calibrate)
    [bot.2]
    trim = 0.0613
    deadband_duty = 0.02
    speed_m_s_per_duty = 0.7291
    saturation_speed_m_s = 0.5702
    turn_track_m = 0.0871
    reference_voltage_v = 8.31
    max_compensation = 1.3

A section names the bot's address (``[bot.2]``; any base, ``[bot.0x0E]``); each field is
a :class:`~swarm.motion.calibration.Calibration` field, units in the names. A field left
out takes the nominal value. The file is read through :mod:`swarm.config_file`, so a bad
file is one :class:`~swarm.errors.ConfigError` naming the file and the field
(``cal.toml: bot.2.trim: must be within (-0.5, 0.5), got 0.9``), and so is a bot named
twice (``[bot.2]`` and ``[bot.0x02]``).

:func:`format_calibrations` writes what :func:`parse_calibrations` reads back to equal
values (floats are written with ``repr``, which round-trips). :func:`update_calibration`
replaces one bot's section and keeps the others' values; comments in the file are not
kept.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path

from pydantic import Field

from swarm.config_file import FileSchema, fail, load_file, parse_text
from swarm.errors import ConfigError
from swarm.motion.calibration import Calibration, field_problem

__all__ = [
    "format_calibrations",
    "load_calibrations",
    "parse_calibrations",
    "update_calibration",
    "write_calibrations",
]

_HEADER = "# swarm motor calibration, one section per bot (python -m swarm calibrate)\n"
_NOMINAL = Calibration()


class _BotFile(FileSchema):
    trim: float = _NOMINAL.trim
    deadband_duty: float = _NOMINAL.deadband_duty
    speed_m_s_per_duty: float = _NOMINAL.speed_m_s_per_duty
    saturation_speed_m_s: float = _NOMINAL.saturation_speed_m_s
    turn_track_m: float = _NOMINAL.turn_track_m
    reference_voltage_v: float = _NOMINAL.reference_voltage_v
    max_compensation: float = _NOMINAL.max_compensation


class CalibrationFile(FileSchema):
    """The schema of a calibration file (see the module docstring)."""

    bot: dict[str, _BotFile] = Field(default_factory=dict)


def _address(key: str, source: str) -> int:
    try:
        value = int(key, 0)
    except ValueError:
        try:
            value = int(key, 10)
        except ValueError:
            fail(source, f"bot.{key}", "a section must be named by the bot's address, like [bot.2]")
    if not 0 <= value <= 0xFFFD:
        fail(source, f"bot.{key}", f"a bot address must be within 0..0xFFFD, got {value}")
    return value


def _to_calibrations(file: CalibrationFile, source: str) -> dict[int, Calibration]:
    out: dict[int, Calibration] = {}
    for key, section in file.bot.items():
        address = _address(key, source)
        if address in out:
            fail(source, f"bot.{key}", f"bot {address} has a section already")
        values = {f.name: getattr(section, f.name) for f in fields(Calibration)}
        for name, value in values.items():
            problem = field_problem(name, value)
            if problem is not None:
                fail(source, f"bot.{key}.{name}", problem)
        out[address] = Calibration(**values)
    return out


def parse_calibrations(text: str | bytes, source: str = "<calibration>") -> dict[int, Calibration]:
    """Every bot's calibration in a calibration file's ``text``, by address."""
    return _to_calibrations(parse_text(text, CalibrationFile, source), source)


def load_calibrations(path: str | Path) -> dict[int, Calibration]:
    """Every bot's calibration in the file at ``path``, by address."""
    return _to_calibrations(load_file(path, CalibrationFile, kind="calibration"), str(path))


def _number(value: float) -> str:
    if not math.isfinite(value):
        raise ConfigError(f"cannot write a non-finite calibration value {value!r}")
    return repr(float(value))


def format_calibrations(calibrations: Mapping[int, Calibration]) -> str:
    """The text of a calibration file holding ``calibrations``, bots in address order."""
    parts = [_HEADER]
    for address in sorted(calibrations):
        calibration = calibrations[address]
        parts.append(f"\n[bot.{address}]\n")
        for f in fields(Calibration):
            parts.append(f"{f.name} = {_number(getattr(calibration, f.name))}\n")
    return "".join(parts)


def write_calibrations(path: str | Path, calibrations: Mapping[int, Calibration]) -> None:
    """Write the file at ``path`` (atomically: a reader sees the old file or the new)."""
    target = Path(path)
    text = format_calibrations(calibrations)
    try:
        fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as out:
                out.write(text)
            os.replace(temp, target)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise ConfigError(
            f"{target}: cannot write the calibration file: {exc.strerror or exc}"
        ) from exc


def update_calibration(path: str | Path, address: int, calibration: Calibration) -> None:
    """Set bot ``address``'s section of the file at ``path`` (made if missing)."""
    target = Path(path)
    existing = load_calibrations(target) if target.exists() else {}
    existing[address] = calibration
    write_calibrations(target, existing)
