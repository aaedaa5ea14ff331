"""The simulated world in real time, for bots in other processes: what
``python -m swarm world`` runs (docs/world.md).

:func:`serve_world` builds the world of :mod:`swarm.experiments.mission` (the same scene,
placement, robot parameters and calibrations for a seed), with its emulated XBees on ptys
(:attr:`~swarm.sim.simworld.SerialKind.PTY`) and one emulated ``zumy_lcm_node`` per robot
(:mod:`swarm.sim.zumy_node`) on the LCM URL given, and runs it on the running asyncio loop
at wall-clock speed until ``stop`` is set or ``duration_s`` of world time has passed.

It writes into ``out``:

- ``calibration.toml``: each robot's calibration, as ``python -m swarm calibrate`` would
  find it (fitted on the robot's simulated station, on virtual time);
- ``dev/<name>``: each robot's stable link to its module's current ``/dev/pts/K``;
- ``swarm.toml``: the swarm file for ``python -m swarm run --bot N --config``, written
  atomically once the ptys exist, ports ``serial://OUT/dev/<name>?baud=57600&api=1``;
- ``truth.csv``: ``t_s,bot,x_m,y_m,heading_rad,left_cmd,right_cmd``, one row per robot
  every 0.1 s of world time, flushed as it goes;
- ``world.lcmlog``: an LCM event log (utime: the wall clock in µs, as ``lcm-logger``
  writes it) of ``<bot>/pose`` (ground truth at 10 Hz, also published for viewers),
  ``<bot>/base_cmd`` (every command the nodes heard) and ``<bot>/carrier_state`` (every
  report they published), the channels and types of :mod:`swarm.experiments.mission_log`.

Guaranteed: ``ready(path of swarm.toml)`` is called once everything above exists and the
modules, nodes and clock are served; on every way out the files are closed, the ptys
released and the links removed (``swarm.toml`` and the other outputs stay). A bad option is
a :class:`~swarm.errors.ConfigError` naming it, before anything is written. Unplugs
(:class:`Unplug`) happen at their world times, each told through ``say``.
Not guaranteed: the 10 Hz and 2 Hz periods are kept by the loop's sleeps, so they drift
with its load; ``header.time`` of the poses is the wall clock, as every sender's is.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import math
import os
import sys
import time
from collections.abc import AsyncIterator, Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import lcm

from swarm.actors import vtime
from swarm.calibrate import calibrate
from swarm.calibrate_stations import simulated_robot, simulated_station
from swarm.errors import ConfigError, UsageError
from swarm.experiments.mission import MissionConfig, mission_scene
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import header
from swarm.lcmtypes.swarm_msgs import pose
from swarm.motion.calibration import Calibration
from swarm.motion.calibration_file import write_calibrations
from swarm.sim.simworld import Fidelity, SerialKind, SimWorld
from swarm.sim.zumy_node import ZumyNode, serve_nodes
from swarm.swarm_file import BotEntry, MissionSettings, SwarmConfig, format_swarm_file

__all__ = [
    "PROGRESS_PERIOD_S",
    "TRUTH_COLUMNS",
    "TRUTH_PERIOD_S",
    "Unplug",
    "WorldOptions",
    "serve_world",
]

TRUTH_PERIOD_S = 0.1
"""truth.csv rows and published poses: 10 Hz."""
PROGRESS_PERIOD_S = 10.0
TRUTH_COLUMNS = ("t_s", "bot", "x_m", "y_m", "heading_rad", "left_cmd", "right_cmd")
OUTPUTS = ("calibration.toml", "swarm.toml", "truth.csv", "world.lcmlog")

Say = Callable[[str], None]


@dataclass(frozen=True, slots=True)
class Unplug:
    """Unplug ``robot``'s radio at ``at_s`` of world time, for ``for_s`` seconds."""

    robot: str
    at_s: float
    for_s: float

    def __str__(self) -> str:
        return f"{self.robot}@{self.at_s:g}:{self.for_s:g}"


@dataclass(frozen=True, slots=True)
class WorldOptions:
    """What ``python -m swarm world`` was asked for."""

    out: Path
    lcm_url: str
    scene: str = "corridor"
    bots: int = 3
    seed: int = 1
    duration_s: float | None = None
    mission: MissionSettings = field(default_factory=MissionSettings)
    hop_m: float = 1.0
    unplugs: tuple[Unplug, ...] = ()

    def mission_config(self) -> MissionConfig:
        """The mission harness's config for this world (a ConfigError naming the option)."""
        m = self.mission
        try:
            return MissionConfig(
                scene=self.scene, bots=self.bots, mission=m.kind, algorithm=m.algorithm,
                seed=self.seed, link_dbm=m.link_dbm, hop_m=self.hop_m, margin_db=m.margin_db,
            )  # fmt: skip
        except UsageError as exc:
            raise ConfigError(str(exc)) from exc


