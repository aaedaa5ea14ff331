"""Scene files: the shipped scenes load, and every kind of mistake is a clear ConfigError."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from swarm.errors import ConfigError
from swarm.sim.scene import (
    Circle,
    Floor,
    Rectangle,
    RobotStart,
    Scene,
    default_scene,
    load_scene,
    named_scene,
    parse_scene,
    resolve_scene,
    scene_names,
)
from swarm.sim.world import World

SCENES = Path(__file__).parents[2] / "swarm" / "sim" / "scenes"

GOOD = """
[arena]
width_m = 5
height_m = 3.5

[floor]
heading_noise_rad_per_sqrt_m = 0.0

[[obstacles]]
shape = "rectangle"
name = "desk"
x_min_m = 1.0
y_min_m = 1.0
x_max_m = 2.0
y_max_m = 1.5

[[obstacles]]
shape = "circle"
x_m = 4.0
y_m = 3.0
radius_m = 0.2

[[robots]]
name = "01"
x_m = 0.5
y_m = 0.5
heading_deg = 90
initial_charge = 0.5
"""


def write(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_default_scene_is_a_six_by_four_lab_with_robots() -> None:
    scene = default_scene()
    assert (scene.width_m, scene.height_m) == (6.0, 4.0)
    assert [r.name for r in scene.robots] == ["01", "02", "03", "04"]
    assert scene.obstacles
    World(scene, rng=np.random.default_rng(0))  # starts are valid for real robots


@pytest.mark.parametrize("path", sorted(SCENES.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_scene_builds_a_world(path: Path) -> None:
    World(load_scene(path), rng=np.random.default_rng(0))


def test_the_mission_scenes_are_a_long_corridor_and_an_open_hall() -> None:
    assert set(scene_names()) >= {"default", "corridor", "hall"}
    corridor, hall = named_scene("corridor"), named_scene("hall")
    assert (corridor.width_m, corridor.height_m) == (40.0, 2.0)
    assert (hall.width_m, hall.height_m) == (20.0, 20.0)
    for scene in (corridor, hall):
        assert [r.name for r in scene.robots] == [f"{i:02d}" for i in range(1, 9)]
    assert corridor.robots[0].x_m < 1.0  # the base at the west end
    assert hall.robots[0].y_m < 1.0  # the base at the middle of the south wall
    assert hall.robots[0].x_m == 10.0


def test_a_scene_option_takes_a_name_or_a_file(tmp_path: Path) -> None:
    assert resolve_scene("hall") == named_scene("hall")
    path = write(tmp_path, GOOD)
    assert resolve_scene(str(path)) == load_scene(path)
    with pytest.raises(ConfigError, match="use one of corridor, default, hall, or the path"):
        resolve_scene("atrium")
    with pytest.raises(ConfigError, match="the shipped ones are corridor, default, hall"):
        named_scene("atrium")
    with pytest.raises(ConfigError, match=r"missing\.toml"):
        resolve_scene(str(tmp_path / "missing.toml"))


def test_good_file_parses_every_field(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, GOOD))
    assert scene.source == str(tmp_path / "scene.toml")
    assert scene.floor == Floor(0.0, Floor().turn_noise_rad_per_sqrt_rad)
    assert scene.obstacles == (
        Rectangle("desk", 1.0, 1.0, 2.0, 1.5),
        Circle("obstacles[1]", 4.0, 3.0, 0.2),
    )
    (robot,) = scene.robots
    assert robot == RobotStart("01", 0.5, 0.5, math.pi / 2, 0.5)


def test_json_scene(tmp_path: Path) -> None:
    data = {"arena": {"width_m": 2, "height_m": 2}, "robots": [{"name": "a", "x_m": 1, "y_m": 1}]}
    scene = load_scene(write(tmp_path, json.dumps(data), "scene.json"))
    assert scene.robots == (RobotStart("a", 1.0, 1.0),)


BAD = [
    ("", "arena: missing"),
    ("[arena]\nwidth_m = 6\n", "arena.height_m: missing"),
    ("[arena]\nwidth_m = -6\nheight_m = 4\n", "arena.width_m: must be > 0"),
    ("[arena]\nwidth_m = 'six'\nheight_m = 4\n", "arena.width_m: must be a number"),
    ("[arena]\nwidth_m = true\nheight_m = 4\n", "arena.width_m: must be a number"),
    ("[arena]\nwidth_m = inf\nheight_m = 4\n", "arena.width_m: must be finite"),
    ("[arena]\nwidth_m = 6\nheight_m = 4\ndepth_m = 1\n", "arena.depth_m: unknown field"),
    ("[arena]\nwidth_m = 6\nheight_m = 4\n[room]\n", "room: unknown field"),
    ("arena = 3\n", "arena: must be a table"),
    ("[arena]\nwidth_m = 6\nheight_m = 4\n[floor]\nheading_noise_rad_per_sqrt_m = -1\n",
     "floor.heading_noise_rad_per_sqrt_m: must be >= 0"),
    ("obstacles = 3\n[arena]\nwidth_m = 6\nheight_m = 4\n", "obstacles: must be an array"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "triangle"\n',
     "obstacles[0].shape: must be \"rectangle\" or \"circle\""),
    ("[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nx_m = 1\n", "obstacles[0].shape: missing"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "circle"\nx_m = 1\ny_m = 1\n',
     "obstacles[0].radius_m: missing"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "circle"\nx_m = 1\ny_m = 1\n'
     "radius_m = 0\n", "obstacles[0].radius_m: must be > 0"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "circle"\nx_m = 9\ny_m = 1\n'
     "radius_m = 1\n", "obstacles[0]: circle centre (9.0, 1.0) is not inside the arena"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "rectangle"\nx_min_m = 2\n'
     "y_min_m = 1\nx_max_m = 1\ny_max_m = 2\n", "obstacles[0].x_max_m: must be greater"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "rectangle"\nx_min_m = 1\n'
     "y_min_m = 1\nx_max_m = 2\ny_max_m = 5\n",
     "obstacles[0]: rectangle (1.0, 1.0)-(2.0, 5.0) is not inside"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[obstacles]]\nshape = "circle"\nx_m = 1\ny_m = 1\n'
     "radius_m = 1\ncolour = 'red'\n", "obstacles[0].colour: unknown field"),
    ("[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nx_m = 1\ny_m = 1\n",
     "robots[0].name: missing"),
    ("[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = 1\nx_m = 1\ny_m = 1\n",
     "robots[0].name: must be a string"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = "a"\nx_m = 7\ny_m = 1\n',
     "robots[0] ('a'): start (7.0, 1.0) is not inside"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = "a"\nx_m = 1\ny_m = 1\n'
     "initial_charge = 2\n", "robots[0].initial_charge: must be in [0, 1]"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = "a"\nx_m = 1\ny_m = 1\n'
     '[[robots]]\nname = "a"\nx_m = 2\ny_m = 1\n', "robots[1].name: duplicate robot name 'a'"),
    ("[arena\nwidth_m = 6\n", "not valid TOML"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = "a"\nx_m = "a"\ny_m = 1\n',
     'robots[0].x_m: must be a number, got "a"'),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = ""\nx_m = 1\ny_m = 1\n',
     "robots[0].name: must not be empty"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\n[[robots]]\nname = "a"\nx_m = 1\ny_m = 1\n'
     "initial_charge = -0.5\n", "robots[0].initial_charge: must be in [0, 1]"),
    ('[arena]\nwidth_m = 6\nheight_m = 4\nobstacles = ["desk"]\n',
     "arena.obstacles: unknown field"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_file_names_the_file_and_the_field(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read scene file"):
        load_scene(tmp_path / "nope.toml")


def test_unreadable_and_binary_files_are_config_errors(tmp_path: Path) -> None:
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ConfigError, match=r"folder\.toml: cannot read scene file"):
        load_scene(folder)
    binary = tmp_path / "scene.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(ConfigError, match=r"scene\.toml: not valid TOML: not UTF-8 text"):
        load_scene(binary)


def test_bad_json(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_scene(write(tmp_path, "{", "scene.json"))
    with pytest.raises(ConfigError, match="top level must be a table"):
        load_scene(write(tmp_path, "[1, 2]", "scene.json"))


@pytest.mark.parametrize(
    ("robots", "message"),
    [
        ([RobotStart("a", 0.03, 1.0)], r"robots\[0\] \('a'\): start overlaps the west wall"),
        ([RobotStart("a", 1.0, 3.47)], "north wall"),
        ([RobotStart("a", 1.5, 1.04)], "start overlaps obstacle 'desk'"),
        ([RobotStart("a", 3.85, 3.0)], r"start overlaps obstacle 'obstacles\[1\]'"),
        ([RobotStart("a", 0.5, 0.5), RobotStart("b", 0.55, 0.5)], r"robots\[1\] \('b'\): starts"),
    ],
)
def test_world_rejects_starts_inside_things(
    tmp_path: Path, robots: list[RobotStart], message: str
) -> None:
    scene = load_scene(write(tmp_path, GOOD)).with_robots(robots)
    with pytest.raises(ConfigError, match=message) as info:
        World(scene, rng=np.random.default_rng(0))
    assert str(info.value).startswith(f"{scene.source}: ")


def test_with_robots_checks_like_a_file() -> None:
    with pytest.raises(ConfigError, match="duplicate"):
        Scene(2.0, 2.0).with_robots([RobotStart("a", 1, 1), RobotStart("a", 1.5, 1)])


def test_parse_scene_from_mapping() -> None:
    scene = parse_scene({"arena": {"width_m": 1, "height_m": 1}}, "inline")
    assert scene == Scene(1.0, 1.0, source="inline")
