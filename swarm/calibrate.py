"""Motor calibration: drive test patterns, measure where the robot went, fit its model.

The procedure (:func:`calibrate`) drives a robot through the legs of a
:class:`CalibrationPlan` with *raw* duties (:data:`RAW`: no trim, no compensation):

- straight legs at a low and a high duty (0.2 and 0.5 by default), each about
  ``leg_m`` long on a nominal robot, ``repeats`` times each; the station measures where
  the robot ended, in the frame of its start (forward and to the left);
- spins on the spot at the paper's turning duty (0.18, docs/hardware.md §2.3) of
  ``spin_turns`` turns, to the left and to the right, ``repeats`` times each; the
  station measures the angle turned.

Then it fits (:func:`fit`), in this order: the speed curve through the mean speed at
each duty (:func:`~swarm.motion.calibration.fit_speed_curve`; a straight leg's speed is
its arc length over its run time, so a robot that curves is not taken for a slow one);
the turn track from the spins' yaw rate and the curve's speed at the spin duty; the
trim from the straight legs' heading change (a wheel imbalance turns the robot by
``imbalance * length / turn_track``). The battery voltage the port reported at the end
of the legs becomes the reference voltage. The deadband is not measured: it keeps the
base calibration's.

Where the measurements come from is a :class:`Station` (as for the survey): in the
simulated world, the experimenter's ground truth (:mod:`swarm.calibrate_stations`),
never reachable from bot code; on a real robot, the operator's tape measure.

:func:`check` measures what matters to a behaviour with a calibration in force: a 1 m
straight drive at 0.15 m/s (:data:`CHECK_DRIVE`) and a 90° turn (:data:`CHECK_TURN`),
driven through the motor actor as a bot would.

Guaranteed: every leg is driven by a :class:`~swarm.actors.motor.MotorActor` under a
lease, so the robot stops if the procedure fails, is cancelled or the port fails (a leg
that does not end DONE is a ``LinkError``). Measurements that give a calibration out
of its bounds are a ``ConfigError`` saying which figure. Not guaranteed: accuracy
beyond what the floor allows (the simulated floor turns a robot by 2.9° per metre, at
random, :class:`swarm.sim.scene.Floor`); more repeats average it down.
"""

from __future__ import annotations

import asyncio
import enum
import math
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, replace
from statistics import fmean
from typing import Protocol

from swarm.actors.base import Mailbox, leaf_exceptions
from swarm.actors.motor import MotorActor, Move, Renew
from swarm.arrays import wrap_angle
from swarm.errors import ConfigError, LinkError, UsageError
from swarm.motion.calibration import Calibration, fit_speed_curve, trim_for
from swarm.motion.commands import Drive, Motion, MotionDone, MotionReport, MotionStatus, Turn
from swarm.motors import MotorPort

__all__ = [
    "CHECK_DRIVE",
    "CHECK_TURN",
    "RAW",
    "CalibrationPlan",
    "CheckResult",
    "Leg",
    "LegKind",
    "LegResult",
    "Placement",
    "Station",
    "calibrate",
    "check",
    "driving",
    "fit",
    "run_legs",
]

RAW = Calibration(max_compensation=1.0)
"""The calibration the legs are driven with: a drive at ``RAW.speed_at(d)`` runs both
wheels at duty ``d``, a spin at rate ``2 * RAW.speed_at(d) / RAW.turn_track_m`` at -d/+d."""

CHECK_DRIVE = Drive(0.15, distance_m=1.0)
CHECK_TURN = Turn(math.pi / 2)

Progress = Callable[[int, int, str], None]
"""``(legs done, legs in all, a line about the last one)``."""

