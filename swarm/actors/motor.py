"""The motor actor: the only owner of a bot's :class:`~swarm.motors.MotorPort`, with its
lease watchdog.

A motion is asked for with :class:`Move` and runs under a *lease*: the motor actor keeps
driving only while the lease is renewed (:class:`Renew`, by the asker, every fraction of
``lease_s``). It answers each move once, with a :class:`~swarm.motion.commands.MotionDone`
in the move's ``reply_to``. :class:`Halt` stops the robot at once; the motion in progress,
if any, ends STOPPED (its answer goes to its own move's ``reply_to``).

:class:`MotorCore` is the pure part (inputs with ``now``, actions out, one timer), and
:class:`MotorActor` its :class:`~swarm.actors.shell.CoreActor` shell, which alone touches
the port. The core's states and moves:

==========  ======================  =============================================  ==========
state       input                   actions                                        next
==========  ======================  =============================================  ==========
any         Move                    answer the motion in progress PREEMPTED (or    RUNNING
                                    the settling one as it ended); tell the
                                    sampler motion N started; set duties
RUNNING     refresh timer           set the duties again (battery compensation     RUNNING
                                    re-read), every ``refresh_s``
RUNNING     Renew(its tag)          extend the lease by ``lease_s`` from now       RUNNING
RUNNING     end of the motion       stop (DONE)                                    SETTLING
RUNNING     lease expired           stop (LEASE_EXPIRED)                           SETTLING
RUNNING     Halt                    stop (STOPPED)                                 SETTLING
RUNNING     PortFailed              stop (FAILED)                                  SETTLING
SETTLING    answer timer            answer the motion (its ``answer_after_s``)     SETTLING
SETTLING    settle timer            answer it (if not yet); tell the sampler at    IDLE
                                    rest
IDLE,       Halt                    stop (again: harmless)                         same
SETTLING
any         shutdown                stop; answer any motion STOPPED; at rest       IDLE
==========  ======================  =============================================  ==========

A motion's duties come from the bot's :class:`~swarm.motion.calibration.Calibration`
and the battery voltage the port last reported. Its run time is its length over the
speed the calibration says those duties give: a drive by distance or a turn that asks
for more than full duty takes longer (``speed_scale``); a drive by duration keeps its
duration and so goes less far than commanded. ``fraction`` in a report is the share of
the run time that passed before the motors were stopped.

Guaranteed:

- The robot is commanded to stop when a motion ends for any reason: done, halt, lease
  expired (the asker stopped renewing: it crashed, was cancelled or stopped), a
  ``LinkError`` of the port (the motion ends FAILED), and on every way out of the actor
  (a crash of the actor, a cancel, a shutdown: :meth:`MotorActor.on_stop`; a restart
  also stops it first). :meth:`MotorActor.stop_motors` is a shutdown hook for the bot's
  supervisor, for the case the actor never ran.
- While a motion runs, its command is sent again every ``refresh_s`` (``set_pwm`` is
  idempotent; a robot that missed an LCM datagram catches up).
- The sampler (``motion_sink``) hears ``Motion(stationary=False, motion=N)`` just before
  the motors of motion N start, and ``Motion(stationary=True)`` ``settle_s`` after they
  stopped, when the wheels have coasted to rest, so at-rest windows count only readings
  taken at rest (seed paper §III.B.1). A new move while settling skips the at-rest notice.
- Every move is answered exactly once (a closed or full ``reply_to`` loses the answer).

Not guaranteed: that the robot received a stop (LCM has no acknowledgement; a stop that
raises ``LinkError`` is logged, and the lease cannot help a robot that no longer hears
us: the Zumy itself has no watchdog, docs/hardware.md §2.2).
"""

from __future__ import annotations

import asyncio
import enum
import logging
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

from swarm.actors.base import Inlet, reply
from swarm.actors.sampler import Motion as MotionNotice
from swarm.actors.shell import CoreActor
from swarm.errors import LinkError, UsageError
from swarm.motion.calibration import Calibration, WheelDuties
from swarm.motion.commands import Drive, Motion, MotionDone, MotionReport, MotionStatus
from swarm.motors import MotorPort