def _stdout(line: str) -> None:
    print(line, flush=True)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def open_lcm(url: str) -> lcm.LCM:
    """An LCM instance for ``url``; a ConfigError naming ``--lcm`` if it cannot be opened."""
    try:
        return lcm.LCM(url)
    except (OSError, RuntimeError, ValueError) as exc:
        raise ConfigError(f"--lcm {url}: cannot open LCM: {exc}") from exc


def robot_calibrations(seed: int, bots: int) -> dict[int, Calibration]:
    """Each robot's calibration, fitted on its simulated station on virtual time."""

    async def fitted() -> dict[int, Calibration]:
        found = {}
        for address in range(1, bots + 1):
            found[address], _ = await calibrate(simulated_station(seed, address))
        return found

    return vtime.run(fitted())


async def serve_world(
    options: WorldOptions,
    ready: Callable[[Path], None],
    *,
    stop: asyncio.Event | None = None,
    say: Say = _stdout,
    progress: Say = _stderr,
) -> None:
    """Serve the world of ``options`` until ``stop`` is set or its duration has passed."""
    config = options.mission_config()
    scene = mission_scene(config)
    names = tuple(r.name for r in scene.robots)
    _check_unplugs(options.unplugs, names)
    out = options.out.resolve()
    lc = open_lcm(options.lcm_url)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {options.out}: cannot create it: {exc}") from exc
    calibrations = await asyncio.to_thread(robot_calibrations, options.seed, options.bots)
    write_calibrations(out / "calibration.toml", calibrations)
    sim = SimWorld(
        scene,
        seed=options.seed,
        robot_params=[simulated_robot(options.seed, a) for a in range(1, options.bots + 1)],
        fidelity=Fidelity.BYTES,
        serial=SerialKind.PTY,
        link_dir=out / "dev",
    )
    try:
        async with _outputs(out) as (truth, log):
            nodes = [
                ZumyNode(lc, sim.world, name, before_command=sim.sync, tap=log.write)
                for name in names
            ]
            swarm_toml = _write_swarm_file(out, options, sim)
            await _serve(
                options, sim, lc, nodes, truth, log, stop, say, progress, swarm_toml, ready
            )
    finally:
        sim.close()


async def _serve(
    options: WorldOptions,
    sim: SimWorld,
    lc: lcm.LCM,
    nodes: list[ZumyNode],
    truth: _Truth,
    log: _Log,
    stop: asyncio.Event | None,
    say: Say,
    progress: Say,
    swarm_toml: Path,
    ready: Callable[[Path], None],
) -> None:
    async with asyncio.TaskGroup() as group:
        tasks = [
            group.create_task(sim.run(), name="world"),
            group.create_task(serve_nodes(lc, nodes), name="nodes"),
            group.create_task(_sample(sim, lc, truth, log), name="truth"),
            group.create_task(_progress(sim, progress), name="progress"),
        ]
        tasks += [group.create_task(_unplug(sim, u, say)) for u in options.unplugs]
        for name in sim.names:
            say(f"world: {name} on {sim.pty_path(name)} as {sim.port_path(name)}")
        ready(swarm_toml)
        await _until_done(sim, options.duration_s, stop)
        for task in tasks:
            task.cancel()
    for node in nodes:
        node.close()


async def _until_done(sim: SimWorld, duration_s: float | None, stop: asyncio.Event | None) -> None:
    stopped = asyncio.ensure_future((stop or asyncio.Event()).wait())
    try:
        if duration_s is None:
            await stopped
            return
        remaining = duration_s - sim.sync()
        await asyncio.wait([stopped], timeout=max(0.0, remaining))
    finally:
        stopped.cancel()


def _check_unplugs(unplugs: tuple[Unplug, ...], names: tuple[str, ...]) -> None:
    for unplug in unplugs:
        if unplug.robot not in names:
            raise ConfigError(
                f"--unplug {unplug}: no robot {unplug.robot!r}; robots: {', '.join(names)}"
            )


def _write_swarm_file(out: Path, options: WorldOptions, sim: SimWorld) -> Path:
    bots = tuple(
        BotEntry(address, name, sim.url(name)) for address, name in enumerate(sim.names, start=1)
    )
    config = SwarmConfig(
        str(out / "swarm.toml"),
        bots,
        lcm=options.lcm_url,
        calibration_file=Path("calibration.toml"),
        mission=options.mission,
    )
    comment = (
        f"Written by python -m swarm world --scene {options.scene} --bots {options.bots} "
        f"--seed {options.seed}.\nThe ports are the world's stable links to its emulated XBees."
    )
    path = out / "swarm.toml"
    fresh = out / ".swarm.toml.new"
    fresh.write_text(format_swarm_file(config, comment=comment), encoding="utf-8")
    os.replace(fresh, path)
    return path


