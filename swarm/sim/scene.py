"""Scenes: the arena, its obstacles, the floor and the robots' starting poses.

A scene is a small TOML (or JSON) file. Every length is in metres and every field name
carries its unit::

    [arena]                      # required: a rectangle from (0, 0) to (width, height)
    width_m = 6.0
    height_m = 4.0

    [floor]                      # optional: heading noise of the floor (defaults below)
    heading_noise_rad_per_sqrt_m = 0.05
    turn_noise_rad_per_sqrt_rad = 0.05

    [[obstacles]]                # optional, any number
    shape = "rectangle"          # axis-aligned
    name = "cabinet"             # optional; defaults to "obstacles[<index>]"
    x_min_m = 2.0
    y_min_m = 3.4
    x_max_m = 3.2
    y_max_m = 4.0

    [[obstacles]]
    shape = "circle"
    x_m = 4.5
    y_m = 1.5
    radius_m = 0.2

    [[robots]]                   # optional, any number; names must be unique
    name = "01"
    x_m = 0.3
    y_m = 0.3
    heading_deg = 0.0            # optional, default 0 (facing +x), counter-clockwise
    initial_charge = 0.9         # optional, 0..1; otherwise drawn per robot

The file is loaded by :mod:`swarm.config_file` against :class:`SceneFile`, its schema,
then turned into the frozen :class:`Scene` the rest of the code uses. Shipped scenes
(``swarm/sim/scenes/``, listed by :func:`scene_names`, described in docs/scenes.md) load by
name (:func:`named_scene`); :func:`resolve_scene` takes a name or a file's path, as a
``--scene`` option does.

Guarantees: :func:`load_scene` and :func:`parse_scene` either return a :class:`Scene`
whose numbers are finite, whose sizes are positive and whose obstacles and robot centres
lie inside the arena, or raise one :class:`ConfigError` naming the file and the field.
Unknown keys are errors (they are usually typos).

Not checked here: whether a robot's disc overlaps a wall, an obstacle or another robot,
because that depends on the robot's radius. :class:`swarm.sim.world.World` checks it, with
this module's :class:`Geometry`, and raises ``ConfigError`` naming the scene's source.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, Field, ValidationInfo, field_validator

from swarm.arrays import BoolArray, FloatArray
from swarm.config_file import FileSchema, fail, load_file, parse_data, parse_text
from swarm.errors import ConfigError

__all__ = [
    "WALLS",
    "Circle",
    "Floor",
    "Geometry",
    "Obstacle",
    "Rectangle",
    "RobotStart",
    "Scene",
    "SceneFile",
    "default_scene",
    "disc_overlaps",
    "load_scene",
    "named_scene",
    "parse_scene",
    "resolve_scene",
    "scene_names",
]


@dataclass(frozen=True, slots=True)
class Rectangle:
    """An axis-aligned rectangular obstacle."""

    name: str
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float


@dataclass(frozen=True, slots=True)
class Circle:
    """A circular obstacle."""

    name: str
    x_m: float
    y_m: float
    radius_m: float


Obstacle = Rectangle | Circle


@dataclass(frozen=True, slots=True)
class Floor:
    """Heading noise of the floor: a random walk in heading as a robot moves.

    After driving ``s`` metres and turning ``a`` radians the heading error has standard
    deviation ``sqrt(h**2 * s + t**2 * a)``. The defaults (estimates) give 2.9° after 1 m
    straight and 3.6° on a 90° turn; seed §II.C blames "texture of floor".
    """

    heading_noise_rad_per_sqrt_m: float = 0.05
    turn_noise_rad_per_sqrt_rad: float = 0.05


@dataclass(frozen=True, slots=True)
class RobotStart:
    """Where a robot starts, and optionally its battery's state of charge (0..1)."""

    name: str
    x_m: float
    y_m: float
    heading_rad: float = 0.0
    initial_charge: float | None = None


@dataclass(frozen=True, slots=True)
class Scene:
    """An arena from (0, 0) to (width_m, height_m), with obstacles and robot starts."""

    width_m: float
    height_m: float
    obstacles: tuple[Obstacle, ...] = ()
    robots: tuple[RobotStart, ...] = ()
    floor: Floor = field(default_factory=Floor)
    source: str = "<scene>"
    """Where the scene came from (a path), for error messages."""

    def with_robots(self, robots: Iterable[RobotStart]) -> Scene:
        """The same arena with other robots (checked as a file would be)."""
        scene = replace(self, robots=tuple(robots))
        _check_robots(scene)
        return scene


