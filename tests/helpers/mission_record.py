"""Synthetic mission records: a real scene and channel, scripted motion and events.

:func:`synthetic_record` builds a :class:`MissionRecord` as the harness would fill it, but
from a script of straight legs instead of a run: each :class:`Leg` moves one bot in a
straight line at constant speed, every other bot stands still. The chain's state changes,
the readings (each bot hears every other bot whose static field is at least -95 dBm, once
per trace sample, at that field rounded to a dBm), the motor commands (one per sample of a
moving bot) and the battery reports (every 10 s) follow from the script, so a test knows
what each output must contain.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarm.experiments.coverage import link_series_dbm
from swarm.experiments.mission_record import (
    BatteryReport,
    MissionRecord,
    MotorCommandSent,
    Reading,
    StateChange,
)
from swarm.sim.channel import Channel
from swarm.sim.scene import named_scene

RADIO_CHANNEL = 0x0E
HEARD_DBM = -95.0
BATTERY_PERIOD_S = 10.0


@dataclass(frozen=True, slots=True)
class Leg:
    """Bot ``bot`` (an index) drives from where it is to ``to_m`` between the two times."""

    bot: int
    start_s: float
    end_s: float
    to_m: tuple[float, float]


EXPLORE_LEGS = (
    Leg(1, 10.0, 40.0, (9.0, 1.0)),
    Leg(2, 50.0, 110.0, (17.5, 1.0)),
    Leg(3, 120.0, 200.0, (26.0, 1.0)),
)
"""Bots 2, 3 and 4 walk out one at a time to about 8.5 m hops (the link reach is ~10 m)."""


def corridor_channel(n_bots: int, seed: int) -> Channel:
    """The channel :class:`~swarm.sim.simworld.SimWorld` makes for ``n_bots`` and ``seed``."""
    _, channel_seq, _ = np.random.SeedSequence(seed).spawn(3)
    return Channel(n_bots, None, seed=channel_seq)


def synthetic_record(
    *,
    n_bots: int = 4,
    seed: int = 1,
    legs: Sequence[Leg] = EXPLORE_LEGS,
    period_s: float = 0.5,
    end_s: float = 210.0,
    scene_name: str = "corridor",
) -> MissionRecord:
    """A record of ``scene_name`` with ``n_bots`` following ``legs``; see the module docstring."""
    base = named_scene(scene_name)
    scene = base.with_robots(base.robots[:n_bots])
    names = tuple(r.name for r in scene.robots)
    times = np.arange(0.0, end_s, period_s)
    pos, head = _trace(scene.robots, legs, times)
    record = MissionRecord(
        scene=scene,
        channel=corridor_channel(n_bots, seed),
        radio_channel=RADIO_CHANNEL,
        names=names,
        addresses=tuple(range(1, n_bots + 1)),
        anchor=names[0],
        base_m=(scene.robots[0].x_m, scene.robots[0].y_m),
        trace_times_s=times,
        trace_positions_m=pos,
        trace_headings_rad=head,
        final_positions_m=pos[-1].copy(),
        final_headings_rad=head[-1].copy(),
        end_s=end_s,
    )
    record.states.extend(_states(names, legs))
    record.readings.extend(_readings(record))
    record.motor_commands.extend(_commands(record))
    record.battery.extend(
        BatteryReport(float(t), name, 4.0 - t / 10_000.0)
        for t in np.arange(0.0, end_s, BATTERY_PERIOD_S)
        for name in names
    )
    return record


def _trace(
    robots: Sequence[object], legs: Sequence[Leg], times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    starts = np.array([[r.x_m, r.y_m] for r in robots])  # type: ignore[attr-defined]
    pos = np.broadcast_to(starts, (times.size, *starts.shape)).copy()
    head = np.zeros((times.size, starts.shape[0]))
    for leg in legs:
        origin = pos[np.searchsorted(times, leg.start_s), leg.bot].copy()
        share = np.clip((times - leg.start_s) / (leg.end_s - leg.start_s), 0.0, 1.0)
        after = times >= leg.start_s
        delta = np.asarray(leg.to_m) - origin
        pos[after, leg.bot] = origin + share[after, None] * delta
        head[after, leg.bot] = np.arctan2(delta[1], delta[0])
    return pos, head


def _states(names: Sequence[str], legs: Sequence[Leg]) -> list[StateChange]:
    """WAITING, then per leg ASCENDING, DESCENDING (its last third), RELEASING, STANDING."""
    out: list[StateChange] = []
    for leg in legs:
        name = names[leg.bot]
        third = leg.start_s + 2.0 * (leg.end_s - leg.start_s) / 3.0
        steps = [
            (leg.start_s, "WAITING", "ASCENDING", "walk"),
            (third, "ASCENDING", "DESCENDING", "part_done"),
            (leg.end_s, "DESCENDING", "RELEASING", "part_done"),
            (leg.end_s + 1.0, "RELEASING", "STANDING", "sent"),
        ]
        out.extend(StateChange(t, name, "chain", a, b, why) for t, a, b, why in steps)
    out.sort(key=lambda s: s.time_s)
    return out


def _readings(record: MissionRecord) -> list[Reading]:
    power = link_series_dbm(
        record.channel, record.trace_positions_m, record.trace_headings_rad, record.radio_channel
    )
    out: list[Reading] = []
    for k, rx, tx in zip(*np.nonzero(power >= HEARD_DBM), strict=True):
        rssi = float(round(power[k, rx, tx]))
        out.append(
            Reading(float(record.trace_times_s[k]), record.names[rx], record.addresses[tx], rssi)
        )
    return out


def _commands(record: MissionRecord) -> list[MotorCommandSent]:
    moved = np.any(np.diff(record.trace_positions_m, axis=0) != 0.0, axis=2)
    return [
        MotorCommandSent(float(record.trace_times_s[k]), record.names[b], 0.5, 0.5)
        for k in range(moved.shape[0])
        for b in np.flatnonzero(moved[k])
    ]