_LEASE_S = 0.5
_RENEW_S = 0.1


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a robot ended, in the frame of its start: ``forward_m`` along its heading,
    ``left_m`` to its left, and its heading change when the station can tell."""

    forward_m: float
    left_m: float
    heading_rad: float | None = None

    @property
    def turn_rad(self) -> float:
        """The heading change: measured, or that of a constant-curvature arc through the
        end point (twice the chord's angle)."""
        if self.heading_rad is not None:
            return self.heading_rad
        return 2.0 * math.atan2(self.left_m, self.forward_m)

    @property
    def path_m(self) -> float:
        """The length of the constant-curvature arc from the start to the end point,
        tangent to the start heading."""
        chord = math.hypot(self.forward_m, self.left_m)
        half = math.atan2(self.left_m, self.forward_m)
        if abs(half) < 1e-9:
            return chord
        return chord * half / math.sin(half)


class Station(Protocol):
    """Where the legs are driven and measured."""

    @property
    def port(self) -> MotorPort:
        """The robot's motor port (the procedure's motor actor holds it)."""
        ...

    async def start_leg(self, description: str) -> None:
        """Put the robot on the start pose for the next leg."""
        ...

    async def measure_drive(self) -> Placement:
        """Where a straight leg took the robot."""
        ...

    async def measure_turn(self, commanded_rad: float) -> float:
        """The angle (signed, radians) a spin asked to turn ``commanded_rad`` turned."""
        ...


class LegKind(enum.Enum):
    DRIVE = "drive"
    SPIN = "spin"


@dataclass(frozen=True, slots=True)
class Leg:
    """One test pattern: ``motion`` driven with :data:`RAW` runs at ``duty``."""

    kind: LegKind
    duty: float
    motion: Motion
    description: str


@dataclass(frozen=True, slots=True)
class LegResult:
    """A leg as driven and measured."""

    leg: Leg
    run_s: float
    placement: Placement | None = None
    turned_rad: float | None = None
    voltage_v: float | None = None


@dataclass(frozen=True, slots=True)
class CalibrationPlan:
    """The legs of a calibration; see the module docstring."""

    low_duty: float = 0.2
    high_duty: float = 0.5
    leg_m: float = 1.0
    spin_duty: float = 0.18
    spin_turns: float = 2.0
    repeats: int = 2

    def __post_init__(self) -> None:
        db = RAW.deadband_duty
        if not db < self.low_duty < self.high_duty <= 1.0:
            raise UsageError(f"need {db} < low_duty < high_duty <= 1, got {self}")
        if not db < self.spin_duty <= 1.0:
            raise UsageError(f"need {db} < spin_duty <= 1, got {self.spin_duty}")
        if not (0 < self.leg_m <= 5.0 and 0 < self.spin_turns <= 5.0 and self.repeats >= 1):
            raise UsageError(f"need 0 < leg_m <= 5, 0 < spin_turns <= 5, repeats >= 1: {self}")

    def legs(self) -> tuple[Leg, ...]:
        out: list[Leg] = []
        for duty in (self.low_duty, self.high_duty):
            speed = RAW.speed_at(duty)
            for _ in range(self.repeats):
                motion = Drive(speed, duration_s=self.leg_m / speed)
                out.append(Leg(LegKind.DRIVE, duty, motion, f"straight at duty {duty:g}"))
        rate = 2.0 * RAW.speed_at(self.spin_duty) / RAW.turn_track_m
        angle = 2.0 * math.pi * self.spin_turns
        for _ in range(self.repeats):
            for sign, side in ((1.0, "left"), (-1.0, "right")):
                what = f"spin {self.spin_turns * 360:g}° {side} at duty {self.spin_duty:g}"
                out.append(Leg(LegKind.SPIN, self.spin_duty, Turn(sign * angle, rate), what))
        return tuple(out)


@asynccontextmanager
async def driving(
    port: MotorPort, calibration: Calibration
) -> AsyncIterator[Callable[[Motion], Awaitable[MotionReport]]]:
    """A motor actor on ``port``, for as long as the block runs; it yields a function
    that drives one motion under a renewed lease and returns its report."""
    actor = MotorActor(port, calibration, name="calibrate:motor")
    loop = asyncio.get_running_loop()

    async def drive(motion: Motion) -> MotionReport:
        box: Mailbox[MotionDone] = Mailbox(4, name="calibrate:done")
        tag = object()
        await actor.inbox.put(Move(motion, _LEASE_S, tag, box))
        while True:
            try:
                done = await box.get(deadline=loop.time() + _RENEW_S)
            except TimeoutError:
                if actor.inbox.closed or not actor.started:
                    raise LinkError("the motor actor stopped during a leg") from None
                await actor.inbox.put(Renew(tag))
                continue
            return done.report

    try:
        async with asyncio.TaskGroup() as group:
            task = group.create_task(actor.run(), name="calibrate:motor")
            started = asyncio.ensure_future(actor.wait_started())
            await asyncio.wait({started, task}, return_when=asyncio.FIRST_COMPLETED)
            started.cancel()
            try:
                yield drive
            finally:
                actor.stop()
    except BaseExceptionGroup as group:
        leaves = [e for e in leaf_exceptions(group) if not isinstance(e, asyncio.CancelledError)]
        if len(leaves) != 1:
            raise
        raise leaves[0] from leaves[0].__cause__


async def _drive_checked(
    drive: Callable[[Motion], Awaitable[MotionReport]], leg: str, motion: Motion
) -> MotionReport:
    report = await drive(motion)
    if report.status is not MotionStatus.DONE:
        raise LinkError(f"{leg}: the motors stopped before it was done ({report.status.value})")
    return report


async def run_legs(
    station: Station, plan: CalibrationPlan, progress: Progress | None = None
) -> list[LegResult]:
    """Drive and measure every leg of ``plan``."""
    legs = plan.legs()
    results: list[LegResult] = []
    async with driving(station.port, RAW) as drive:
        for i, leg in enumerate(legs):
            await station.start_leg(f"leg {i + 1} of {len(legs)}, {leg.description}")
            report = await _drive_checked(drive, leg.description, leg.motion)
            run_s = report.stopped_s - report.started_s
            voltage = station.port.battery_voltage()
            if leg.kind is LegKind.DRIVE:
                placement = await station.measure_drive()
                result = LegResult(leg, run_s, placement=placement, voltage_v=voltage)
            else:
                assert isinstance(leg.motion, Turn)
                turned = await station.measure_turn(leg.motion.angle_rad)
                result = LegResult(leg, run_s, turned_rad=turned, voltage_v=voltage)
            results.append(result)
            if progress is not None:
                progress(i + 1, len(legs), describe(result))
    return results


def describe(result: LegResult) -> str:
    """One line about a leg's result."""
    head = f"{result.leg.description}: "
    if result.placement is not None:
        p = result.placement
        return (
            head + f"{p.path_m:.3f} m in {result.run_s:.2f} s "
            f"({p.path_m / result.run_s:.3f} m/s), turned {math.degrees(p.turn_rad):+.1f}°"
        )
    assert result.turned_rad is not None
    rate = math.degrees(abs(result.turned_rad)) / result.run_s
    return head + f"{math.degrees(result.turned_rad):+.1f}° in {result.run_s:.2f} s ({rate:.0f}°/s)"


def fit(results: Sequence[LegResult], base: Calibration | None = None) -> Calibration:
    """The calibration the measured legs give (see the module docstring)."""
    base = base if base is not None else Calibration()
    drives = [r for r in results if r.placement is not None]
    spins = [r for r in results if r.turned_rad is not None]
    if not drives or not spins:
        raise UsageError("a calibration needs at least one straight leg and one spin")
    speeds: dict[float, list[float]] = {}
    for r in drives:
        assert r.placement is not None
        if not (r.placement.path_m > 0.01 and r.run_s > 0):
            raise ConfigError(f"{r.leg.description}: the robot hardly moved; check the motors")
        speeds.setdefault(r.leg.duty, []).append(r.placement.path_m / r.run_s)
    points = [(duty, fmean(values)) for duty, values in speeds.items()]
    slope, v_sat = fit_speed_curve(points, base.deadband_duty)
    curve = replace(base, speed_m_s_per_duty=slope, saturation_speed_m_s=v_sat)
    rate = fmean(abs(r.turned_rad or 0.0) / r.run_s for r in spins)
    if not rate > 0:
        raise ConfigError("the spins did not turn the robot; check the motors")
    track = 2.0 * curve.speed_at(spins[0].leg.duty) / rate
    placements = [r.placement for r in drives if r.placement is not None]
    imbalance = fmean(p.turn_rad * track / p.path_m for p in placements)
    voltages = [r.voltage_v for r in results if r.voltage_v is not None]
    values = {
        "trim": trim_for(max(min(imbalance, 1.9), -1.9), 0.0),
        "speed_m_s_per_duty": slope,
        "saturation_speed_m_s": v_sat,
        "turn_track_m": track,
        "reference_voltage_v": fmean(voltages) if voltages else base.reference_voltage_v,
    }
    try:
        return replace(base, **values)
    except UsageError as exc:
        raise ConfigError(f"the measurements do not give a usable calibration: {exc}") from exc


async def calibrate(
    station: Station,
    plan: CalibrationPlan | None = None,
    *,
    base: Calibration | None = None,
    progress: Progress | None = None,
) -> tuple[Calibration, list[LegResult]]:
    """Drive the legs of ``plan`` at ``station`` and fit; the calibration and the legs."""
    results = await run_legs(station, plan or CalibrationPlan(), progress)
    return fit(results, base), results


@dataclass(frozen=True, slots=True)
class CheckResult:
    """How far a calibration's 1 m drive and 90° turn were off."""

    distance_error_m: float
    """Path length driven minus 1 m."""
    lateral_m: float
    """How far left of the line the drive ended (right: negative)."""
    heading_error_rad: float
    """The heading change of the drive (it should be 0)."""
    turn_error_rad: float
    """The angle turned minus 90°."""


async def check(station: Station, calibration: Calibration, repeats: int = 1) -> list[CheckResult]:
    """Drive :data:`CHECK_DRIVE` and :data:`CHECK_TURN` with ``calibration``, ``repeats``
    times, and measure them."""
    out: list[CheckResult] = []
    async with driving(station.port, calibration) as drive:
        for i in range(repeats):
            await station.start_leg(f"check {i + 1} of {repeats}: 1 m straight")
            await _drive_checked(drive, "the 1 m check", CHECK_DRIVE)
            placement = await station.measure_drive()
            await station.start_leg(f"check {i + 1} of {repeats}: 90° left")
            await _drive_checked(drive, "the 90° check", CHECK_TURN)
            turned = await station.measure_turn(CHECK_TURN.angle_rad)
            out.append(
                CheckResult(
                    placement.path_m - CHECK_DRIVE.planned_m,
                    placement.left_m,
                    wrap_angle(placement.turn_rad),
                    turned - CHECK_TURN.angle_rad,
                )
            )
    return out
