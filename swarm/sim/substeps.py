"""Every robot's battery, wheels and heading over a block of sub-steps; the draw order.

:class:`swarm.sim.world.World` advances in *blocks*: consecutive sub-steps during which
the wheel commands stay as they are. :func:`plan` computes, for every robot at once and
for the whole block, all that does not depend on where the robots are; the world then
moves the robots along the planned displacements and resolves collisions. A collision
changes nothing planned: it stops a robot's centre, and its heading, wheels and battery
go on as before.

Per sub-step, with the formulas of :mod:`swarm.sim.robot`:

1. the battery current from the commands (nothing once the pack is empty), and the
   terminal voltage at the charge the sub-step starts with;
2. each wheel's target speed at that voltage (zero once the pack is empty), and its speed
   after the first-order lag; a wheel whose target is zero and whose speed falls below
   ``COAST_SPEED_M_S`` comes to rest;
3. body speed and yaw rate, with the floor's heading noise; the displacement, along the
   mid-step heading; the heading, wrapped into [-pi, pi) (which may move a resting
   robot's heading by an ulp, until it settles);
4. the charge drains by ``current * substep_s`` (to no less than zero);
5. robot ``i`` reports its battery at the end of sub-step ``k`` (the one ending at
   ``k * substep_s``) when ``(k + phase_i) % period == 0`` and its charge is still above
   zero: the terminal voltage of step 1 plus a normal reading noise, rounded to float32.

Draw order. The generator gives standard normals only, in this order: for each sub-step
in time order, one per robot in array order (the floor's heading noise, drawn for a
robot at rest too), then one per robot whose report falls due at the end of that
sub-step, in array order (the reading noise). A block takes all of its normals in one
call; as the generator's normals are one stream however they are asked for, this is the
same sequence as taking them sub-step by sub-step. The seeded numbers of every run depend
on this order: changing it changes every seeded figure.

Guarantees: a block gives the same result, bit for bit, as the same sub-steps taken in
shorter blocks, so a seeded run does not depend on how time is cut: every array operation
is either element-wise or, along time, a sequential accumulation (never a pairwise sum),
and the recurrences (wheel lag, heading wrap) run one sub-step at a time. This rests on
numpy giving an element the same result whatever the shape of the array it is in, which
``tests/sim/test_world.py`` checks against one sub-step at a time.
A block stops early after the sub-step in which a battery becomes empty
(:attr:`Block.emptied`): from then on that robot draws no current and its wheels lose
their drive, which the next block's :class:`Drive` knows.

Not guaranteed: the same bits on another machine or numpy build (the transcendental
functions are numpy's).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from swarm.arrays import BoolArray, FloatArray, IndexArray, IntArray, wrap_angle
from swarm.sim.robot import (
    RobotParams,
    body_motion,
    displacement,
    pack_voltage_v,
    wheel_speed_m_s,
)
from swarm.sim.scene import Floor

__all__ = ["COAST_SPEED_M_S", "Block", "Drive", "Fleet", "plan"]

COAST_SPEED_M_S = 0.005
"""A wheel with no drive whose speed falls below this is at rest (snapped to zero)."""

_NONE = np.zeros(0, dtype=np.intp)
_NO_VALUES = np.zeros(0)


@dataclass(frozen=True, slots=True, eq=False)
class Fleet:
    """What stays fixed over a world's life: each robot's parameters as a column (N,) or
    (N, 1), the sub-step, the floor, and the battery reports' schedule."""

    radius: FloatArray
    track: FloatArray
    gain: FloatArray
    """(N, 2): left and right motor strength."""
    turn_gain: FloatArray
    deadband: FloatArray
    low_gain: FloatArray
    v_sat: FloatArray
    lag: FloatArray
    """(N, 1): the fraction of the gap to its target a wheel's speed closes per sub-step."""
    capacity_as: FloatArray
    idle_a: FloatArray
    motor_a: FloatArray
    resistance: FloatArray
    voltage_noise: FloatArray
    substep_s: float
    floor: Floor
    phase: IntArray
    """Each robot's offset in the report schedule, in sub-steps."""
    period_ticks: int
    """Sub-steps between two reports of one robot."""
    report_wait: tuple[int, ...]
    """Entry ``k % period_ticks``: sub-steps from tick ``k`` to the next one (``k`` itself
    included) at which some robot is scheduled to report."""

    @classmethod
    def of(
        cls,
        params: Sequence[RobotParams],
        *,
        substep_s: float,
        floor: Floor,
        phase: IntArray,
        period_ticks: int,
    ) -> Fleet:
        """The columns of ``params``."""
        n = len(params)

        def column(field: str) -> FloatArray:
            return np.array([getattr(p, field) for p in params], dtype=np.float64).reshape(n)

        return cls(
            radius=column("radius_m"),
            track=column("track_m"),
            gain=np.stack([column("left_gain"), column("right_gain")], axis=1).reshape(n, 2),
            turn_gain=column("turn_gain"),
            deadband=column("deadband_duty")[:, None],
            low_gain=column("low_duty_gain_m_s")[:, None],
            v_sat=column("saturation_speed_m_s")[:, None],
            lag=(1.0 - np.exp(-substep_s / column("motor_time_constant_s")))[:, None],
            capacity_as=column("battery_capacity_mah") * 3.6,
            idle_a=column("idle_current_a"),
            motor_a=column("motor_current_a")[:, None],
            resistance=column("internal_resistance_ohm"),
            voltage_noise=column("voltage_noise_v"),
            substep_s=substep_s,
            floor=floor,
            phase=phase,
            period_ticks=period_ticks,
            report_wait=_report_wait(phase, period_ticks),
        )