class _Truth:
    """truth.csv, flushed after every tick."""

    def __init__(self, file: IO[str]) -> None:
        self._file = file
        self._writer = csv.writer(file, lineterminator="\n")
        self._writer.writerow(TRUTH_COLUMNS)
        file.flush()

    def tick(self, sim: SimWorld) -> None:
        now_s = sim.sync()
        truth = sim.truth
        positions, headings, wheels = truth.positions(), truth.headings(), truth.wheel_commands()
        for i, name in enumerate(sim.names):
            self._writer.writerow(
                (f"{now_s:.3f}", name, f"{positions[i, 0]:.4f}", f"{positions[i, 1]:.4f}",
                 f"{headings[i]:.4f}", f"{wheels[i, 0]:.4f}", f"{wheels[i, 1]:.4f}")
            )  # fmt: skip
        self._file.flush()


class _Log:
    """world.lcmlog: every event with the wall clock as its utime."""

    def __init__(self, log: lcm.EventLog) -> None:
        self._log = log

    def write(self, channel: str, data: bytes) -> None:
        self._log.write_event(round(time.time() * 1e6), channel, data)


@contextlib.asynccontextmanager
async def _outputs(out: Path) -> AsyncIterator[tuple[_Truth, _Log]]:
    with _opened(out) as (file, log):
        yield _Truth(file), _Log(log)


@contextlib.contextmanager
def _opened(out: Path) -> Iterator[tuple[IO[str], lcm.EventLog]]:
    try:
        file = open(out / "truth.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write truth.csv: {exc}") from exc
    try:
        log = lcm.EventLog(str(out / "world.lcmlog"), "w", overwrite=True)
    except (OSError, ValueError) as exc:
        file.close()
        raise ConfigError(f"--out {out}: cannot write world.lcmlog: {exc}") from exc
    try:
        yield file, log
    finally:
        file.close()
        log.close()


async def _sample(sim: SimWorld, lc: lcm.LCM, truth: _Truth, log: _Log) -> None:
    seqs = dict.fromkeys(sim.names, 0)
    while True:
        truth.tick(sim)
        for name, where in zip(sim.names, sim.truth.poses(), strict=True):
            msg: Any = new_message(pose)
            msg.header = new_message(header)
            msg.header.seq, msg.header.time = seqs[name], time.time()
            msg.bot = name
            msg.x_m, msg.y_m, msg.heading_rad = where.x_m, where.y_m, where.heading_rad
            data: bytes = msg.encode()
            lc.publish(f"{name}/pose", data)
            log.write(f"{name}/pose", data)
            seqs[name] += 1
        await asyncio.sleep(TRUTH_PERIOD_S)


async def _progress(sim: SimWorld, progress: Say) -> None:
    while True:
        await asyncio.sleep(PROGRESS_PERIOD_S)
        now_s = sim.sync()
        where = " ".join(
            f"{name} ({p.x_m:.2f}, {p.y_m:.2f})"
            for name, p in zip(sim.names, sim.truth.poses(), strict=True)
        )
        progress(f"world: t={now_s:.0f} s {where}")


async def _unplug(sim: SimWorld, unplug: Unplug, say: Say) -> None:
    await asyncio.sleep(max(0.0, unplug.at_s - sim.sync()))
    device = sim.pty_path(unplug.robot)
    sim.unplug(unplug.robot)
    say(f"world: t={sim.sync():.1f} s unplugged {unplug.robot} ({device}) for {unplug.for_s:g} s")
    await asyncio.sleep(unplug.for_s)
    await sim.replug(unplug.robot)
    say(f"world: t={sim.sync():.1f} s replugged {unplug.robot} on {sim.pty_path(unplug.robot)}")


def parse_unplug(text: str) -> Unplug:
    """``NAME@AT_S:FOR_S`` (for ``--unplug``); ValueError saying what is expected."""
    name, at, rest = text.partition("@")
    at_text, colon, for_text = rest.partition(":")
    if not (name and at and colon):
        raise ValueError(f"{text!r}: expected NAME@AT_S:FOR_S, for example 02@5:3")
    try:
        at_s, for_s = float(at_text), float(for_text)
    except ValueError:
        raise ValueError(f"{text!r}: AT_S and FOR_S must be numbers of seconds") from None
    if not (math.isfinite(at_s) and math.isfinite(for_s) and at_s >= 0 and for_s > 0):
        raise ValueError(f"{text!r}: need AT_S >= 0 and FOR_S > 0 seconds")
    return Unplug(name, at_s, for_s)