__all__ = [
    "DEFAULT_LEASE_S",
    "DEFAULT_REFRESH_S",
    "DEFAULT_SETTLE_S",
    "Answer",
    "Halt",
    "MotorAction",
    "MotorActor",
    "MotorCore",
    "MotorInput",
    "MotorRequest",
    "MotorState",
    "Move",
    "NoteMotion",
    "PortFailed",
    "Renew",
    "SetDuties",
    "StopMotors",
    "run_time_s",
]

log = logging.getLogger(__name__)

DEFAULT_LEASE_S = 0.3
"""How long a motion runs without a renewal before the watchdog stops the robot."""

DEFAULT_REFRESH_S = 0.1
"""How often the command in force is sent again."""

DEFAULT_SETTLE_S = 0.4
"""How long after a stop the robot counts as at rest: five time constants of the
simulated motor lag (0.08 s, :mod:`swarm.sim.robot`) bring a wheel from 0.5 m/s below
the simulator's 5 mm/s rest threshold (the real Zumy's lag is an estimate)."""


# ------------------------------------------------------------------------------ requests


@dataclass(frozen=True, slots=True, eq=False)
class Move:
    """Start ``motion`` now, replacing any motion in progress (which ends PREEMPTED)."""

    motion: Motion
    lease_s: float = DEFAULT_LEASE_S
    tag: Hashable = None
    reply_to: Inlet[MotionDone] | None = None

    def __post_init__(self) -> None:
        if not 0 < self.lease_s <= 10.0:
            raise UsageError(f"a motion lease must be within 0..10 s, got {self.lease_s}")


@dataclass(frozen=True, slots=True)
class Renew:
    """Extend the lease of the motion asked for with ``tag`` by its ``lease_s`` from now."""

    tag: Hashable


@dataclass(frozen=True, slots=True)
class Halt:
    """Stop now; the motion in progress, if any, ends STOPPED."""


MotorRequest = Move | Renew | Halt


@dataclass(frozen=True, slots=True)
class PortFailed:
    """From the shell: setting the duties raised ``LinkError`` (``reason``)."""

    reason: str


MotorInput = MotorRequest | PortFailed


# ------------------------------------------------------------------------------- actions


@dataclass(frozen=True, slots=True)
class SetDuties:
    """Run the motors at these duties (``port.set_pwm``)."""

    left: float
    right: float


@dataclass(frozen=True, slots=True)
class StopMotors:
    """Command both motors to zero (``port.stop``)."""


@dataclass(frozen=True, slots=True)
class NoteMotion:
    """Tell the sampler (``motion_sink``)."""

    notice: MotionNotice


@dataclass(frozen=True, slots=True)
class Answer:
    """Answer a move (into its ``reply_to``)."""

    reply_to: Inlet[MotionDone] | None
    done: MotionDone


MotorAction = SetDuties | StopMotors | NoteMotion | Answer


class MotorState(enum.Enum):
    IDLE = "idle"
    """At rest; no motion."""
    RUNNING = "running"
    """A motion's duties are commanded."""
    SETTLING = "settling"
    """Stopped; the wheels are coasting to rest and the motion's answer waits."""


def run_time_s(motion: Motion, duties: WheelDuties) -> float:
    """How long the motors run for ``motion`` at ``duties``."""
    if isinstance(motion, Drive) and motion.duration_s is not None:
        return motion.duration_s
    return motion.planned_s / duties.speed_scale