@dataclass(frozen=True, slots=True, eq=False)
class Drive:
    """What stays fixed while the commands do and no battery empties."""

    command: FloatArray
    """(N, 2): the duties, a copy."""
    commanded: BoolArray
    """Robots with a non-zero duty."""
    any_commanded: bool
    alive: BoolArray
    """Robots whose battery is not empty."""
    current: FloatArray
    drain: FloatArray
    """Charge lost per sub-step."""
    draining: BoolArray
    safe_until: int
    """No battery can become empty in a sub-step that ends at or before this tick."""

    @classmethod
    def of(cls, fleet: Fleet, command: FloatArray, charge: FloatArray, tick: int) -> Drive:
        """The drive of robots running ``command`` (N, 2) with ``charge`` (N,) after sub-step
        ``tick``."""
        alive = charge > 0.0
        load = (fleet.motor_a * np.abs(command)).sum(axis=1)
        current = np.where(alive, fleet.idle_a + load, 0.0)
        drain = current * fleet.substep_s / fleet.capacity_as
        draining = drain > 0.0
        safe = tick + _safe_ticks(charge[draining], drain[draining])
        commanded: BoolArray = np.any(command, axis=1)
        return cls(
            command.copy(), commanded, bool(commanded.any()), alive, current, drain, draining, safe
        )


class Block(NamedTuple):
    """The plan of ``size`` sub-steps. Row ``j`` of an array of ``size + 1`` rows is the
    state after ``j`` sub-steps; row ``j`` of an array of ``size`` rows, sub-step ``j``.
    (A named tuple, not a dataclass: one is made per block, and this is cheaper.)"""

    size: int
    charges: FloatArray
    """(size + 1, N)."""
    wheel_v: FloatArray
    """(N, 2): wheel speeds after the block."""
    headings: FloatArray | None
    """(size + 1, N); ``None`` if no heading changes."""
    steps: FloatArray | None
    """(size, N, 2): each sub-step's displacement, if unobstructed; ``None`` if no robot moves."""
    moved: BoolArray | None
    """(size,): whether some robot's displacement is non-zero (``None`` with no steps)."""
    reporters: IndexArray
    """The robots that report in this block."""
    reports: FloatArray
    """Their last reports (volts, float32 values)."""
    emptied: bool
    """A battery became empty in the last sub-step."""
    settled: bool
    """No robot turns any more, and wrapping no longer changes the final headings."""