def load_scene(path: str | Path) -> Scene:
    """Read a scene from a ``.toml`` or ``.json`` file."""
    return _to_scene(load_file(path, SceneFile, kind="scene"), str(path))


def default_scene() -> Scene:
    """The default scene: a 6 m x 4 m lab with four robots in the south-west corner."""
    return named_scene("default")


def scene_names() -> tuple[str, ...]:
    """The scenes shipped with swarm (``swarm/sim/scenes/NAME.toml``), sorted."""
    folder = resources.files("swarm.sim").joinpath("scenes")
    return tuple(
        sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))
    )


def named_scene(name: str) -> Scene:
    """A shipped scene by name (a ``ConfigError`` listing them for any other name)."""
    if name not in scene_names():
        raise ConfigError(
            f"no scene named {name!r}; the shipped ones are {', '.join(scene_names())}"
        )
    source = f"swarm/sim/scenes/{name}.toml"
    text = resources.files("swarm.sim").joinpath("scenes", f"{name}.toml").read_text("utf-8")
    return _to_scene(parse_text(text, SceneFile, source), source)


def resolve_scene(name_or_path: str) -> Scene:
    """A shipped scene by name, or a scene file (``.toml`` or ``.json``) by path."""
    if name_or_path in scene_names():
        return named_scene(name_or_path)
    if Path(name_or_path).suffix.lower() in (".toml", ".json"):
        return load_scene(name_or_path)
    raise ConfigError(
        f"no scene named {name_or_path!r}: use one of {', '.join(scene_names())}, "
        "or the path of a .toml or .json scene file"
    )


def parse_scene(data: Mapping[str, object], source: str = "<scene>") -> Scene:
    """Build a scene from already-decoded TOML or JSON data."""
    return _to_scene(parse_data(data, SceneFile, source), source)


# --- the file's schema ---------------------------------------------------------------------


def _non_empty(name: str) -> str:
    if not name:
        raise ValueError("must not be empty")
    return name


def _fraction(value: float) -> float:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"must be in [0, 1], got {value}")
    return value


_Positive = Annotated[float, Field(gt=0)]
_NonNegative = Annotated[float, Field(ge=0)]


class _ArenaFile(FileSchema):
    width_m: _Positive
    height_m: _Positive


_FLOOR = Floor()


class _FloorFile(FileSchema):
    heading_noise_rad_per_sqrt_m: _NonNegative = _FLOOR.heading_noise_rad_per_sqrt_m
    turn_noise_rad_per_sqrt_rad: _NonNegative = _FLOOR.turn_noise_rad_per_sqrt_rad


class _RectangleFile(FileSchema):
    shape: Literal["rectangle"]
    name: str | None = None
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float

    @field_validator("x_max_m", "y_max_m")
    @classmethod
    def _above_min(cls, value: float, info: ValidationInfo) -> float:
        low_name = "x_min_m" if info.field_name == "x_max_m" else "y_min_m"
        low = info.data.get(low_name)
        if low is not None and not low < value:
            raise ValueError(f"must be greater than {low_name} ({low}), got {value}")
        return value


class _CircleFile(FileSchema):
    shape: Literal["circle"]
    name: str | None = None
    x_m: float
    y_m: float
    radius_m: _Positive


class _RobotFile(FileSchema):
    name: Annotated[str, AfterValidator(_non_empty)]
    x_m: float
    y_m: float
    heading_deg: float = 0.0
    initial_charge: Annotated[float, AfterValidator(_fraction)] | None = None


class SceneFile(FileSchema):
    """The schema of a scene file (see the module docstring)."""

    arena: _ArenaFile
    floor: _FloorFile = _FloorFile()
    obstacles: list[Annotated[_RectangleFile | _CircleFile, Field(discriminator="shape")]] = Field(
        default_factory=list
    )
    robots: list[_RobotFile] = Field(default_factory=list)


def _to_scene(file: SceneFile, source: str) -> Scene:
    width, height = file.arena.width_m, file.arena.height_m
    floor = Floor(file.floor.heading_noise_rad_per_sqrt_m, file.floor.turn_noise_rad_per_sqrt_rad)
    obstacles = tuple(
        _to_obstacle(item, f"obstacles[{i}]", width, height, source)
        for i, item in enumerate(file.obstacles)
    )
    robots = tuple(
        RobotStart(r.name, r.x_m, r.y_m, math.radians(r.heading_deg), r.initial_charge)
        for r in file.robots
    )
    scene = Scene(width, height, obstacles, robots, floor, source)
    _check_robots(scene)
    return scene


