"""The swarm file: read, written back equal, and every mistake named by file and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.behaviour.missions import Mission
from swarm.errors import ConfigError
from swarm.swarm_file import (
    BotEntry,
    MissionSettings,
    SwarmConfig,
    format_swarm_file,
    load_swarm_file,
    parse_swarm_file,
)

GOOD = """\
[swarm]
lcm = "udpm://239.255.76.67:7667?ttl=0"
channel = 0x0C
pan_id = 0x3332
calibration_file = "cal.toml"

[mission]
kind = "leapfrog"
link_dbm = -60

[[bots]]
address = 1
name = "01"
port = "serial:///dev/ttyUSB0?baud=57600&api=1"

[[bots]]
address = 2
port = "serial:///dev/ttyUSB1"

[[bots]]
address = 3
name = "r3"
port = "serial:///dev/ttyUSB2"

[[bots]]
address = 4
name = "/004"
port = "serial:///dev/ttyUSB3"
"""


def test_a_swarm_file_is_read_with_paths_from_its_own_directory(tmp_path: Path) -> None:
    path = tmp_path / "swarm.toml"
    path.write_text(GOOD)
    config = load_swarm_file(path)
    assert config.roster == (1, 2, 3, 4)
    assert config.bot(4).label == "/004"
    assert config.bot(2).label == "bot2"
    assert config.calibration_file == tmp_path / "cal.toml"
    assert config.mission == MissionSettings(Mission.LEAPFROG, link_dbm=-60.0)
    assert config.radio(3).channel == 0x0C
    assert config.radio(3).pan_id == 0x3332
    assert config.radio(3).address == 3


def test_what_format_writes_reads_back_equal() -> None:
    config = SwarmConfig(
        "x.toml",
        (BotEntry(1, "01", "serial:///dev/pts/4?baud=57600&api=1"), BotEntry(7, "", "/dev/x")),
        lcm="memq://",
        mission=MissionSettings(link_dbm=-55.0, margin_db=2.0),
    )
    assert parse_swarm_file(format_swarm_file(config, comment="a\nb"), "x.toml") == config


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("address = 2", "address = 1"), "swarm.toml: bots[1].address: bot 1 is bots[0] already"),
        (('name = "r3"', 'name = "01"'), "swarm.toml: bots[2].name: '01' is bots[0]'s name"),
        (('name = "r3"', 'name = "a b"'), "swarm.toml: bots[2].name: 'a b' cannot prefix"),
        (("channel = 0x0C", "channel = 0x40"), "swarm.toml: swarm: channel must be"),
        (("link_dbm = -60", "link_dbm = -10"), "swarm.toml: mission.link_dbm"),
        (('kind = "leapfrog"', 'kind = "walk"'), "swarm.toml: mission.kind"),
        (("[[bots]]\naddress = 3", "[[bot]]\naddress = 3"), "swarm.toml: bot"),
        (('port = "serial:///dev/ttyUSB1"', 'port = ""'), "swarm.toml: bots[1].port"),
    ],
)
def test_every_mistake_names_the_file_and_the_field(
    tmp_path: Path, change: tuple[str, str], message: str
) -> None:
    path = tmp_path / "swarm.toml"
    path.write_text(GOOD.replace(*change))
    with pytest.raises(ConfigError) as caught:
        load_swarm_file(path)
    assert str(caught.value).startswith(str(tmp_path / message))


def test_a_leapfrog_of_two_bots_is_refused_as_the_mission(tmp_path: Path) -> None:
    path = tmp_path / "swarm.toml"
    path.write_text(GOOD.split("[[bots]]\naddress = 3")[0])
    with pytest.raises(ConfigError, match=r"swarm.toml: mission: leapfrog needs at least 3"):
        load_swarm_file(path)


def test_a_bot_the_file_does_not_have_is_named(tmp_path: Path) -> None:
    config = parse_swarm_file(GOOD, "s.toml")
    with pytest.raises(ConfigError, match=r"s.toml: bots: no bot 9; the file has bots 1, 2, 3, 4"):
        config.bot(9)


def test_the_key_file_holds_hex_of_at_least_16_bytes(tmp_path: Path) -> None:
    key = tmp_path / "swarm.key"
    text = GOOD.replace("[mission]", 'key_file = "swarm.key"\n\n[mission]', 1)
    config = parse_swarm_file(text.replace("[swarm]\n", "[swarm]\n", 1), "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"s.toml: swarm.key_file: cannot read"):
        config.secret()
    key.write_text("zz\n")
    with pytest.raises(ConfigError, match=r"must hold the secret as hex"):
        config.secret()
    key.write_text("00" * 8)
    with pytest.raises(ConfigError, match=r"holds 8 bytes; a secret needs at least 16"):
        config.secret()
    key.write_text("ab" * 32 + "\n")
    assert config.secret() == bytes([0xAB]) * 32
