"""The ``ascent`` experiment: one walker finds one beaconing target by RSSI.

One trial (:func:`run_trial`), for seed ``s``:

- **The world.** A fresh :class:`~swarm.sim.simworld.SimWorld` of seed ``s``: an empty
  square arena (14 m by default, so walls rarely matter at a few metres), the calibrated
  channel (``antenna_gain_dbi`` shifts its absolute level, ``antenna_null_db`` sets how
  much weaker the antennas receive to their sides), two robots drawn with their built-in
  mismatch (:func:`~swarm.calibrate_stations.simulated_robot`).
- **The geometry** (:func:`trial_geometry`). The target at a random place and heading, at
  least 2 m from every wall; the walker ``distance_m`` away from it at a random bearing,
  with a random heading. Multipath therefore differs from trial to trial.
- **Calibration.** Before the trial the experimenter calibrates the walker's motors as
  ``python -m swarm calibrate`` would, on its own robot in the lab
  (:func:`~swarm.calibrate_stations.simulated_station`); the trial's clock starts after.
- **The bots.** Both run their whole stack, built by :mod:`swarm.bot`: radio (on an
  emulated XBee at ``bytes`` fidelity, a frame radio at ``frames``), protocol, sampler,
  beacon controller, motor actor on the world's robot. The walker's behaviour is an
  :class:`~swarm.behaviour.approach.Approach` of the target with the algorithm's navigator
  (:mod:`swarm.behaviour.navigators`): it asks the target to beacon (TRANSMIT_START, with
  the algorithm's beacon period), navigates, tells it ARRIVAL and TRANSMIT_STOP.
- **The end.** The walker's first ARRIVED report is its arrival claim (its time is the
  trial's ``duration_s``); the trial ends when the behaviour finishes or ``timeout_s``
  after it started. Then the robots' true distance is read from the world's ground
  truth, which no bot code can reach.

Everything runs on virtual time (:mod:`swarm.actors.vtime`), and a trial is a pure
function of its :class:`AscentSetup`: the same seed gives the same result.

Not guaranteed: that 14 m is always "large enough": a walker that wanders far can still
meet a wall; ``collisions`` counts every contact that began (walls and the target).
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field

import numpy as np

from swarm.actors import vtime
from swarm.actors.radio_config import RadioConfig
from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.io import Behaviour, Finish, Report, ReportKind
from swarm.behaviour.navigators import ascent_approach
from swarm.bot import BotSpec, Site, build_bots, running
from swarm.calibrate import calibrate
from swarm.calibrate_stations import simulated_robot, simulated_station
from swarm.errors import UsageError
from swarm.experiments.ascent_results import TrialResult
from swarm.motion.calibration import Calibration
from swarm.sim.channel import ChannelParams
from swarm.sim.pathloss import tx_power_dbm_for_pl
from swarm.sim.robot import Pose
from swarm.sim.scene import RobotStart, Scene
from swarm.sim.simworld import Fidelity, SimWorld
from swarm.sim.world import WorldConfig
from swarm.testing import collect

__all__ = [
    "TARGET",
    "WALKER",
    "AscentConfig",
    "AscentRun",
    "AscentSetup",
    "TrialTrace",
    "failed_run",
    "run_trial",
    "trial_geometry",
]

TARGET, WALKER = 1, 2
"""The bots' addresses."""

WALL_MARGIN_M = 2.0
"""How near a wall the target and the walker may start."""

TRACE_PERIOD_S = 0.2


