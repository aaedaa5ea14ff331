"""A whole mission in the simulated world: every bot's full stack, on virtual time.

:func:`run_mission` builds a :class:`~swarm.sim.simworld.SimWorld` of the scene and seed,
places the bots (:func:`mission_scene`), calibrates each bot's motors as ``python -m swarm
calibrate`` would on its own robot, builds each bot through :mod:`swarm.bot` with a
:class:`~swarm.behaviour.chain.Chain` of one :class:`~swarm.behaviour.missions.ChainPlan`,
and runs them until the plan's last bot has completed the mission and every bot is a
sentry, or until ``until_s`` of sim time. Meanwhile it records (:class:`MissionRecord`)
what the bots did and heard and the world's ground truth, and counts what the protocol
observer saw.

- **Placement.** ``explore``: the scene's first N start slots; slot ``01`` is the anchor
  (roster order = slot order). ``leapfrog``: a straight chain from slot ``01`` along its
  heading, ``hop_m`` apart; ``roster[0]`` at the base is the back.
- **Addresses** are 1..N in roster order; names are the slots' (``01``...).

Guaranteed: a mission is a pure function of its :class:`MissionConfig` (the same config
gives the same record and counts; wall time aside). No bot reads another's state or the
ground truth: the harness alone does, to stop the run and to judge it.
Not guaranteed: that a mission completes; a stalled one runs to ``until_s``.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm.actors import vtime
from swarm.actors.behaviour import BehaviourReport
from swarm.actors.radio_config import RadioConfig
from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.chain import CHAIN_STATES, Chain, SentryState
from swarm.behaviour.io import Behaviour, Report, ReportKind
from swarm.behaviour.missions import ChainPlan, Mission
from swarm.bot import Bot, BotSpec, Site, build_bots, running
from swarm.calibrate import calibrate
from swarm.calibrate_stations import simulated_robot, simulated_station
from swarm.errors import ConfigError, UsageError
from swarm.experiments.ascent_results import SUCCESS_RADIUS_M
from swarm.experiments.mission_record import (
    BatteryReport,
    MissionRecord,
    MotorCommandSent,
    Reading,
    StateChange,
)
from swarm.machines import state_paths
from swarm.motion.calibration import Calibration
from swarm.motors import MotorCommand
from swarm.protocol.endpoint import Endpoint
from swarm.protocol.events import Event, Failed
from swarm.protocol.message import Kind, Message
from swarm.rssi.readings import RssiObservation
from swarm.sim.scene import Geometry, RobotStart, Scene, resolve_scene
from swarm.sim.simworld import Fidelity, SimWorld
from swarm.sim.world import WorldConfig
from swarm.swarm_file import MissionSettings, mission_plan
from swarm.testing import InvariantChecker, collect

__all__ = [
    "AscentRecord",
    "MissionConfig",
    "MissionRun",
    "ProgressFn",
    "mission_scene",
    "run_mission",
]

TRACE_PERIOD_S = 0.5
BATTERY_PERIOD_S = 0.5
"""The zumy_lcm_node publishes carrier_state at 2 Hz (docs/hardware.md)."""
PROGRESS_PERIOD_S = 10.0
EPSILON_S = 1e-6
"""A wake-up due this close is due now (the clock's sums of periods are not exact)."""


@dataclass(frozen=True, slots=True)
class MissionConfig:
    """One mission run: where, how many, what, how, which seed, for how long."""

    scene: str = "corridor"
    """A shipped scene's name, or a scene file's path."""
    bots: int = 4
    mission: Mission = Mission.EXPLORE
    algorithm: Algorithm = Algorithm.OURS
    seed: int = 1
    link_dbm: float = -80.0
    until_s: float = 7200.0
    fidelity: Fidelity = Fidelity.FRAMES
    hop_m: float = 1.0
    """Leapfrog's spacing of the starting chain."""
    margin_db: float = 3.0
    """Our descent's stop margin over ``link_dbm``: the chain stops its walkers nearer the
    minimal-connection level than the descent's own default (6 dB), since a check at rest
    still confirms every stop at ``link_dbm + confirm_db`` (docs/missions.md)."""
    calibrate: bool = True

    def __post_init__(self) -> None:
        if not 2 <= self.bots <= 32:
            raise UsageError(f"--bots must be within 2..32, got {self.bots}")
        if self.mission is Mission.LEAPFROG and self.bots < 3:
            raise UsageError(f"leapfrog needs at least 3 bots, got {self.bots}")
        if not (math.isfinite(self.until_s) and self.until_s > 0):
            raise UsageError(f"--until must be > 0 s, got {self.until_s}")
        if not (math.isfinite(self.link_dbm) and -100 <= self.link_dbm <= -30):
            raise UsageError(f"--link-dbm must be within -100..-30 dBm, got {self.link_dbm}")
        if not (math.isfinite(self.margin_db) and 0 <= self.margin_db <= 20):
            raise UsageError(f"--margin-db must be within 0..20 dB, got {self.margin_db}")
        if not (math.isfinite(self.hop_m) and 0.3 <= self.hop_m <= 20):
            raise UsageError(f"--hop-m must be within 0.3..20 m, got {self.hop_m}")


@dataclass(frozen=True, slots=True)
class AscentRecord:
    """One approach of one sentry by one walker, judged by the ground truth at its end."""

    bot: str
    target: str
    duration_s: float
    final_distance_m: float
    outcome: str
    success: bool
    """Arrived, and ended within ``SUCCESS_RADIUS_M`` (0.3 m) of the target, as in the
    ascent experiment."""


@dataclass(slots=True)
class MissionRun:
    """What a mission produced: its record and the counts the summary needs."""

    config: MissionConfig
    record: MissionRecord
    completed: bool = False
    wall_s: float = 0.0
    collisions: int = 0
    commands_submitted: int = 0
    commands_failed: int = 0
    violations: list[str] = field(default_factory=list)
    ascents: list[AscentRecord] = field(default_factory=list)
    final_states: dict[str, str] = field(default_factory=dict)


ProgressFn = Callable[[float, str, dict[str, str]], None]
"""Told every :data:`PROGRESS_PERIOD_S` of sim time: the time, the phase, each bot's state."""


def mission_scene(config: MissionConfig) -> Scene:
    """The scene with the mission's N robots placed (see the module docstring)."""
    scene = resolve_scene(config.scene)
    if len(scene.robots) < 1:
        raise ConfigError(f"{scene.source}: the scene has no start slots")
    if config.mission is Mission.EXPLORE:
        if len(scene.robots) < config.bots:
            raise ConfigError(
                f"{scene.source} has {len(scene.robots)} start slots; "
                f"--bots {config.bots} is too many"
            )
        return dataclasses.replace(scene, robots=scene.robots[: config.bots])
    base = scene.robots[0]
    dx, dy = math.cos(base.heading_rad), math.sin(base.heading_rad)
    robots = tuple(
        RobotStart(
            f"{k + 1:02d}",
            base.x_m + k * config.hop_m * dx,
            base.y_m + k * config.hop_m * dy,
            base.heading_rad,
        )
        for k in range(config.bots)
    )
    placed = dataclasses.replace(scene, robots=robots)
    free = Geometry(placed).blocked(
        np.array([[r.x_m, r.y_m] for r in robots]), np.zeros(len(robots))
    )
    if free.any():
        raise ConfigError(
            f"{scene.source}: a leapfrog chain of {config.bots} bots {config.hop_m:g} m apart "
            f"from slot 01 leaves the free floor; use fewer bots or a shorter --hop-m"
        )
    return placed


def run_mission(config: MissionConfig, progress: ProgressFn | None = None) -> MissionRun:
    """Run one mission on a virtual-time loop of its own."""
    started = time.perf_counter()
    mission_scene(config)
    run = vtime.run(_mission(config, progress))
    run.wall_s = time.perf_counter() - started
    return run


class _Recorder:
    """The run's taps and protocol observer, writing into the record."""

    def __init__(self, record: MissionRecord, checker: InvariantChecker) -> None:
        self.record = record
        self.checker = checker
        self.origin_s = 0.0
        self.submissions = 0
        self.failed = 0

    def reading(self, bot: str, obs: RssiObservation) -> None:
        t = obs.time_s - self.origin_s
        self.record.readings.append(Reading(t, bot, obs.sender, float(obs.rssi_dbm)))

    def motor_command(
        self, bot: str, command: MotorCommand, stamp: tuple[int, float] | None = None
    ) -> None:
        t = asyncio.get_running_loop().time() - self.origin_s
        self.record.motor_commands.append(MotorCommandSent(t, bot, command.left, command.right))

    def submitted(
        self, ep: Endpoint, seq: int, dst: int, kind: Kind, payload: bytes, now: float
    ) -> None:
        self.submissions += 1
        self.checker.submitted(ep, seq, dst, kind, payload, now)

    def sent(self, ep: Endpoint, messages: Sequence[Message], now: float) -> None:
        self.checker.sent(ep, messages, now)

    def observe(self, ep: Endpoint, event: Event, now: float) -> None:
        if isinstance(event, Failed):
            self.failed += 1
        self.checker.observe(ep, event, now)

    def check_endpoint(self, ep: Endpoint) -> None:
        self.checker.check_endpoint(ep)


async def _calibrations(config: MissionConfig) -> list[Calibration]:
    if not config.calibrate:
        return [Calibration() for _ in range(config.bots)]
    found = []
    for address in range(1, config.bots + 1):
        calibration, _ = await calibrate(simulated_station(config.seed, address))
        found.append(calibration)
    return found


def _plan(config: MissionConfig) -> ChainPlan:
    settings = MissionSettings(config.mission, config.algorithm, config.link_dbm, config.margin_db)
    return mission_plan(tuple(range(1, config.bots + 1)), settings)


def _specs(config: MissionConfig, sim: SimWorld, calibrations: list[Calibration]) -> list[BotSpec]:
    plan = _plan(config)

    def chain(spec: BotSpec) -> Behaviour:
        seed = int(np.random.SeedSequence([config.seed, spec.address, 0xC4A1]).generate_state(1)[0])
        return Chain(plan, spec.address, seed=seed % (2**31))

    return [
        BotSpec(
            address,
            sim.url(name),
            motor_url=f"sim://{name}",
            calibration=calibrations[address - 1],
            algorithm=config.algorithm,
            behaviour=chain,
            name=name,
        )
        for address, name in enumerate(sim.names, start=1)
    ]


async def _mission(config: MissionConfig, progress: ProgressFn | None) -> MissionRun:
    calibrations = await _calibrations(config)
    scene = mission_scene(config)
    sim = SimWorld(
        scene,
        seed=config.seed,
        world_config=WorldConfig(trace_period_s=TRACE_PERIOD_S),
        robot_params=[simulated_robot(config.seed, a) for a in range(1, config.bots + 1)],
        fidelity=config.fidelity,
    )
    names = sim.names
    base = scene.robots[0]
    record = MissionRecord(
        scene,
        sim.channel,
        RadioConfig(address=1).channel,
        names,
        tuple(range(1, config.bots + 1)),
        anchor=names[0],
        base_m=(base.x_m, base.y_m),
    )
    recorder = _Recorder(record, InvariantChecker(check_budget=False))
    bots = build_bots(
        _specs(config, sim, calibrations), Site(world=sim, observer=recorder, taps=recorder)
    )
    run = MissionRun(config, record)
    queues = [collect(bot.behaviour.reports) for bot in bots if bot.behaviour is not None]
    recorder.origin_s = asyncio.get_running_loop().time()
    record.clock_offset_s = sim.sync()
    async with running(*bots, world=sim):
        await _watch(config, sim, bots, run, recorder, progress, queues)
    _close(run, sim, bots, recorder)
    return run


async def _watch(
    config: MissionConfig,
    sim: SimWorld,
    bots: list[Bot],
    run: MissionRun,
    recorder: _Recorder,
    progress: ProgressFn | None,
    queues: list[Any],
) -> None:
    """Follow the reports (subscribed before the bots started, so none is missed) until
    the mission is complete or ``until_s``."""
    loop = asyncio.get_running_loop()
    start_s = recorder.origin_s
    merged: asyncio.Queue[BehaviourReport] = asyncio.Queue()

    async def pump(q: object) -> None:
        while True:
            merged.put_nowait(await q.get())  # type: ignore[attr-defined]

    tasks = [asyncio.ensure_future(pump(q)) for q in queues]
    walk_start: dict[str, float] = {}
    next_battery = next_progress = 0.0
    try:
        while True:
            now = loop.time() - start_s + EPSILON_S
            if now >= config.until_s:
                break
            wake = min(next_battery, next_progress, config.until_s)
            try:
                report = await asyncio.wait_for(merged.get(), timeout=max(EPSILON_S, wake - now))
            except TimeoutError:
                report = None
            now = loop.time() - start_s + EPSILON_S
            if now >= next_battery:
                _battery(sim, run.record, now)
                next_battery += BATTERY_PERIOD_S
            if now >= next_progress:
                if progress is not None:
                    progress(now, _phase(bots), _states(bots))
                next_progress += PROGRESS_PERIOD_S
            complete = report is not None and _note(report, run, sim, walk_start, start_s)
            if complete and all(isinstance(_core(b).state, SentryState) for b in bots):
                run.completed = True
                break
    finally:
        for t in tasks:
            t.cancel()
    run.record.end_s = loop.time() - start_s


def _core(bot: Bot) -> Chain:
    assert bot.behaviour is not None
    core = bot.behaviour.behaviour
    assert isinstance(core, Chain)
    return core


def _states(bots: list[Bot]) -> dict[str, str]:
    return {b.spec.label: _state_name(_core(b)) for b in bots}


_PATHS = state_paths(CHAIN_STATES)


def _state_name(core: Chain) -> str:
    return _PATHS[core.state]


def _phase(bots: list[Bot]) -> str:
    walking = [b.spec.label for b in bots if _state_name(_core(b)).startswith("WALKER")]
    sentries = sum(1 for b in bots if isinstance(_core(b).state, SentryState))
    if walking:
        return f"{', '.join(walking)} walking; {sentries} sentries"
    return f"{sentries} sentries"


def _battery(sim: SimWorld, record: MissionRecord, now: float) -> None:
    for name in sim.names:
        voltage = sim.world.actuator(name).reported_voltage()
        if voltage is not None:
            record.battery.append(BatteryReport(now, name, voltage))


def _note(
    report: BehaviourReport,
    run: MissionRun,
    sim: SimWorld,
    walk_start: dict[str, float],
    start_s: float,
) -> bool:
    """Record one behaviour report; True when it says the mission is complete."""
    item = report.item
    if not isinstance(item, Report):
        return False
    name = sim.names[report.bot - 1]
    t = report.time_s - start_s
    if item.kind is ReportKind.STATE:
        machine = str(item.get("machine"))
        change = StateChange(
            t,
            name,
            machine,
            str(item.get("source")),
            str(item.get("state")),
            str(item.get("trigger")),
        )
        run.record.states.append(change)
        if machine == "approach" and change.dest == "REQUESTING":
            walk_start[name] = t
        return False
    if item.kind is not ReportKind.NOTE or item.get("machine") != "chain":
        return False
    event = item.get("event")
    if event == "ascent":
        target = sim.names[int(item.get("target") or 1) - 1]
        me, there = sim.truth.pose(name), sim.truth.pose(target)
        distance = math.hypot(me.x_m - there.x_m, me.y_m - there.y_m)
        outcome = str(item.get("outcome"))
        run.ascents.append(
            AscentRecord(
                name,
                target,
                t - walk_start.get(name, t),
                distance,
                outcome,
                outcome == "arrived" and distance <= SUCCESS_RADIUS_M,
            )
        )
    return event == "mission_complete"


def _close(run: MissionRun, sim: SimWorld, bots: list[Bot], recorder: _Recorder) -> None:
    truth = sim.truth
    trace = truth.trace()
    record = run.record
    offset = record.clock_offset_s
    keep = trace.times_s - offset <= record.end_s + 1e-9
    record.trace_times_s = trace.times_s[keep] - offset
    record.trace_positions_m = trace.positions_m[keep]
    record.trace_headings_rad = trace.headings_rad[keep]
    record.final_positions_m = np.asarray(truth.positions(), dtype=np.float64).copy()
    record.final_headings_rad = np.asarray(truth.headings(), dtype=np.float64).copy()
    run.collisions = len(truth.collisions())
    run.commands_submitted = recorder.submissions
    run.commands_failed = recorder.failed
    run.violations = list(recorder.checker.violations)
    run.final_states = _states(bots)
