"""The swarm file (``swarm.toml``): the bots of one swarm, their ports, the radio settings
they share, the mission, and where the key and the calibration are.

::

    # swarm.toml
    [swarm]
    lcm = "udpm://239.255.76.67:7667?ttl=1"   # the robots' LCM network (motors)
    channel = 0x0E                             # XBee CH, 0x0B..0x1A
    pan_id = 0x9999                            # XBee ID
    key_file = "swarm.key"                     # optional: the shared secret, hex, one line
    calibration_file = "calibration.toml"      # optional: python -m swarm calibrate's file

    [mission]
    kind = "explore"        # or "leapfrog"
    algorithm = "ours"      # or "paper"
    link_dbm = -80.0        # the minimal-connection level the walkers descend to
    margin_db = 3.0

    [[bots]]                # one table per bot; the roster is their order
    address = 1
    name = "/002"           # LCM channel prefix, the Zumy's id (~/zc_id): /002/base_cmd
    port = "serial:///dev/ttyUSB0?baud=57600&api=1"

Paths in the file are relative to the file's own directory. ``python -m swarm world``
writes one for its emulated robots; on robots, each Zumy gets the same file and runs
``python -m swarm run --bot N --config swarm.toml``.

Guaranteed: every problem is one :class:`~swarm.errors.ConfigError` naming the file and
the field (``swarm.toml: bots[1].address: ...``), through :mod:`swarm.config_file`; two
bots with one address or one name, a key file that is not hex of at least 16 bytes, and
radio settings the XBee refuses are such errors too. :func:`format_swarm_file` writes
what :func:`load_swarm_file` reads back to an equal :class:`SwarmConfig`.
Not guaranteed: that the ports and the LCM URL can be opened (``run`` finds out).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from swarm.actors.radio_config import RadioConfig
from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.descent_config import DEFAULT_LINK_DBM, DescentConfig
from swarm.behaviour.missions import ChainPlan, Mission
from swarm.config_file import FileSchema, fail, load_file, parse_text
from swarm.errors import ConfigError, UsageError
from swarm.motion.calibration import Calibration
from swarm.motion.calibration_file import load_calibrations

__all__ = [
    "DEFAULT_LCM_URL",
    "BotEntry",
    "MissionSettings",
    "SwarmConfig",
    "format_swarm_file",
    "load_swarm_file",
    "mission_plan",
    "parse_swarm_file",
]

DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=1"
"""LCM's own default group and port; ``ttl=1`` keeps it on the robots' subnet."""
_MIN_SECRET_BYTES = 16
_NOMINAL_RADIO = RadioConfig(address=1)


@dataclass(frozen=True, slots=True)
class BotEntry:
    """One bot of the swarm file."""

    address: int
    name: str
    port: str

    @property
    def label(self) -> str:
        return self.name or f"bot{self.address}"


@dataclass(frozen=True, slots=True)
class MissionSettings:
    """What the swarm does, as every bot knows it."""

    kind: Mission = Mission.EXPLORE
    algorithm: Algorithm = Algorithm.OURS
    link_dbm: float = DEFAULT_LINK_DBM
    margin_db: float = 3.0


@dataclass(frozen=True, slots=True)
class SwarmConfig:
    """A swarm file, checked; paths made absolute."""

    source: str
    bots: tuple[BotEntry, ...]
    lcm: str = DEFAULT_LCM_URL
    channel: int = _NOMINAL_RADIO.channel
    pan_id: int = _NOMINAL_RADIO.pan_id
    key_file: Path | None = None
    calibration_file: Path | None = None
    mission: MissionSettings = MissionSettings()

    def bot(self, address: int) -> BotEntry:
        """The entry of bot ``address``; a ConfigError naming the file if there is none."""
        for entry in self.bots:
            if entry.address == address:
                return entry
        known = ", ".join(str(b.address) for b in self.bots)
        raise ConfigError(f"{self.source}: bots: no bot {address}; the file has bots {known}")

    @property
    def roster(self) -> tuple[int, ...]:
        return tuple(b.address for b in self.bots)

    def radio(self, address: int) -> RadioConfig:
        """Bot ``address``'s radio settings."""
        return dataclasses.replace(
            _NOMINAL_RADIO, address=address, channel=self.channel, pan_id=self.pan_id
        )

    def secret(self) -> bytes | None:
        """The shared secret from the key file, or None without one."""
        if self.key_file is None:
            return None
        where = f"{self.source}: swarm.key_file"
        try:
            text = self.key_file.read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{where}: cannot read {self.key_file}: {exc}") from exc
        try:
            secret = bytes.fromhex(text)
        except ValueError as exc:
            raise ConfigError(
                f"{where}: {self.key_file} must hold the secret as hex on one line "
                f"(for example: openssl rand -hex 32)"
            ) from exc
        if len(secret) < _MIN_SECRET_BYTES:
            raise ConfigError(
                f"{where}: {self.key_file} holds {len(secret)} bytes; "
                f"a secret needs at least {_MIN_SECRET_BYTES}"
            )
        return secret

    def calibration(self, address: int) -> Calibration:
        """Bot ``address``'s motor calibration: its section of the calibration file, or
        the nominal one."""
        if self.calibration_file is None:
            return Calibration()
        return load_calibrations(self.calibration_file).get(address, Calibration())


