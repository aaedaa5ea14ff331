"""The simulated world: Zumy robots in an arena, advanced by explicit time.

Theory of operation. A :class:`World` holds every robot's state in numpy arrays and
integrates them in fixed sub-steps (10 ms by default) on an absolute grid: sub-step ``k``
ends at ``k * substep_s``. ``advance_to(t)`` runs every sub-step that ends at or before
``t``; ``step(dt)`` is ``advance_to(now + dt)``. The world never reads a clock and draws
randomness only from the generator it was given.

Inputs are wheel commands (``set_wheels``, or a motor port via :meth:`World.actuator`).
A command takes effect at the start of the next sub-step and stays in force until the
next command: like the real ``zumy_lcm_node``, a robot has no watchdog (docs/hardware.md §2.2).

The world advances in blocks: the sub-steps up to ``t`` (at most 512 at a time) under
the commands in force. :func:`swarm.sim.substeps.plan` computes a block's
battery, wheels, headings, displacements and battery reports for every robot at once,
and documents the formulas and the order in which randomness is drawn; the world then
moves the robots along the displacements, one free stretch at a time, and resolves each
sub-step in which something would collide on its own. The result does not depend on how
time is cut into blocks, bit for bit.

Per sub-step, for every robot at once: battery current and terminal voltage; wheel speeds
follow their targets with a first-order lag (see :mod:`swarm.sim.robot`); body speed and
yaw rate; heading noise of the floor; a proposed new position; collision resolution; the
battery drains; every ``carrier_period_s`` each robot reports its battery voltage, as
``carrier_state`` does at about 2 Hz (each robot at its own phase, with reading noise,
rounded to float32 like the LCM field).

Collisions. Robots are discs. A robot whose step would overlap a wall or an obstacle
stops at the contact (to 1/64 of the step, by bisection) and goes no farther; its heading
still changes, since a disc may always turn on the spot. Between robots, every robot in an
overlapping pair that moved goes back to where it was (so two robots stop less than one
sub-step of travel apart), and this repeats until no pair overlaps. A :class:`Collision`
is recorded when a contact *begins*; the contact lasts until the gap grows past
``CONTACT_MARGIN_M`` (1 cm), so pressing on, or stopping and starting again against the
same wall, records nothing more until the robot backs off. A contact between two robots is
recorded once for each of them. A robot stalled against a wall still counts as moving
(its motors run) and still drains its battery at the normal rate (no stall current).

Guarantees:

- No robot's disc ever overlaps a wall, an obstacle or another robot's disc (touching is
  allowed). Starting poses that break this are a ``ConfigError`` naming the scene's
  source (they come from a scene file).
- Deterministic: the same scene, parameters, seed, commands and times give the same
  result, however the time is cut into ``step`` calls (commands are applied at sub-step
  boundaries). The generator is drawn from in the order :mod:`swarm.sim.substeps` gives.
- No tunnelling: a robot moves less than its radius per sub-step (checked at start).

Misuse by the caller (an unknown robot, a negative or non-finite step, advancing
backwards, a duty outside [-1, 1], placing a robot onto something, parameters that do
not fit) is a ``UsageError``.

Not guaranteed: contact physics (robots do not push each other, nor slide along walls;
a glancing contact stops a robot as a head-on one does), exact contact points, or speed
for many robots (pairwise checks are O(N²) per sub-step; fine for tens of robots).

Ground truth (poses, distances, collisions, distance travelled) is read through the
read-only :class:`GroundTruth` view, for metrics, plots and the radio channel, never
through a motor port.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from swarm.arrays import BoolArray, FloatArray, wrap_angle
from swarm.errors import ConfigError, UsageError
from swarm.motors import MotorCommand
from swarm.sim.robot import Pose, RobotParams, pack_voltage_v
from swarm.sim.scene import WALLS, Geometry, Scene, disc_overlaps
from swarm.sim.substeps import COAST_SPEED_M_S, Block, Drive, Fleet, plan

__all__ = [
    "COAST_SPEED_M_S",
    "CONTACT_MARGIN_M",
    "Actuator",
    "Collision",
    "GroundTruth",
    "HitKind",
    "Trace",
    "World",
    "WorldConfig",
]

CONTACT_MARGIN_M = 0.01
"""A contact ends when the gap grows past this; until then, no new collision is recorded."""

_TICK_SLACK = 1e-6  # a time within a millionth of a sub-step of a boundary reaches it
_BLOCK_TICKS = 512  # the most sub-steps planned at once


class HitKind(enum.Enum):
    """What a robot collided with."""

    WALL = "wall"
    OBSTACLE = "obstacle"
    ROBOT = "robot"


@dataclass(frozen=True, slots=True)
class Collision:
    """A contact that began: at ``time_s`` robot ``robot`` at (x_m, y_m) hit ``other``.

    ``other`` is a wall side (``"west"``, ``"east"``, ``"south"``, ``"north"``), an
    obstacle's name or another robot's name, according to ``kind``.
    """

    time_s: float
    robot: str
    kind: HitKind
    other: str
    x_m: float
    y_m: float


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """How the world integrates and reports."""

    substep_s: float = 0.01
    carrier_period_s: float = 0.5
    """Battery report period (``carrier_state`` at about 2 Hz, docs/hardware.md §2.2)."""
    trace_period_s: float | None = None
    """Record all poses this often for plots (``None``: no trace)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.substep_s) and self.substep_s > 0):
            raise UsageError(f"WorldConfig.substep_s: must be > 0, got {self.substep_s}")
        for name in ("carrier_period_s", "trace_period_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= self.substep_s):
                raise UsageError(f"WorldConfig.{name}: must be >= substep_s, got {value}")


@dataclass(frozen=True, slots=True, eq=False)
class Trace:
    """Poses sampled every ``trace_period_s``: times (T,), positions (T, N, 2), headings (T, N)."""

    times_s: FloatArray
    positions_m: FloatArray
    headings_rad: FloatArray


def _read_only(array: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
    array.flags.writeable = False
    return array


class _State:
    """All mutable state of the robots, as arrays of length N (shared with GroundTruth)."""

    def __init__(self, scene: Scene, params: Sequence[RobotParams], fleet: Fleet) -> None:
        self.scene = scene
        self.params = tuple(params)
        self.fleet = fleet
        self.substep_s = fleet.substep_s
        self.names = tuple(r.name for r in scene.robots)
        self.index = {name: i for i, name in enumerate(self.names)}
        n = len(self.names)
        self.pos = np.array([(r.x_m, r.y_m) for r in scene.robots], dtype=np.float64).reshape(n, 2)
        self.heading = np.array([r.heading_rad for r in scene.robots], dtype=np.float64)
        self.heading = wrap_angle(self.heading)
        self.command = np.zeros((n, 2))
        self.wheel_v = np.zeros((n, 2))
        self.charge = np.array([p.initial_charge for p in params], dtype=np.float64).reshape(n)
        self._voltage = pack_voltage_v(self.charge, fleet.idle_a, fleet.resistance)
        self._voltage_of: tuple[FloatArray, FloatArray] | None = None
        self.reported = np.full(n, np.nan)
        self.travelled = np.zeros(n)
        self.tick = 0
        self.now_s = 0.0
        self.contacts = np.zeros((n, 0), dtype=bool)  # (N, targets), see World._targets
        self.collisions: list[Collision] = []
        self.trace_times: list[float] = []
        self.trace_pos: list[FloatArray] = []
        self.trace_heading: list[FloatArray] = []
        self._moving: BoolArray | None = None

    def moving(self) -> BoolArray:
        """Read-only; cached until the world calls :meth:`changed_motion`."""
        if self._moving is None:
            self._moving = ((self.command != 0.0) | (self.wheel_v != 0.0)).any(axis=1)
            self._moving.flags.writeable = False
        return self._moving

    @property
    def voltage(self) -> FloatArray:
        """Terminal voltages, computed at the start of the last sub-step."""
        if self._voltage_of is not None:
            self._voltage = pack_voltage_v(*self._voltage_of, self.fleet.resistance)
            self._voltage_of = None
        return self._voltage

    def voltage_at(self, charge: FloatArray, current: FloatArray) -> None:
        """Set :attr:`voltage` to the pack voltage at ``charge`` and ``current``, lazily."""
        self._voltage_of = (charge, current)

    def changed_motion(self) -> None:
        """Commands or wheel speeds changed: forget :meth:`moving`."""
        self._moving = None


class GroundTruth:
    """A read-only view of the world's true state. Every array returned is read-only and
    never changes afterwards (a copy, or for :meth:`moving` a snapshot that is replaced).

    For metrics, plots and the simulated radio channel; never handed to robot code.
    Robots appear in the order of :attr:`names` in every array.
    """

    def __init__(self, state: _State) -> None:
        self._s = state

    @property
    def now_s(self) -> float:
        """The time the world has been advanced to."""
        return self._s.now_s

    @property
    def names(self) -> tuple[str, ...]:
        """Robot names, in array order."""
        return self._s.names

    @property
    def params(self) -> tuple[RobotParams, ...]:
        """Each robot's parameters, in array order."""
        return self._s.params

    @property
    def scene(self) -> Scene:
        """The scene the world was built from."""
        return self._s.scene

    def index_of(self, robot: str) -> int:
        """The array index of the robot named ``robot``."""
        try:
            return self._s.index[robot]
        except KeyError:
            raise UsageError(f"no robot named {robot!r} in this world") from None

    def positions(self) -> FloatArray:
        """Centres, shape (N, 2), metres."""
        return _read_only(self._s.pos.copy())  # type: ignore[return-value]

    def headings(self) -> FloatArray:
        """Headings, shape (N,), radians in [-pi, pi), counter-clockwise from +x."""
        return _read_only(self._s.heading.copy())  # type: ignore[return-value]

    def moving(self) -> BoolArray:
        """Shape (N,): wheels commanded non-zero, or still coasting (or stalled on a wall)."""
        return self._s.moving()  # a read-only snapshot, replaced (never changed) on motion

    def pose(self, robot: str) -> Pose:
        """One robot's pose."""
        i = self.index_of(robot)
        x, y = self._s.pos[i]
        return Pose(float(x), float(y), float(self._s.heading[i]))

    def poses(self) -> tuple[Pose, ...]:
        """Every robot's pose, in array order."""
        return tuple(self.pose(name) for name in self._s.names)

    def pairwise_distances(self) -> FloatArray:
        """Centre-to-centre distances, shape (N, N), metres."""
        diff = self._s.pos[:, None, :] - self._s.pos[None, :, :]
        return _read_only(np.sqrt(np.sum(diff**2, axis=2)))  # type: ignore[return-value]

    def distance_travelled(self) -> FloatArray:
        """Path length each robot has actually moved, shape (N,), metres."""
        return _read_only(self._s.travelled.copy())  # type: ignore[return-value]

    def collisions(self) -> tuple[Collision, ...]:
        """Every contact that began so far, in time order."""
        return tuple(self._s.collisions)

    def wheel_commands(self) -> FloatArray:
        """The duties each robot is running, shape (N, 2): left, right."""
        return _read_only(self._s.command.copy())  # type: ignore[return-value]

    def battery_voltages(self) -> FloatArray:
        """True terminal voltages, shape (N,), volts (not the noisy reports)."""
        return _read_only(self._s.voltage.copy())  # type: ignore[return-value]

    def charges(self) -> FloatArray:
        """States of charge, shape (N,), 0 (empty) to 1 (full)."""
        return _read_only(self._s.charge.copy())  # type: ignore[return-value]

    def trace(self) -> Trace:
        """The poses recorded every ``trace_period_s`` (empty if tracing is off)."""
        n = len(self._s.names)
        return Trace(
            np.array(self._s.trace_times, dtype=np.float64),
            np.array(self._s.trace_pos, dtype=np.float64).reshape(-1, n, 2),
            np.array(self._s.trace_heading, dtype=np.float64).reshape(-1, n),
        )


class Actuator:
    """One robot's motor inputs and battery report: all that a motor port may touch."""

    def __init__(self, world: World, index: int) -> None:
        self._world = world
        self._index = index

    @property
    def name(self) -> str:
        """The robot's name."""
        return self._world.names[self._index]

    def command(self, left: float, right: float) -> None:
        """Set the robot's wheel duties (see :meth:`World.set_wheels`)."""
        self._world.set_wheels(self._index, left, right)

    def reported_voltage(self) -> float | None:
        """The robot's last battery report, or ``None`` before its first."""
        value = float(self._world._s.reported[self._index])
        return None if math.isnan(value) else value


class World:
    """Robots in an arena. See the module docstring for the model and its guarantees."""

    def __init__(
        self,
        scene: Scene,
        *,
        rng: np.random.Generator,
        params: Sequence[RobotParams] | None = None,
        config: WorldConfig | None = None,
    ) -> None:
        """Build a world; ``params`` defaults to one :meth:`RobotParams.draw` per robot.

        A robot start's ``initial_charge``, when set, overrides its parameters' charge.
        """
        config = config or WorldConfig()
        params_rng, self._rng, phase_rng = rng.spawn(3)
        if params is None:
            params = [RobotParams.draw(params_rng) for _ in scene.robots]
        if len(params) != len(scene.robots):
            raise UsageError(
                f"{scene.source}: {len(scene.robots)} robots but {len(params)} parameter sets"
            )
        params = [
            p if start.initial_charge is None else replace(p, initial_charge=start.initial_charge)
            for p, start in zip(params, scene.robots, strict=True)
        ]
        carrier_ticks = _ticks(config.carrier_period_s, config.substep_s)
        fleet = Fleet.of(
            params,
            substep_s=config.substep_s,
            floor=scene.floor,
            phase=phase_rng.integers(0, carrier_ticks, size=len(params)),
            period_ticks=carrier_ticks,
        )
        self._geometry = Geometry(scene)
        self._s = _State(scene, params, fleet)
        self._targets: tuple[tuple[HitKind, str], ...] = (
            *((HitKind.WALL, wall) for wall in WALLS),
            *((HitKind.OBSTACLE, name) for name in self._geometry.names),
            *((HitKind.ROBOT, name) for name in self._s.names),
        )
        self._s.contacts = np.zeros((len(params), len(self._targets)), dtype=bool)
        self._check_starts()
        self._check_substep()
        self._trace_ticks = (
            None
            if config.trace_period_s is None
            else _ticks(config.trace_period_s, config.substep_s)
        )
        self._drive: Drive | None = None
        self._settled = False  # wrapping no longer changes any heading
        self.truth = GroundTruth(self._s)
        """The read-only ground-truth view of this world."""
        if self._trace_ticks is not None:
            self._record_trace(0, self._s.pos, self._s.heading)

    @property
    def now_s(self) -> float:
        """The time the world has been advanced to."""
        return self._s.now_s

    @property
    def names(self) -> tuple[str, ...]:
        """Robot names, in array order."""
        return self._s.names

    def actuator(self, robot: str | int) -> Actuator:
        """The motor-side handle of one robot, for a motor port."""
        return Actuator(self, self._index(robot))

    def set_wheels(self, robot: str | int, left: float, right: float) -> None:
        """Run a robot's wheels at these PWM duties from the next sub-step until changed.

        Raises :class:`UsageError` for a duty outside [-1, 1] or an unknown robot.
        """
        command = MotorCommand(left, right)
        self._s.command[self._index(robot)] = (command.left, command.right)
        self._s.changed_motion()
        self._drive = None

    def place(self, robot: str | int, x_m: float, y_m: float, heading_rad: float) -> None:
        """Put a robot down at a pose by hand (the experimenter moving it), wheels stopped.

        Raises :class:`UsageError` if the pose overlaps a wall, an obstacle or another
        robot; the robot is then left where it was.
        """
        i = self._index(robot)
        s = self._s
        old_pos, old_heading = s.pos[i].copy(), s.heading[i]
        s.pos[i] = (x_m, y_m)
        s.heading[i] = wrap_angle(heading_rad)
        walls, obstacles = self._geometry.hits(s.pos, s.fleet.radius)
        overlaps = disc_overlaps(s.pos, s.fleet.radius)
        if walls[i].any() or obstacles[i].any() or overlaps[i].any() or overlaps[:, i].any():
            s.pos[i], s.heading[i] = old_pos, old_heading
            raise UsageError(
                f"cannot place robot {s.names[i]!r} at ({x_m:.3f}, {y_m:.3f}) m: "
                "it would overlap a wall, an obstacle or another robot"
            )
        s.command[i] = 0.0
        s.wheel_v[i] = 0.0
        s.changed_motion()
        self._drive = None
        self._settled = False
        s.contacts[i] = False

    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s`` seconds (``>= 0``)."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise UsageError(f"dt_s must be finite and >= 0, got {dt_s!r}")
        self.advance_to(self._s.now_s + dt_s)

    def advance_to(self, t_s: float) -> None:
        """Advance the world to time ``t_s`` (not before the current time)."""
        if not math.isfinite(t_s) or t_s < self._s.now_s:
            raise UsageError(f"cannot advance from {self._s.now_s} s to {t_s!r} s")
        s = self._s
        last = math.floor(t_s / s.substep_s + _TICK_SLACK)
        while s.tick < last:
            self._advance(min(last - s.tick, _BLOCK_TICKS))
        s.now_s = t_s

    def _index(self, robot: str | int) -> int:
        if isinstance(robot, str):
            return self.truth.index_of(robot)
        if not 0 <= robot < len(self._s.names):
            raise UsageError(f"no robot with index {robot} in this world")
        return robot

    def _check_starts(self) -> None:
        s, source = self._s, self._s.scene.source
        walls, obstacles = self._geometry.hits(s.pos, s.fleet.radius)
        for i, j in zip(*np.nonzero(walls), strict=True):
            raise ConfigError(
                f"{source}: robots[{i}] ({s.names[i]!r}): start overlaps the {WALLS[j]} wall"
            )
        for i, j in zip(*np.nonzero(obstacles), strict=True):
            raise ConfigError(
                f"{source}: robots[{i}] ({s.names[i]!r}): start overlaps obstacle "
                f"{self._geometry.names[j]!r}"
            )
        for i, j in zip(*np.nonzero(disc_overlaps(s.pos, s.fleet.radius)), strict=True):
            raise ConfigError(
                f"{source}: robots[{i}] ({s.names[i]!r}) and robots[{j}] ({s.names[j]!r}): "
                "starts overlap"
            )

    def _check_substep(self) -> None:
        h = self._s.substep_s
        for name, p in zip(self._s.names, self._s.params, strict=True):
            if p.top_speed_m_s * h >= p.radius_m:
                raise UsageError(
                    f"WorldConfig.substep_s: {h} s lets robot {name!r} move more than its radius "
                    "in one sub-step"
                )

    def _advance(self, count: int) -> None:
        """Up to ``count`` sub-steps under the commands in force (see :func:`plan`)."""
        s = self._s
        drive = self._drive
        if drive is None:
            drive = self._drive = Drive.of(s.fleet, s.command, s.charge, s.tick)
        block = plan(
            s.fleet,
            drive,
            tick=s.tick,
            count=count,
            charge=s.charge,
            wheel_v=s.wheel_v,
            heading=s.heading,
            settled=self._settled,
            rng=self._rng,
        )
        positions = None
        if block.steps is not None and block.moved is not None:
            positions = self._move(block.steps, block.moved)
        self._trace_block(block, positions)
        s.voltage_at(block.charges[-2], drive.current)
        s.charge = block.charges[-1]
        if block.headings is not None:
            s.heading = block.headings[-1].copy()
        self._settled = block.settled
        if block.wheel_v is not s.wheel_v:
            s.wheel_v = block.wheel_v
            s.changed_motion()
        if len(block.reporters):
            s.reported[block.reporters] = block.reports
        s.tick += block.size
        if block.emptied:
            self._drive = None

    def _move(self, steps: FloatArray, moved: BoolArray) -> FloatArray:
        """Move the robots along ``steps``; their positions after each sub-step.

        Stretches without a collision are taken at once; a sub-step in which some robot
        would hit something is resolved on its own (:meth:`_resolve`), and the stretch
        looked ahead then grows again from one sub-step.
        """
        s = self._s
        count = len(steps)
        rows = np.empty((count + 1, *s.pos.shape))
        rows[0] = s.pos
        j, ahead = 0, count
        while j < count:
            end = min(count, j + ahead)
            free = self._free_stretch(rows, steps, j, end)
            self._took_free(rows[j : j + free + 1], moved[j : j + free])
            j += free
            ahead *= 2
            if j < end:
                accepted, blocked_by = self._resolve(steps[j])
                s.travelled += np.hypot(*(accepted - s.pos).T)
                s.pos = accepted
                self._record_contacts(blocked_by, (s.tick + j) * s.substep_s)
                j += 1
                rows[j] = accepted
                ahead = 1
        return rows

    def _free_stretch(self, rows: FloatArray, steps: FloatArray, j: int, end: int) -> int:
        """Fill ``rows[j + 1 : end + 1]`` with free moves from ``rows[j]``; how many of the
        sub-steps ``j..end - 1`` are free before the first that collides."""
        s = self._s
        stretch = rows[j : end + 1]
        stretch[1:] = steps[j:end]
        np.add.accumulate(stretch, axis=0, out=stretch)
        ahead = stretch[1:]
        movers = np.flatnonzero(steps[j:end].any(axis=(0, 2)))
        radius = s.fleet.radius[movers]
        blocked = self._geometry.blocked(
            ahead[:, movers].reshape(-1, 2), np.tile(radius, len(ahead))
        )
        bad = blocked.reshape(len(ahead), -1).any(axis=1)
        if len(s.names) > 1:
            bad |= disc_overlaps(ahead, s.fleet.radius).any(axis=(1, 2))
        return int(np.argmax(bad)) if bad.any() else len(ahead)

    def _took_free(self, rows: FloatArray, moved: BoolArray) -> None:
        """Commit free sub-steps, from ``rows[0]`` (the present positions) through the
        rest: distances travelled, and the contacts that end on the way."""
        s = self._s
        if not len(moved):
            return
        diff = rows[1:] - rows[:-1]
        travelled = np.concatenate((s.travelled[None], np.hypot(diff[..., 0], diff[..., 1])))
        s.travelled = np.add.accumulate(travelled, axis=0)[-1]
        s.pos = rows[-1].copy()
        if s.contacts.any() and moved.any():
            s.contacts = s.contacts & self._near(rows[1:][moved]).all(axis=0)

    def _near(self, pos: FloatArray) -> BoolArray:
        """(..., N, targets): what each robot at ``pos`` (..., N, 2) is within the contact
        margin of."""
        s = self._s
        flat = pos.reshape(-1, 2)
        radius = np.tile(s.fleet.radius, len(flat) // len(s.names))
        walls, obstacles = self._geometry.hits(flat, radius + CONTACT_MARGIN_M)
        shape = (*pos.shape[:-1], -1)
        near = disc_overlaps(pos, s.fleet.radius + CONTACT_MARGIN_M / 2.0)
        near = near | np.swapaxes(near, -1, -2)
        result: BoolArray = np.concatenate(
            (walls.reshape(shape), obstacles.reshape(shape), near), axis=-1
        )
        return result

    def _resolve(self, step: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Positions after collisions, and what blocked or was hit, (N, targets)."""
        s = self._s
        candidate = s.pos + step
        walls, obstacles = self._geometry.hits(candidate, s.fleet.radius)
        pairs = np.zeros((len(s.names), len(s.names)), dtype=bool)
        blocked: BoolArray = np.any(walls, axis=1) | np.any(obstacles, axis=1)
        if blocked.any():
            candidate[blocked] = self._stop_at_contact(
                s.pos[blocked], step[blocked], s.fleet.radius[blocked]
            )
        moved: BoolArray = np.any(candidate != s.pos, axis=1)
        while len(s.names) > 1:
            overlaps = disc_overlaps(candidate, s.fleet.radius)
            if not overlaps.any():
                break
            pairs |= overlaps
            i, j = np.nonzero(overlaps)
            back = np.zeros_like(moved)
            back[i] = moved[i]
            back[j] |= moved[j]
            assert back.any(), "two robots overlap that did not move"
            candidate[back] = s.pos[back]
            moved &= ~back
        return candidate, np.concatenate((walls, obstacles, pairs | pairs.T), axis=1)

    def _stop_at_contact(
        self, start: FloatArray, step: FloatArray, radius: FloatArray
    ) -> FloatArray:
        """The farthest point along each step (to 1/64 of it) that hits no wall or obstacle."""
        low, high = np.zeros(len(start)), np.ones(len(start))
        for _ in range(6):
            middle = (low + high) / 2.0
            clear = ~self._geometry.blocked(start + middle[:, None] * step, radius)
            low = np.where(clear, middle, low)
            high = np.where(clear, high, middle)
        result: FloatArray = start + low[:, None] * step
        return result

    def _record_contacts(self, blocked_by: BoolArray, time_s: float) -> None:
        """Record contacts that begin in the sub-step starting at ``time_s``; a contact
        lasts until the gap exceeds the margin."""
        s = self._s
        lasting = s.contacts
        if lasting.any():
            lasting = lasting & self._near(s.pos)
        new = blocked_by & ~s.contacts
        if new.any():
            for i, j in np.argwhere(new):
                kind, other = self._targets[j]
                x, y = s.pos[i]
                s.collisions.append(Collision(time_s, s.names[i], kind, other, float(x), float(y)))
        s.contacts = blocked_by | lasting

    def _trace_block(self, block: Block, positions: FloatArray | None) -> None:
        """Trace the poses at the sub-steps of ``block`` that fall on the trace period."""
        period, first = self._trace_ticks, self._s.tick + 1
        if period is None:
            return
        for tick in range(first + (-first) % period, first + block.size, period):
            j = tick - self._s.tick
            pos = self._s.pos if positions is None else positions[j]
            heading = self._s.heading if block.headings is None else block.headings[j]
            self._record_trace(tick, pos, heading)

    def _record_trace(self, tick: int, pos: FloatArray, heading: FloatArray) -> None:
        s = self._s
        s.trace_times.append(tick * s.substep_s)
        s.trace_pos.append(pos.copy())
        s.trace_heading.append(heading.copy())


def _ticks(period_s: float, substep_s: float) -> int:
    return max(1, round(period_s / substep_s))
