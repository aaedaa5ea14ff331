"""The one configuration-file loader: every mistake is one line naming the file and field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal

import pytest
from pydantic import Field

from swarm.config_file import FileSchema, fail, load_file, parse_data
from swarm.errors import ConfigError


class Wheel(FileSchema):
    gain: Annotated[float, Field(gt=0)] = 1.0
    deadband_duty: Annotated[float, Field(ge=0, lt=1)] = 0.0


class Bot(FileSchema):
    address: int
    mode: Literal["api", "transparent"] = "api"
    wheels: dict[str, Wheel] = Field(default_factory=dict)


class Swarm(FileSchema):
    """A schema shaped like the files to come: one section per bot."""

    bots: dict[str, Bot]
    channel: Annotated[int, Field(ge=0x0B, le=0x1A)] = 0x0C
    tags: list[str] = Field(default_factory=list)


GOOD = """
channel = 0x0E
tags = ["lab"]

[bots.01]
address = 1
[bots.01.wheels.left]
gain = 0.95

[bots.02]
address = 2
mode = "transparent"
"""


def load(tmp_path: Path, text: str | bytes, name: str = "swarm.toml") -> Swarm:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return load_file(path, Swarm, kind="swarm")


def error(tmp_path: Path, text: str | bytes, name: str = "swarm.toml") -> str:
    """The message, with the folder removed, after checking that it is one line."""
    with pytest.raises(ConfigError) as info:
        load(tmp_path, text, name)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{tmp_path / name}: ")
    return message.removeprefix(f"{tmp_path}/")


def test_a_good_file_validates_into_the_schema(tmp_path: Path) -> None:
    swarm = load(tmp_path, GOOD)
    assert swarm.channel == 0x0E
    assert swarm.tags == ["lab"]
    assert swarm.bots["01"] == Bot(address=1, wheels={"left": Wheel(gain=0.95)})
    assert swarm.bots["02"].mode == "transparent"


def test_json_is_read_by_its_name(tmp_path: Path) -> None:
    swarm = load(tmp_path, json.dumps({"bots": {"a": {"address": 7}}}), "swarm.json")
    assert swarm.bots["a"].address == 7


BOT = "[bots.01]\naddress = 1\n"

MISTAKES = [
    # unknown keys, with the names that are allowed
    (BOT + "colour = 'red'\n", "swarm.toml: bots.01.colour: unknown field (allowed: address, "
     "mode, wheels)"),
    ("chanel = 12\n" + BOT, "swarm.toml: chanel: unknown field (allowed: bots, channel, tags)"),
    (BOT + "[bots.01.wheels.left]\ngian = 1\n",
     "swarm.toml: bots.01.wheels.left.gian: unknown field (allowed: deadband_duty, gain)"),
    # wrong types: nothing is coerced, but an integer is a float
    ('[bots.01]\naddress = "1"\n', 'swarm.toml: bots.01.address: must be an integer, got "1"'),
    ("[bots.01]\naddress = 1.0\n", "swarm.toml: bots.01.address: must be an integer, got 1.0"),
    (BOT + "[bots.01.wheels.left]\ngain = true\n",
     "swarm.toml: bots.01.wheels.left.gain: must be a number, got true"),
    (BOT + "[bots.01.wheels.left]\ngain = nan\n",
     "swarm.toml: bots.01.wheels.left.gain: must be finite, got nan"),
    ("tags = [1]\n" + BOT, "swarm.toml: tags[0]: must be a string, got 1"),
    ("tags = 'lab'\n" + BOT, 'swarm.toml: tags: must be an array, got "lab"'),
    ("bots = 3\n", "swarm.toml: bots: must be a table, got 3"),
    (BOT + "mode = 'radio'\n", 'swarm.toml: bots.01.mode: must be "api" or "transparent", '
     'got "radio"'),
    # out of range
    ("channel = 0x30\n" + BOT, "swarm.toml: channel: must be <= 26, got 48"),
    (BOT + "[bots.01.wheels.left]\ngain = 0\n",
     "swarm.toml: bots.01.wheels.left.gain: must be > 0, got 0"),
    (BOT + "[bots.01.wheels.left]\ndeadband_duty = 1\n",
     "swarm.toml: bots.01.wheels.left.deadband_duty: must be < 1, got 1"),
    # missing fields
    ("channel = 12\n", "swarm.toml: bots: missing"),
    ("[bots.01]\nmode = 'api'\n", "swarm.toml: bots.01.address: missing"),
    # several problems: the first is named, the rest counted
    ("channel = 0\ntags = [1, 2]\n", "swarm.toml: bots: missing (and 3 more)"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), MISTAKES)
def test_each_mistake_names_the_file_and_the_field(tmp_path: Path, text: str, message: str) -> None:
    assert error(tmp_path, text) == message


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[bots\naddress = 1\n", "swarm.toml: not valid TOML: "),
        ("just some words\n", "swarm.toml: not valid TOML: "),
        (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "swarm.toml: not valid TOML: not UTF-8 text"),
    ],
)
def test_a_file_that_is_not_toml_at_all(tmp_path: Path, text: str | bytes, message: str) -> None:
    assert error(tmp_path, text).startswith(message)


def test_not_json_and_not_a_table(tmp_path: Path) -> None:
    assert error(tmp_path, "{", "swarm.json").startswith("swarm.json: not valid JSON: ")
    assert error(tmp_path, "[1, 2]", "swarm.json") == "swarm.json: the top level must be a table"


def test_an_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read swarm file: No such file"):
        load_file(tmp_path / "nope.toml", Swarm, kind="swarm")
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ConfigError, match=r"folder\.toml: cannot read swarm file: Is a directory"):
        load_file(folder, Swarm, kind="swarm")


def test_decoded_data_and_checks_of_the_caller_use_the_same_form() -> None:
    with pytest.raises(ConfigError, match=r"^inline: bots\.x\.address: missing$"):
        parse_data({"bots": {"x": {}}}, Swarm, "inline")
    with pytest.raises(ConfigError, match=r"^f\.toml: bots\.01: address 1 is taken$"):
        fail("f.toml", "bots.01", "address 1 is taken")
    with pytest.raises(ConfigError, match=r"^f\.toml: empty$"):
        fail("f.toml", "", "empty")


class Axis(FileSchema):
    """A sweep's axis: one value or a list of them."""

    bots: Annotated[int, Field(ge=2)] | list[Annotated[int, Field(ge=2)]] = 2
    mode: Literal["api", "transparent"] | list[Literal["api", "transparent"]] = "api"


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"bots": 1}, "axis: bots: must be >= 2, got 1"),
        ({"bots": 2.5}, "axis: bots: must be an integer, got 2.5"),
        ({"bots": [2, 1]}, "axis: bots[1]: must be >= 2, got 1"),
        ({"mode": ["api", "at"]}, 'axis: mode[1]: must be "api" or "transparent", got "at"'),
    ],
)
def test_a_scalar_or_list_field_names_the_member_the_value_was_meant_for(
    data: dict[str, object], expected: str
) -> None:
    with pytest.raises(ConfigError) as info:
        parse_data(data, Axis, "axis")
    assert str(info.value).startswith(expected)
