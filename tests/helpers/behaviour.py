"""A synchronous toy world for behaviour machines: a whole run in milliseconds.

:class:`FakeWorld` plays every actor a behaviour talks to, in virtual time, on a plane:

- ``Measure``: a window drawn from a seeded RSSI model of the distance from the robot to
  the sender (:class:`PathLossField`: a log-distance path loss, an optional ripple along
  the distance for multipath, optionally the walker's antenna pattern, a null of
  ``antenna_null_db`` to its sides, plus Gaussian noise per reading, whole dBm), one
  reading every ``reading_period_s``; a reading is lost with probability
  ``reading_loss``, and a sender in ``silent`` sends nothing, so a window can time out
  with what did arrive, as the sampler's do. A window by duration that includes moving
  readings is drawn when it ends, each reading where the robot was at its time (motions
  are straight or turns) and tagged with the motion then running;
- ``Move``: the motion's ``MotionDone`` (DONE) after its planned time, the robot's pose
  moved as commanded; a newer ``Move`` preempts it and a ``Halt`` stops it (the answer
  then comes at once, with the fraction that ran, and the pose moved by that fraction);
  with ``arena_m`` the robot stays within ``|x|, |y| <= arena_m`` (held at the wall while
  the motion runs on and ends DONE, as in the simulated world);
- ``Send``: a ``CommandResult`` after ``command_s``, ``Completed``, or ``Failed`` when
  ``lose(send)`` says the test loses it;
- ``Beacons``, ``Report``, ``Finish``: recorded.

A due timer is served before any input, as the actor shell does. The world keeps the
truth (the pose) that bot code never sees; tests judge a run by it.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

from swarm.behaviour.io import (
    Action,
    Beacons,
    Behaviour,
    Finish,
    Halt,
    Input,
    Measure,
    Move,
    Report,
    Send,
    Start,
)
from swarm.motion.commands import Motion, MotionDone, MotionReport, MotionStatus, Turn
from swarm.protocol.events import CommandResult, Completed, Failed
from swarm.rssi.readings import Window, WindowResult, WindowStatus

__all__ = ["FakeWorld", "PathLossField", "Pose", "Script"]


@dataclass(frozen=True, slots=True)
class PathLossField:
    """RSSI at distance ``d``: ``ref_dbm - 10 * exponent * log10(d / 1 m)`` plus noise."""

    ref_dbm: float = -50.0
    exponent: float = 2.5
    noise_db: float = 2.0
    floor_dbm: int = -100
    ceiling_dbm: int = -20
    min_distance_m: float = 0.05
    ripple_db: float = 0.0
    ripple_period_m: float = 0.0615
    """A static ripple ``ripple_db * sin(2 pi d / period)``: half a 2.44 GHz wavelength."""
    antenna_null_db: float = 0.0
    """The walker's pattern: ``-antenna_null_db * sin^2`` of the sender's bearing off
    its heading."""

    def mean_dbm(self, distance_m: float, relative_bearing_rad: float = 0.0) -> float:
        d = max(distance_m, self.min_distance_m)
        pattern = self.antenna_null_db * math.sin(relative_bearing_rad) ** 2
        return self.ref_dbm - 10 * self.exponent * math.log10(d) - pattern

    def distance_m_at(self, level_dbm: float) -> float:
        """Where the mean falls to ``level_dbm``."""
        return float(10 ** ((self.ref_dbm - level_dbm) / (10 * self.exponent)))

    def reading(
        self, rng: np.random.Generator, distance_m: float, relative_bearing_rad: float = 0.0
    ) -> int:
        ripple = self.ripple_db * math.sin(2 * math.pi * distance_m / self.ripple_period_m)
        mean = self.mean_dbm(distance_m, relative_bearing_rad)
        value = mean + ripple + rng.normal(0.0, self.noise_db)
        return int(np.clip(round(value), self.floor_dbm, self.ceiling_dbm))


@dataclass(slots=True)
class Pose:
    x_m: float
    y_m: float
    heading_rad: float

    def moved(self, motion: Motion, fraction: float) -> Pose:
        if isinstance(motion, Turn):
            return Pose(self.x_m, self.y_m, self.heading_rad + motion.angle_rad * fraction)
        step = motion.planned_m * fraction
        return Pose(
            self.x_m + step * math.cos(self.heading_rad),
            self.y_m + step * math.sin(self.heading_rad),
            self.heading_rad,
        )


@dataclass(slots=True)
class _Motion:
    tag: Hashable
    motion: Motion
    motion_id: int
    started_s: float
    start: Pose | None = None
    ended_s: float | None = None
    fraction: float = 1.0


@dataclass(order=True, slots=True)
class _Event:
    time_s: float
    seq: int
    item: Input | None = field(compare=False)
    motion_id: int | None = field(compare=False, default=None)
    pending: _Pending | None = field(compare=False, default=None)


class FakeWorld:
    """See the module docstring."""

    def __init__(
        self,
        *,
        seed: int,
        senders: Mapping[int, tuple[float, float]],
        pose: Pose,
        field_: PathLossField | None = None,
        reading_period_s: float = 0.05,
        reading_loss: float = 0.0,
        silent: frozenset[int] = frozenset(),
        command_s: float = 0.05,
        lose: Callable[[Send], bool] | None = None,
        arena_m: float | None = None,
    ) -> None:
        self.rng = np.random.default_rng(seed)
        self.senders = dict(senders)
        self.pose = pose
        self.field = field_ or PathLossField()
        self.reading_period_s = reading_period_s
        self.reading_loss = reading_loss
        self.silent = silent
        self.command_s = command_s
        self.lose = lose or (lambda send: False)
        self.arena_m = arena_m
        self._track: list[_Motion] = []
        self.now = 0.0
        self.actions: list[tuple[float, Action]] = []
        self.poses: list[Pose] = [pose]
        self.inputs = 0
        self.timers = 0
        self._events: list[_Event] = []
        self._seq = 0
        self._motion: _Motion | None = None
        self._motion_ids = 0

    # Truth, for judging a run.

    def distance_m(self, sender: int) -> float:
        x, y = self.senders[sender]
        return math.hypot(self.pose.x_m - x, self.pose.y_m - y)

    def of_type(self, kind: type[Action]) -> list[Action]:
        return [a for _, a in self.actions if isinstance(a, kind)]

    @property
    def reports(self) -> list[Report]:
        return [a for _, a in self.actions if isinstance(a, Report)]

    # Running.

    def run(self, core: Behaviour, *, max_steps: int = 100_000, until_s: float = 1e9) -> Finish:
        """Run ``core`` from its Start until it finishes; its Finish."""
        self._perform(core.handle(Start(), now=self.now))
        for _ in range(max_steps):
            if core.finished:
                break
            if self.now > until_s:
                raise AssertionError(f"{core.name} still running at {self.now:.0f} s")
            self._step(core)
        else:
            raise AssertionError(f"{core.name} did not finish in {max_steps} steps")
        finish = self.of_type(Finish)
        assert len(finish) == 1, finish
        assert isinstance(finish[0], Finish)
        return finish[0]

    def _step(self, core: Behaviour) -> None:
        deadline = core.next_deadline()
        due = self._events[0].time_s if self._events else math.inf
        if deadline is not None and deadline <= due:
            self.now = max(self.now, deadline)
            self.timers += 1
            self._perform(core.handle_timer(now=self.now))
            later = core.next_deadline()
            assert core.finished or later is None or later > self.now, "a timer left it due"
            return
        if not self._events:
            raise AssertionError(f"{core.name} waits forever in {core.state.name}")
        event = heapq.heappop(self._events)
        self.now = max(self.now, event.time_s)
        if event.motion_id is not None:
            if self._motion is None or self._motion.motion_id != event.motion_id:
                return
            self._end_motion(MotionStatus.DONE, 1.0)
            return
        if event.pending is not None:
            event.item = WindowResult(
                event.pending.measure.tag, self._along_the_path(event.pending)
            )
        assert event.item is not None
        self.inputs += 1
        self._perform(core.handle(event.item, now=self.now))

    def _perform(self, actions: Sequence[Action]) -> None:
        for action in list(actions):
            self.actions.append((self.now, action))
            if isinstance(action, Measure):
                self._measure(action)
            elif isinstance(action, Move):
                self._move(action)
            elif isinstance(action, Halt):
                if self._motion is not None:
                    self._end_motion(MotionStatus.STOPPED, None)
            elif isinstance(action, Send):
                self._send(action)
            else:
                assert isinstance(action, Report | Finish | Beacons), action

    def _schedule(self, at_s: float, item: Input | None, motion_id: int | None = None) -> None:
        self._seq += 1
        heapq.heappush(self._events, _Event(at_s, self._seq, item, motion_id))

    def _measure(self, m: Measure) -> None:
        if m.count is None:
            assert m.duration_s is not None
            self._seq += 1
            at = self.now + m.duration_s
            heapq.heappush(self._events, _Event(at, self._seq, None, None, _Pending(m, self.now)))
            return
        readings: list[int] = []
        times: list[float] = []
        t = self.now
        while len(readings) < m.count:
            t += self.reading_period_s
            if t > self.now + m.timeout_s:
                break
            if m.sender in self.silent or self.rng.random() < self.reading_loss:
                continue
            readings.append(self.field.reading(self.rng, self.distance_m(m.sender)))
            times.append(t)
        complete = len(readings) == m.count
        status = WindowStatus.COMPLETE if complete else WindowStatus.TIMEOUT
        at = times[-1] if complete else self.now + m.timeout_s
        window = Window(m.sender, m.count, status, tuple(readings), tuple(times), self.now)
        self._schedule(at, WindowResult(m.tag, window))

    def _move(self, move: Move) -> None:
        if self._motion is not None:
            self._end_motion(MotionStatus.PREEMPTED, None)
        self._motion_ids += 1
        self._motion = _Motion(move.tag, move.motion, self._motion_ids, self.now, self.pose)
        self._track.append(self._motion)
        self._schedule(self.now + move.motion.planned_s, None, self._motion_ids)

    def _end_motion(self, status: MotionStatus, fraction: float | None) -> None:
        motion = self._motion
        assert motion is not None
        self._motion = None
        planned = motion.motion.planned_s
        ran = 1.0 if planned == 0 else min(1.0, (self.now - motion.started_s) / planned)
        fraction = ran if fraction is None else fraction
        motion.ended_s, motion.fraction = self.now, fraction
        self.pose = self._held(self.pose.moved(motion.motion, fraction))
        self.poses.append(self.pose)
        report = MotionReport(
            motion.motion_id, motion.motion, status, motion.started_s, self.now, self.now, fraction
        )
        self._schedule(self.now, MotionDone(motion.tag, report))

    def _held(self, pose: Pose) -> Pose:
        if self.arena_m is None:
            return pose
        a = self.arena_m
        x, y = min(max(pose.x_m, -a), a), min(max(pose.y_m, -a), a)
        return Pose(x, y, pose.heading_rad)

    def pose_at(self, t_s: float) -> Pose:
        """Where the robot was at ``t_s`` (the truth)."""
        pose = self.poses[0]
        for m in self._track:
            if m.started_s > t_s:
                break
            assert m.start is not None
            planned = m.motion.planned_s
            share = 1.0 if planned == 0 else min(1.0, (t_s - m.started_s) / planned)
            pose = self._held(m.start.moved(m.motion, min(share, m.fraction)))
            if m.ended_s is None or t_s <= m.ended_s:
                break
        return pose

    def _along_the_path(self, pending: _Pending) -> Window:
        m = pending.measure
        assert m.duration_s is not None
        readings: list[int] = []
        times: list[float] = []
        motions: list[int | None] = []
        x, y = self.senders[m.sender]
        t = pending.at_s + self.reading_period_s
        while t <= pending.at_s + m.duration_s:
            if m.sender not in self.silent and self.rng.random() >= self.reading_loss:
                p = self.pose_at(t)
                relative = math.atan2(y - p.y_m, x - p.x_m) - p.heading_rad
                d = math.hypot(p.x_m - x, p.y_m - y)
                readings.append(self.field.reading(self.rng, d, relative))
                times.append(t)
                motions.append(self._moving_at(t))
            t += self.reading_period_s
        status = WindowStatus.COMPLETE
        return Window(
            m.sender,
            None,
            status,
            tuple(readings),
            tuple(times),
            pending.at_s,
            tuple(motions),
            m.duration_s,
        )

    def _moving_at(self, t_s: float) -> int | None:
        """The id of the motion that had the wheels turning at ``t_s``, if any."""
        for m in self._track:
            end_s = m.ended_s if m.ended_s is not None else m.started_s + m.motion.planned_s
            if m.started_s <= t_s < end_s:
                return m.motion_id
        return None

    def _send(self, send: Send) -> None:
        seq = len(self.of_type(Send))
        outcome: Completed | Failed
        if self.lose(send):
            outcome = Failed(send.dst, send.kind, seq, "lost by the test")
        else:
            outcome = Completed(send.dst, send.kind, seq)
        self._schedule(self.now + self.command_s, CommandResult(send.tag, outcome))


@dataclass(frozen=True, slots=True)
class _Pending:
    """A window by duration, drawn when it ends."""

    measure: Measure
    at_s: float


B = TypeVar("B", bound=Behaviour)


class Script(Generic[B]):
    """A behaviour driven by hand, one answer at a time, in virtual time.

    Each method answers what the behaviour asked for (the pending windows, the motion,
    the command) and returns the actions the answer called for, Reports left out.
    """

    def __init__(self, core: B) -> None:
        self.core = core
        self.now = 0.0
        self.windows: dict[Hashable, Measure] = {}
        self.move: Move | None = None
        self.send: Send | None = None
        self.log: list[Action] = []

    def start(self) -> list[Action]:
        return self._take(self.core.handle(Start(), now=self.now))

    def window(
        self, readings: Mapping[int, list[int]] | list[int], *, after_s: float = 1.5
    ) -> list[Action]:
        """Answer every pending window, sender by sender (a list: the same for each)."""
        self.now += after_s
        out: list[Action] = []
        for tag, m in list(self.windows.items()):
            values = readings if isinstance(readings, list) else readings[m.sender]
            del self.windows[tag]
            out += self._take(self.core.handle(self.result(m, values), now=self.now))
        return out

    def result(self, m: Measure, values: list[int]) -> WindowResult:
        complete = len(values) == m.count
        status = WindowStatus.COMPLETE if complete else WindowStatus.TIMEOUT
        times = tuple(self.now - 0.01 * i for i in reversed(range(len(values))))
        return WindowResult(m.tag, Window(m.sender, m.count, status, tuple(values), times, 0.0))

    def motion(self, status: MotionStatus = MotionStatus.DONE) -> list[Action]:
        """Answer the motion in flight."""
        move = self.move
        assert move is not None, "no motion in flight"
        self.move = None
        self.now += move.motion.planned_s
        fraction = 1.0 if status is MotionStatus.DONE else 0.5
        report = MotionReport(1, move.motion, status, 0.0, self.now, self.now, fraction)
        return self._take(self.core.handle(MotionDone(move.tag, report), now=self.now))

    def command(self, ok: bool = True) -> list[Action]:
        send = self.send
        assert send is not None, "no command in flight"
        self.send = None
        self.now += 0.1
        outcome: Completed | Failed = (
            Completed(send.dst, send.kind, 1) if ok else Failed(send.dst, send.kind, 1, "lost")
        )
        return self._take(self.core.handle(CommandResult(send.tag, outcome), now=self.now))

    def timer(self) -> list[Action]:
        """Let time reach the deadline."""
        deadline = self.core.next_deadline()
        assert deadline is not None, "no deadline"
        self.now = max(self.now, deadline)
        return self._take(self.core.handle_timer(now=self.now))

    def _take(self, actions: Sequence[Action]) -> list[Action]:
        self.log += actions
        for a in actions:
            if isinstance(a, Measure):
                self.windows = {t: m for t, m in self.windows.items() if m.sender != a.sender} | {
                    a.tag: a
                }
            elif isinstance(a, Move):
                self.move = a
            elif isinstance(a, Send):
                self.send = a
        return [a for a in actions if not isinstance(a, Report)]