def plan(
    fleet: Fleet,
    drive: Drive,
    *,
    tick: int,
    count: int,
    charge: FloatArray,
    wheel_v: FloatArray,
    heading: FloatArray,
    settled: bool,
    rng: np.random.Generator,
) -> Block:
    """Up to ``count`` (>= 1) sub-steps from sub-step ``tick`` on (``tick`` already taken),
    drawing the block's normals from ``rng``. ``settled``: wrapping does not change
    ``heading`` (as :attr:`Block.settled` said of the last block)."""
    charges, emptied = _charges(drive, charge, tick, count)
    count, n = len(charges) - 1, len(charge)
    due = _due(fleet, charges, tick + 1)
    normals = rng.standard_normal(count * n + (0 if due is None else int(np.count_nonzero(due))))
    floor_normal, reporters, reports = _split(fleet, drive, charges, due, normals)
    active = _active(drive, wheel_v)
    if not len(active):
        headings, settled = _headings(heading, None, count, settled)
        return Block(
            count, charges, wheel_v, headings, None, None, reporters, reports, emptied, settled
        )
    motion = _motion(fleet, drive, charges, wheel_v, heading, floor_normal, active)
    return Block(count, charges, *motion[:4], reporters, reports, emptied, motion[4])


def _motion(
    fleet: Fleet,
    drive: Drive,
    charges: FloatArray,
    wheel_v: FloatArray,
    heading: FloatArray,
    floor_normal: FloatArray,
    active: IndexArray,
) -> tuple[FloatArray, FloatArray, FloatArray | None, BoolArray, bool]:
    """Wheel speeds after the block, headings, steps (``None``: no robot moves), whether
    each sub-step moves a robot, and whether the headings settled."""
    count, n = floor_normal.shape
    wheels = _wheels(fleet, drive, charges, wheel_v, active)
    turn = np.zeros((count, n))
    speed, turn[:, active] = body_motion(
        wheels,
        track_m=fleet.track[active],
        turn_gain=fleet.turn_gain[active],
        dt_s=fleet.substep_s,
        floor=fleet.floor,
        normal=floor_normal[:, active],
    )
    headings, settled = _headings(heading, turn, count, False)
    assert headings is not None  # always computed when there is a turn array
    active_steps = displacement(speed, headings[:-1, active], turn[:, active], fleet.substep_s)
    moved: BoolArray = np.any(active_steps, axis=(1, 2))
    steps = None
    if moved.any():
        steps = np.zeros((count, n, 2))
        steps[:, active] = active_steps
    wheels_after = wheel_v.copy()
    wheels_after[active] = wheels[-1]
    return wheels_after, headings, steps, moved, settled


def _active(drive: Drive, wheel_v: FloatArray) -> IndexArray:
    """The robots that are commanded or whose wheels still turn."""
    if not (drive.any_commanded or np.count_nonzero(wheel_v)):
        return _NONE
    return np.flatnonzero(drive.commanded | wheel_v.any(axis=1))


def _charges(drive: Drive, charge: FloatArray, tick: int, count: int) -> tuple[FloatArray, bool]:
    """Rows 0..count of the charge, cut after the first sub-step that empties a battery."""
    charges = np.empty((count + 1, len(charge)))
    charges[0] = charge
    charges[1:] = drive.drain
    np.subtract.accumulate(charges, axis=0, out=charges)
    if tick + count <= drive.safe_until:
        return charges, False
    empty = (charges[1:] <= 0.0) & drive.draining
    if not empty.any():
        return charges, False
    last = int(np.argmax(empty.any(axis=1))) + 1
    charges = charges[: last + 1]
    charges[last] = np.maximum(charges[last], 0.0)
    return charges, True


def _safe_ticks(charge: FloatArray, drain: FloatArray) -> int:
    """A lower bound on the sub-steps before a battery with ``charge`` (at most 1)
    draining ``drain`` (> 0) per sub-step becomes empty.

    Each subtraction rounds by less than ``2**-52``, so k of them leave more than
    ``charge - k * (drain + 2**-52)``; the bound keeps 10 % of that and two in hand.
    """
    if not len(charge):
        return 1 << 62
    steps = float(np.min(charge / (drain + 2.0**-52)))
    return max(0, int(0.9 * steps) - 2)