def mission_plan(roster: tuple[int, ...], mission: MissionSettings) -> ChainPlan:
    """The :class:`ChainPlan` every bot of ``roster`` follows for ``mission``.

    The descent stops ``margin_db`` above ``link_dbm`` and confirms within that margin
    (docs/missions.md)."""
    default = DescentConfig()
    descent = dataclasses.replace(
        default, margin_db=mission.margin_db, confirm_db=min(default.confirm_db, mission.margin_db)
    )
    return ChainPlan(mission.kind, roster, mission.algorithm, mission.link_dbm, descent=descent)


class _SwarmSection(FileSchema):
    lcm: str = DEFAULT_LCM_URL
    channel: int = _NOMINAL_RADIO.channel
    pan_id: int = _NOMINAL_RADIO.pan_id
    key_file: str | None = None
    calibration_file: str | None = None


class _MissionSection(FileSchema):
    kind: Literal["explore", "leapfrog"] = "explore"
    algorithm: Literal["ours", "paper"] = "ours"
    link_dbm: Annotated[float, Field(ge=-100, le=-30)] = DEFAULT_LINK_DBM
    margin_db: Annotated[float, Field(ge=0, le=20)] = 3.0


class _BotSection(FileSchema):
    address: int = Field(ge=1, le=0xFFFD)
    name: str = ""
    port: str = Field(min_length=1)


class _SwarmFile(FileSchema):
    swarm: _SwarmSection = _SwarmSection()
    mission: _MissionSection = _MissionSection()
    bots: list[_BotSection] = Field(min_length=2)


def _resolve(base: Path, value: str | None) -> Path | None:
    if value is None or value == "":
        return None
    path = Path(value).expanduser()
    return path if path.is_absolute() else base / path


def _checked(file: _SwarmFile, source: str, base: Path) -> SwarmConfig:
    addresses: dict[int, int] = {}
    names: dict[str, int] = {}
    bots = []
    for i, section in enumerate(file.bots):
        entry = BotEntry(section.address, section.name, section.port)
        if entry.address in addresses:
            fail(
                source,
                f"bots[{i}].address",
                f"bot {entry.address} is bots[{addresses[entry.address]}] already",
            )
        if entry.label in names:
            fail(
                source,
                f"bots[{i}].name",
                f"{entry.label!r} is bots[{names[entry.label]}]'s name already",
            )
        if not entry.label.isprintable() or any(c.isspace() for c in entry.label):
            fail(source, f"bots[{i}].name", f"{entry.label!r} cannot prefix an LCM channel")
        addresses[entry.address], names[entry.label] = i, i
        bots.append(entry)
    mission = MissionSettings(
        Mission(file.mission.kind),
        Algorithm(file.mission.algorithm),
        file.mission.link_dbm,
        file.mission.margin_db,
    )
    config = SwarmConfig(
        source,
        tuple(bots),
        lcm=file.swarm.lcm,
        channel=file.swarm.channel,
        pan_id=file.swarm.pan_id,
        key_file=_resolve(base, file.swarm.key_file),
        calibration_file=_resolve(base, file.swarm.calibration_file),
        mission=mission,
    )
    try:
        config.radio(bots[0].address)
    except UsageError as exc:
        fail(source, "swarm", str(exc))
    try:
        mission_plan(config.roster, mission)
    except UsageError as exc:
        fail(source, "mission", str(exc))
    return config


def parse_swarm_file(
    text: str | bytes, source: str = "<swarm file>", base: Path | None = None
) -> SwarmConfig:
    """The swarm described by ``text``; relative paths are taken from ``base``."""
    return _checked(parse_text(text, _SwarmFile, source), source, base or Path.cwd())


def load_swarm_file(path: str | Path) -> SwarmConfig:
    """The swarm file at ``path``."""
    source = str(path)
    file = load_file(path, _SwarmFile, kind="swarm")
    return _checked(file, source, Path(path).resolve().parent)


def format_swarm_file(config: SwarmConfig, *, comment: str = "") -> str:
    """The text of a swarm file for ``config`` (paths written as given)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines += [
        "[swarm]",
        f"lcm = {json.dumps(config.lcm)}",
        f"channel = {config.channel:#04x}",
        f"pan_id = {config.pan_id:#06x}",
    ]
    if config.key_file is not None:
        lines.append(f"key_file = {json.dumps(str(config.key_file))}")
    if config.calibration_file is not None:
        lines.append(f"calibration_file = {json.dumps(str(config.calibration_file))}")
    m = config.mission
    lines += [
        "",
        "[mission]",
        f"kind = {json.dumps(m.kind.value)}",
        f"algorithm = {json.dumps(m.algorithm.value)}",
        f"link_dbm = {float(m.link_dbm)!r}",
        f"margin_db = {float(m.margin_db)!r}",
    ]
    for bot in config.bots:
        lines += [
            "",
            "[[bots]]",
            f"address = {bot.address}",
            f"name = {json.dumps(bot.name)}",
            f"port = {json.dumps(bot.port)}",
        ]
    return "\n".join(lines) + "\n"