@dataclass(slots=True)
class _Run:
    """The motion in progress, or the one settling."""

    motion_id: int
    move: Move
    started_s: float
    run_s: float
    lease_until_s: float
    next_refresh_s: float
    status: MotionStatus | None = None
    stopped_s: float = 0.0
    settle_until_s: float = 0.0
    answer_at_s: float = 0.0
    answered: bool = False
    fraction: float = 0.0
    refreshes: int = 0

    def progress(self, now: float) -> float:
        if self.run_s <= 0:
            return 1.0
        return min(max((now - self.started_s) / self.run_s, 0.0), 1.0)

    def answer(self, settled_s: float) -> Answer:
        assert self.status is not None
        assert not self.answered
        self.answered = True
        report = MotionReport(
            self.motion_id,
            self.move.motion,
            self.status,
            self.started_s,
            self.stopped_s,
            settled_s,
            self.fraction,
        )
        return Answer(self.move.reply_to, MotionDone(self.move.tag, report))


@dataclass
class MotorCore:
    """The motor actor's pure core; see the module docstring for its table."""

    calibration: Calibration
    refresh_s: float = DEFAULT_REFRESH_S
    settle_s: float = DEFAULT_SETTLE_S
    voltage_v: float | None = None
    """The battery voltage last reported (the shell notes it before each step)."""
    _run: _Run | None = field(default=None, init=False)
    _next_id: int = field(default=1, init=False)

    def __post_init__(self) -> None:
        if not 0 < self.refresh_s <= 1.0:
            raise UsageError(f"motor refresh_s must be within 0..1 s, got {self.refresh_s}")
        if not 0 <= self.settle_s <= 5.0:
            raise UsageError(f"motor settle_s must be within 0..5 s, got {self.settle_s}")

    @property
    def state(self) -> MotorState:
        if self._run is None:
            return MotorState.IDLE
        return MotorState.RUNNING if self._run.status is None else MotorState.SETTLING

    @property
    def motion_id(self) -> int | None:
        """The id of the motion running or settling."""
        return None if self._run is None else self._run.motion_id

    def note_voltage(self, voltage_v: float | None) -> None:
        self.voltage_v = voltage_v

    # ------------------------------------------------------------------ inputs

    def handle(self, item: MotorInput, *, now: float) -> list[MotorAction]:
        if isinstance(item, Move):
            return self._move(item, now)
        run = self._run
        if isinstance(item, Renew):
            if run is not None and run.status is None and run.move.tag == item.tag:
                run.lease_until_s = now + run.move.lease_s
            return []
        if run is None or run.status is not None:
            return [StopMotors()]
        status = MotionStatus.STOPPED if isinstance(item, Halt) else MotionStatus.FAILED
        return self._stop(run, status, now)

    def handle_timer(self, *, now: float) -> list[MotorAction]:
        run = self._run
        if run is None:
            return []
        if run.status is not None:
            actions: list[MotorAction] = []
            if not run.answered and now >= run.answer_at_s:
                actions.append(run.answer(now))
            if now < run.settle_until_s:
                return actions
            self._run = None
            return [*actions, NoteMotion(MotionNotice(stationary=True, time_s=now))]
        end_s = run.started_s + run.run_s
        if now >= end_s and end_s <= run.lease_until_s:
            return self._stop(run, MotionStatus.DONE, now)
        if now >= run.lease_until_s:
            return self._stop(run, MotionStatus.LEASE_EXPIRED, now)
        if now >= run.next_refresh_s:
            while run.next_refresh_s <= now:
                run.refreshes += 1
                run.next_refresh_s = run.started_s + (run.refreshes + 1) * self.refresh_s
            return [self._duties(run.move.motion)]
        return []

    def next_deadline(self) -> float | None:
        run = self._run
        if run is None:
            return None
        if run.status is not None:
            return run.settle_until_s if run.answered else run.answer_at_s
        return min(run.started_s + run.run_s, run.lease_until_s, run.next_refresh_s)

    def shutdown(self, *, now: float) -> list[MotorAction]:
        """The actor is going away: stop, and answer the motion in progress, if any."""
        actions: list[MotorAction] = [StopMotors()]
        run, self._run = self._run, None
        if run is None:
            return actions
        if run.status is None:
            run.status, run.stopped_s, run.fraction = MotionStatus.STOPPED, now, run.progress(now)
        if not run.answered:
            actions.append(run.answer(now))
        actions.append(NoteMotion(MotionNotice(stationary=True, time_s=now)))
        return actions

    # --------------------------------------------------------------- internals

    def _move(self, move: Move, now: float) -> list[MotorAction]:
        actions: list[MotorAction] = []
        previous = self._run
        if previous is not None:
            if previous.status is None:
                previous.status = MotionStatus.PREEMPTED
                previous.stopped_s, previous.fraction = now, previous.progress(now)
            if not previous.answered:
                actions.append(previous.answer(now))
        duties = self.calibration.motion_duties(move.motion, self.voltage_v)
        run_s = run_time_s(move.motion, duties)
        motion_id = self._next_id
        self._next_id += 1
        run = _Run(motion_id, move, now, run_s, now + move.lease_s, now + self.refresh_s)
        self._run = run
        if run_s <= 0 and previous is None:
            self._run = None
            run.status, run.stopped_s, run.fraction = MotionStatus.DONE, now, 1.0
            return [*actions, run.answer(now)]
        actions.append(NoteMotion(MotionNotice(stationary=False, time_s=now, motion=motion_id)))
        actions.append(SetDuties(duties.left, duties.right))
        return actions + self.handle_timer(now=now)

    def _stop(self, run: _Run, status: MotionStatus, now: float) -> list[MotorAction]:
        run.status, run.stopped_s = status, now
        run.fraction = 1.0 if status is MotionStatus.DONE else run.progress(now)
        run.settle_until_s = now + self.settle_s
        own = run.move.motion.answer_after_s
        run.answer_at_s = now + (self.settle_s if own is None else min(own, self.settle_s))
        return [StopMotors(), *self.handle_timer(now=now)]

    def _duties(self, motion: Motion) -> SetDuties:
        duties = self.calibration.motion_duties(motion, self.voltage_v)
        return SetDuties(duties.left, duties.right)