def _report_wait(phase: IntArray, period_ticks: int) -> tuple[int, ...]:
    residue = np.arange(period_ticks)[:, None]
    wait = ((-phase[None, :] - residue) % period_ticks).min(axis=1, initial=period_ticks)
    return tuple(int(w) for w in wait)


def _due(fleet: Fleet, charges: FloatArray, first: int) -> BoolArray | None:
    """(count, N): which robots report at the end of each sub-step, from tick ``first``
    on; ``None`` if none does."""
    count = len(charges) - 1
    if fleet.report_wait[first % fleet.period_ticks] >= count:
        return None
    ticks = np.arange(first, first + count)
    schedule = (ticks[:, None] + fleet.phase) % fleet.period_ticks == 0
    due: BoolArray = schedule & (charges[1:] > 0.0)
    return due


def _split(
    fleet: Fleet, drive: Drive, charges: FloatArray, due: BoolArray | None, normals: FloatArray
) -> tuple[FloatArray, IndexArray, FloatArray]:
    """The block's normals, in draw order, as the floor's (count, N) and the reports."""
    count, n = len(charges) - 1, charges.shape[1]
    if due is None or not due.any():
        return normals.reshape(count, n), _NONE, _NO_VALUES
    per_step = np.count_nonzero(due, axis=1)
    before = np.concatenate(([0], np.cumsum(per_step)[:-1]))  # reports in earlier sub-steps
    rows = np.arange(count)
    floor_normal = normals[(rows * n + before)[:, None] + np.arange(n)]
    j, i = np.nonzero(due)  # in draw order
    noise = normals[(j + 1) * n + np.arange(len(j))] * fleet.voltage_noise[i]
    voltage = pack_voltage_v(charges[j, i], drive.current[i], fleet.resistance[i])
    values = (voltage + noise).astype(np.float32).astype(np.float64)
    order = np.full(due.shape, -1)
    order[j, i] = np.arange(len(j))
    last = order.max(axis=0)  # each robot's last report in the block
    reporters = np.flatnonzero(last >= 0)
    return floor_normal, reporters, values[last[reporters]]


def _wheels(
    fleet: Fleet, drive: Drive, charges: FloatArray, wheel_v: FloatArray, active: IndexArray
) -> FloatArray:
    """(count, A, 2): the speeds of the ``active`` robots' wheels after each sub-step."""
    voltage = pack_voltage_v(charges[:-1, active], drive.current[active], fleet.resistance[active])
    target = (
        wheel_speed_m_s(
            drive.command[active],
            gain=fleet.gain[active],
            deadband_duty=fleet.deadband[active],
            low_duty_gain_m_s=fleet.low_gain[active],
            saturation_speed_m_s=fleet.v_sat[active],
            voltage_v=voltage[:, :, None],
        )
        * drive.alive[active, None]
    )
    undriven = target == 0.0
    coasting = bool(undriven.any())
    lag = fleet.lag[active]
    out = np.empty_like(target)
    w = wheel_v[active]
    for j in range(len(target)):
        w += (target[j] - w) * lag
        if coasting:
            w[undriven[j] & (np.abs(w) < COAST_SPEED_M_S)] = 0.0
        out[j] = w
    return out


def _headings(
    heading: FloatArray, turn: FloatArray | None, count: int, settled: bool
) -> tuple[FloatArray | None, bool]:
    """(count + 1, N): headings after each sub-step, wrapped one sub-step at a time (or
    ``None``: ``heading`` throughout); and whether they have settled. ``turn`` is
    (count, N), or ``None`` for no turn at all.

    Once no robot turns any more and wrapping changes no heading, the rest are copies.
    """
    if turn is None and settled:
        return None, True
    turning = np.zeros(0, dtype=np.intp) if turn is None else np.flatnonzero(turn.any(axis=1))
    last_turn = int(turning[-1]) if len(turning) else -1
    out = np.empty((count + 1, len(heading)))
    out[0] = heading
    h, zero = heading, np.zeros_like(heading)
    for j in range(count):
        nxt = wrap_angle(h + (zero if turn is None or j > last_turn else turn[j]))
        out[j + 1] = nxt
        if j > last_turn and nxt.tobytes() == h.tobytes():
            out[j + 2 :] = nxt
            return out, True
        h = nxt
    return out, False