def _to_obstacle(
    item: _RectangleFile | _CircleFile, where: str, width: float, height: float, source: str
) -> Obstacle:
    name = item.name if item.name is not None else where
    if isinstance(item, _RectangleFile):
        x0, y0, x1, y1 = item.x_min_m, item.y_min_m, item.x_max_m, item.y_max_m
        if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
            fail(source, where, f"rectangle ({x0}, {y0})-({x1}, {y1}) is not inside the arena")
        return Rectangle(name, x0, y0, x1, y1)
    x, y = item.x_m, item.y_m
    if not (0 <= x <= width and 0 <= y <= height):
        fail(source, where, f"circle centre ({x}, {y}) is not inside the arena")
    return Circle(name, x, y, item.radius_m)


def _check_robots(scene: Scene) -> None:
    seen: set[str] = set()
    for i, robot in enumerate(scene.robots):
        if robot.name in seen:
            fail(scene.source, f"robots[{i}].name", f"duplicate robot name {robot.name!r}")
        seen.add(robot.name)
        if not (0 < robot.x_m < scene.width_m and 0 < robot.y_m < scene.height_m):
            fail(
                scene.source,
                f"robots[{i}] ({robot.name!r})",
                f"start ({robot.x_m}, {robot.y_m}) is not inside the "
                f"{scene.width_m} m x {scene.height_m} m arena",
            )


WALLS = ("west", "east", "south", "north")
"""The arena's walls, in the column order of :meth:`Geometry.hits`."""


class Geometry:
    """A scene's walls and obstacles, tested against many discs at once (numpy).

    A disc *hits* a shape when it overlaps it; touching is not a hit.
    """

    def __init__(self, scene: Scene) -> None:
        self.width_m, self.height_m = scene.width_m, scene.height_m
        rects = [o for o in scene.obstacles if isinstance(o, Rectangle)]
        circles = [o for o in scene.obstacles if isinstance(o, Circle)]
        shapes: list[Obstacle] = [*rects, *circles]
        self.names = tuple(o.name for o in shapes)
        """Obstacle names, in the column order of :meth:`hits` (rectangles, then circles)."""
        box = np.array([(o.x_min_m, o.y_min_m, o.x_max_m, o.y_max_m) for o in rects]).reshape(-1, 4)
        self._box = [box[None, :, k] for k in range(4)]
        disc = np.array([(o.x_m, o.y_m, o.radius_m) for o in circles]).reshape(-1, 3)
        self._disc = [disc[None, :, k] for k in range(3)]

    def hits(self, pos: FloatArray, radius: FloatArray) -> tuple[BoolArray, BoolArray]:
        """For discs at ``pos`` (N, 2) with ``radius`` (N,): which walls they hit (N, 4, in
        :data:`WALLS` order) and which obstacles (N, len(names), in :attr:`names` order)."""
        x, y, r = pos[:, 0:1], pos[:, 1:2], radius[:, None]
        walls = (x < r, x > self.width_m - r, y < r, y > self.height_m - r)
        if not self.names:
            return np.concatenate(walls, axis=1), np.zeros((len(pos), 0), dtype=bool)
        return np.concatenate(walls, axis=1), self._obstacle_hits(x, y, r)

    def blocked(self, pos: FloatArray, radius: FloatArray) -> BoolArray:
        """Shape (N,): whether each disc hits any wall or obstacle."""
        walls, obstacles = self.hits(pos, radius)
        result: BoolArray = np.any(walls, axis=1) | np.any(obstacles, axis=1)
        return result

    def _obstacle_hits(self, x: FloatArray, y: FloatArray, r: FloatArray) -> BoolArray:
        x0, y0, x1, y1 = self._box
        dx = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
        in_box = dx * dx + dy * dy < r * r
        cx, cy, cr = self._disc
        reach = r + cr
        in_disc = (x - cx) ** 2 + (y - cy) ** 2 < reach * reach
        result: BoolArray = np.concatenate((in_box, in_disc), axis=1)
        return result


def disc_overlaps(pos: FloatArray, radius: FloatArray) -> BoolArray:
    """(..., N, N), upper triangle only: whether discs i < j at ``pos`` (..., N, 2) with
    ``radius`` (N,) overlap (touching is not overlap)."""
    x, y = pos[..., 0], pos[..., 1]
    reach = radius[:, None] + radius[None, :]
    d2 = (x[..., :, None] - x[..., None, :]) ** 2 + (y[..., :, None] - y[..., None, :]) ** 2
    overlap: BoolArray = np.triu(d2 < reach * reach, k=1)
    return overlap