@dataclass(frozen=True, slots=True)
class AscentConfig:
    """What every trial of one run shares."""

    algorithm: Algorithm = Algorithm.OURS
    distance_m: float = 1.0
    timeout_s: float = 1200.0
    antenna_gain_dbi: float = 0.0
    antenna_null_db: float = ChannelParams().antenna_null_depth_db
    """How much weaker an antenna receives to its sides than ahead (the simulated pattern)."""
    arena_m: float = 14.0
    calibrate: bool = True
    """Calibrate the walker before the trial (else it runs on the nominal calibration)."""
    fidelity: Fidelity = Fidelity.FRAMES
    """How the bots' radios are simulated (:class:`~swarm.sim.simworld.Fidelity`): ``frames``
    by default, shown equivalent to ``bytes`` for this experiment (docs/ascent.md)."""

    def __post_init__(self) -> None:
        room = self.arena_m - 2 * WALL_MARGIN_M
        if not 0.2 <= self.distance_m <= room:
            raise UsageError(f"distance must be within 0.2..{room:g} m, got {self.distance_m}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise UsageError(f"timeout must be > 0 s, got {self.timeout_s}")


@dataclass(frozen=True, slots=True)
class AscentSetup:
    """One trial: its number, its seed, the run's configuration, and whether to keep
    its trajectory (for the plot)."""

    trial: int
    seed: int
    config: AscentConfig
    trace: bool = False


@dataclass(frozen=True, slots=True)
class TrialTrace:
    """What the plot shows of one trial: the field around the target, the walker's path."""

    target_xy: tuple[float, float]
    walker_xy: np.ndarray = field(repr=False)
    """(T, 2) true positions every :data:`TRACE_PERIOD_S`."""
    field_extent: tuple[float, float, float, float]
    field_dbm: np.ndarray = field(repr=False)
    """The static RSSI field of the target (mean, antennas, shadowing, multipath)."""


@dataclass(frozen=True, slots=True)
class AscentRun:
    """A trial's result, and its trace when it was asked for."""

    result: TrialResult
    trace: TrialTrace | None = None


def trial_geometry(seed: int, distance_m: float, arena_m: float) -> tuple[Pose, Pose]:
    """The target's and the walker's start poses for ``seed`` (see the module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA5CE]))
    low, high = WALL_MARGIN_M, arena_m - WALL_MARGIN_M
    while True:
        tx, ty = rng.uniform(low, high, 2)
        bearing = rng.uniform(-math.pi, math.pi)
        wx = tx + distance_m * math.cos(bearing)
        wy = ty + distance_m * math.sin(bearing)
        if low <= wx <= high and low <= wy <= high:
            break
    th, wh = rng.uniform(-math.pi, math.pi, 2)
    return Pose(float(tx), float(ty), float(th)), Pose(wx, wy, float(wh))


def run_trial(setup: AscentSetup) -> AscentRun:
    """Run one trial on a virtual-time loop of its own."""
    return vtime.run(_trial(setup))


def failed_run(setup: AscentSetup, error: str) -> AscentRun:
    """The result of a trial that failed to run (``run_trials``' ``on_error``)."""
    return AscentRun(
        TrialResult.failed(setup.trial, setup.seed, setup.config.algorithm.value, error)
    )


async def _calibration(setup: AscentSetup) -> Calibration:
    if not setup.config.calibrate:
        return Calibration()
    calibration, _ = await calibrate(simulated_station(setup.seed, WALKER))
    return calibration


def _world(setup: AscentSetup) -> SimWorld:
    cfg = setup.config
    target, walker = trial_geometry(setup.seed, cfg.distance_m, cfg.arena_m)
    scene = Scene(
        cfg.arena_m,
        cfg.arena_m,
        robots=(
            RobotStart("target", target.x_m, target.y_m, target.heading_rad),
            RobotStart("walker", walker.x_m, walker.y_m, walker.heading_rad),
        ),
        source=f"the {cfg.arena_m:g} m ascent arena",
    )
    return SimWorld(
        scene,
        seed=setup.seed,
        channel_params=ChannelParams(
            antenna_gain_dbi=cfg.antenna_gain_dbi, antenna_null_depth_db=cfg.antenna_null_db
        ),
        world_config=WorldConfig(trace_period_s=TRACE_PERIOD_S if setup.trace else None),
        robot_params=[simulated_robot(setup.seed, TARGET), simulated_robot(setup.seed, WALKER)],
        fidelity=cfg.fidelity,
    )


def _specs(setup: AscentSetup, sim: SimWorld, calibration: Calibration) -> list[BotSpec]:
    cfg = setup.config
    seed = int(np.random.SeedSequence([setup.seed, WALKER, 0xB0]).generate_state(1)[0])

    def approach(spec: BotSpec) -> Behaviour:
        return ascent_approach(spec.algorithm, TARGET, seed=seed)

    return [
        BotSpec(TARGET, sim.url("target"), motor_url="sim://target", name="target"),
        BotSpec(
            WALKER,
            sim.url("walker"),
            motor_url="sim://walker",
            calibration=calibration,
            algorithm=cfg.algorithm,
            behaviour=approach,
            name="walker",
        ),
    ]


async def _trial(setup: AscentSetup) -> AscentRun:
    cfg = setup.config
    calibration = await _calibration(setup)
    sim = _world(setup)
    target, walker = build_bots(_specs(setup, sim, calibration), Site(world=sim))
    assert walker.behaviour is not None
    reports = collect(walker.behaviour.reports)
    loop = asyncio.get_running_loop()
    reported_s: float | None = None
    async with running(target, walker, world=sim):
        start_s = loop.time()
        deadline = start_s + cfg.timeout_s
        while True:
            try:
                report = await reports.get(deadline=deadline)
            except TimeoutError:
                break
            item = report.item
            if isinstance(item, Report) and item.kind is ReportKind.ARRIVED:
                reported_s = reported_s if reported_s is not None else report.time_s - start_s
            if isinstance(item, Finish):
                break
    truth = sim.truth
    index = truth.index_of("walker")
    t_pose, w_pose = truth.pose("target"), truth.pose("walker")
    result = TrialResult(
        trial=setup.trial,
        seed=setup.seed,
        algorithm=cfg.algorithm.value,
        duration_s=reported_s if reported_s is not None else cfg.timeout_s,
        reported_arrival=reported_s is not None,
        final_distance_m=math.hypot(w_pose.x_m - t_pose.x_m, w_pose.y_m - t_pose.y_m),
        path_length_m=float(truth.distance_travelled()[index]),
        collisions=sum(1 for c in truth.collisions() if c.robot == "walker"),
    )
    return AscentRun(result, _trace(sim) if setup.trace else None)


def _trace(sim: SimWorld) -> TrialTrace:
    truth = sim.truth
    trace = truth.trace()
    walker_xy = np.asarray(trace.positions_m[:, truth.index_of("walker"), :], dtype=np.float64)
    t = truth.pose("target")
    centre = np.array([t.x_m, t.y_m])
    reach = float(np.max(np.abs(walker_xy - centre))) if len(walker_xy) else 1.0
    half = max(0.6, reach + 0.3)
    steps = 121
    xs = np.linspace(t.x_m - half, t.x_m + half, steps)
    ys = np.linspace(t.y_m - half, t.y_m + half, steps)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    radio = RadioConfig(address=WALKER)
    field_dbm = sim.channel.field_dbm(
        centre,
        t.heading_rad,
        grid,
        radio.channel,
        tx_power_dbm_for_pl(4 if radio.power_level is None else radio.power_level),
    )
    extent = (float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1]))
    return TrialTrace((t.x_m, t.y_m), walker_xy, extent, np.asarray(field_dbm))