# --------------------------------------------------------------------------------- shell


class MotorActor(CoreActor[MotorRequest, MotorAction]):
    """The motor actor: a :class:`MotorCore` on a port. See the module docstring."""

    def __init__(
        self,
        port: MotorPort,
        calibration: Calibration,
        *,
        motion_sink: Callable[[MotionNotice], None] | None = None,
        name: str = "motor",
        refresh_s: float = DEFAULT_REFRESH_S,
        settle_s: float = DEFAULT_SETTLE_S,
    ) -> None:
        self.motor_core = MotorCore(calibration, refresh_s, settle_s)
        super().__init__(name, self.motor_core, maxsize=64)
        self._port = port
        self._sink = motion_sink

    @property
    def state(self) -> MotorState:
        return self.motor_core.state

    async def on_start(self) -> None:
        await self.stop_motors()

    async def on_stop(self) -> None:
        now = asyncio.get_running_loop().time()
        for action in self.motor_core.shutdown(now=now):
            await self.perform(action, now)

    async def stop_motors(self) -> None:
        """Command the motors to stop; never raises ``LinkError`` (it is logged). A
        shutdown hook for the bot's supervisor (idempotent)."""
        try:
            await self._port.stop()
        except LinkError as exc:
            log.error("%s: could not stop the motors: %s", self.name, exc)

    async def handle(self, item: MotorRequest) -> None:
        self.motor_core.note_voltage(self._port.battery_voltage())
        await super().handle(item)

    async def tick(self) -> None:
        self.motor_core.note_voltage(self._port.battery_voltage())
        await super().tick()

    async def perform(self, action: MotorAction, now: float) -> None:
        if isinstance(action, SetDuties):
            try:
                await self._port.set_pwm(action.left, action.right)
            except LinkError as exc:
                log.error("%s: motor port failed: %s", self.name, exc)
                for follow in self.motor_core.handle(PortFailed(str(exc)), now=now):
                    await self.perform(follow, now)
        elif isinstance(action, StopMotors):
            await self.stop_motors()
        elif isinstance(action, NoteMotion):
            if self._sink is not None:
                self._sink(action.notice)
        elif action.reply_to is not None:
            reply(action.reply_to, action.done)
