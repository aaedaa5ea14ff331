"""Our gradient descent (``ours``): spread away from the neighbours, keep the link.

The bot drives straight legs away from its neighbours, regressing their RSSI on where
dead reckoning puts it, and stops where its estimate of the link to its *reference* (the
last sentry of a chain) has fallen to ``link_dbm + margin_db``. The estimates are
:mod:`swarm.behaviour.descent_fit`'s local plane fits over every reading within a radius,
taken while driving (windows that count one sender each, readings in motion kept); the
parameters are :class:`~swarm.behaviour.descent_config.DescentConfig`'s.

Theory of operation (:data:`DESCENT_TRANSITIONS`)::

    IDLE --start--> SURVEYING                 a check at rest: is the reference heard, how well?
    SURVEYING --heard [at the stop level]--> FINISHED   spread (or weak_link) without moving
    SURVEYING --heard--> DRIVING              the first leg, straight ahead
    DRIVING --leg_ended--> ...                its motion and windows are in; then, first match:
        [motion faults spent]  FINISHED gave_up
        [link estimate < link_dbm]  BACKING   back the whole leg, then check
        [blind legs spent]  BACKING           the reference unheard: back the leg, then check
        [estimate <= link_dbm + margin_db]  CHECKING (spread)
        [stalled, or legs spent]  CHECKING (stalled)
        [gradient along the heading still down]  DRIVING (same heading)
        otherwise  TURNING down the gradient (a right angle if only one line is known)
    TURNING --moved--> DRIVING;  BACKING --moved--> CHECKING
    CHECKING --heard [median >= link_dbm + confirm_db]--> FINISHED (spread or stalled)
    CHECKING --heard [nudges left]--> BACKING (nudge_m back, then check again)
    CHECKING --heard--> FINISHED weak_link;  SURVEYING | CHECKING --deaf--> FINISHED lost_reference
    DRIVING | TURNING | BACKING --timeout--> HALTING (Halt) --halted--> DRIVING, or CHECKING
        after a back-up;  HALTING --timeout--> FINISHED gave_up

A *check* is one window of ``check_readings`` at rest from the reference; its level is
the median. A window with fewer than ``min_check_readings`` at rest, or none by its
timeout and ``answer_margin_s``, is asked for again up to ``max_failed_windows`` times.

Motion faults: a motion that ends other than DONE (stopped, preempted, lease expired,
failed) still moves the dead-reckoned pose by the share that ran, and a faulted leg's
readings still count; the next step is the one its table row says, as for a clean end.
A motion that overruns is halted (``halt_wait_s`` for its answer) and is a fault too.
After ``max_motion_faults`` faults the descent finishes ``gave_up``. A collision in the
simulated world does not end a motion early: the robot is held while dead reckoning
goes on. Such legs show no descent, so the gradient turns the bot away, and legs
without progress end the descent ``stalled`` after ``max_stalled_legs``.

Outcomes: ``spread`` (stopped at the margin and confirmed at rest), ``stalled`` (could
not get farther, confirmed), ``weak_link`` (the checks at rest stayed below
``link_dbm + confirm_db`` after ``max_nudges`` nudges back), ``lost_reference`` (the
reference was not heard at rest), ``gave_up`` (motion faults, or motors silent).

Guaranteed (tests/behaviour/test_descent*.py): it emits only Measure, Move, Halt,
Report and Finish; at most one motion unanswered, and after a Halt no Move until its
answer; while it runs it has a deadline, and a timer there moves it on; it finishes
within :attr:`OurDescent.input_budget` answers and due timers.
Not guaranteed: that the link really holds at the margin (the estimate is a local mean;
the check at rest is one place and one time), nor anything dead reckoning gets wrong.
"""

from __future__ import annotations

import enum
import math
import statistics
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.descent_config import DEFAULT_LINK_DBM, DescentConfig
from swarm.behaviour.descent_fit import (
    LocalFit,
    Trace,
    choose_turn,
    leg_positions,
    local_fit,
    mean_fit,
)
from swarm.behaviour.io import Finish, Halt, Input, Measure, Move, Report, ReportKind, Start
from swarm.behaviour.machine import MachineBehaviour
from swarm.behaviour.paper import PaperDescent
from swarm.errors import UsageError
from swarm.machines import Row
from swarm.motion.commands import Drive, Motion, MotionDone, MotionReport, MotionStatus, Turn
from swarm.motion.odometry import ORIGIN, PoseEstimate
from swarm.rssi.readings import Window, WindowResult

__all__ = [
    "DESCENT_TRANSITIONS",
    "DescentState",
    "DescentStep",
    "DescentTrigger",
    "OurDescent",
    "make_descent",
]


class DescentState(enum.Enum):
    IDLE = "idle"
    SURVEYING = "surveying"
    DRIVING = "driving"
    TURNING = "turning"
    BACKING = "backing"
    CHECKING = "checking"
    HALTING = "halting"
    FINISHED = "finished"


class DescentTrigger(enum.StrEnum):
    START = enum.auto()
    HEARD = enum.auto()
    """A check at rest is complete (``DescentStep.level_dbm``)."""
    DEAF = enum.auto()
    """A check's windows kept failing."""
    LEG_ENDED = enum.auto()
    """A leg's motion and windows are in; the estimates are updated."""
    MOVED = enum.auto()
    """A turn or a back-up ended (``DescentStep.fault`` if not DONE)."""
    HALTED = enum.auto()
    """The halted motion answered."""
    TIMEOUT = enum.auto()
    """The motion in flight overran, or the halt of it was not answered."""


@dataclass(frozen=True, slots=True)
class DescentStep:
    """What a trigger is pulled with."""

    now: float
    level_dbm: float | None = None
    fault: str = ""
    """Why the motion just answered was a fault ("" if it was not)."""


@dataclass(slots=True)
class _Leg:
    start: PoseEstimate
    windows: dict[Hashable, int]
    deadline_s: float
    results: dict[int, Window | None] = field(default_factory=dict)
    report: MotionReport | None = None
    fault: str = ""


@dataclass(slots=True)
class _Check:
    tag: Hashable
    deadline_s: float
    failures: int = 0


class OurDescent(MachineBehaviour[DescentState, DescentTrigger, DescentStep]):
    """Our descent away from ``neighbours``, keeping the link to ``reference``."""

    def __init__(
        self,
        reference: int,
        neighbours: Sequence[int] = (),
        *,
        config: DescentConfig | None = None,
        name: str = "ours_descent",
    ) -> None:
        super().__init__(DescentState, [row.config(self) for row in DESCENT_TRANSITIONS])
        spread_from = tuple(neighbours) or (reference,)
        if len(set(spread_from)) != len(spread_from):
            raise UsageError(f"a descent needs distinct neighbours, got {list(neighbours)}")
        self.name = name
        self.reference = reference
        self.neighbours = spread_from
        self.senders = tuple(dict.fromkeys((reference, *spread_from)))
        self.config = config if config is not None else DescentConfig()
        self.pose = ORIGIN
        self.traces = {s: Trace(self.config.max_readings_kept) for s in self.senders}
        self.legs = self.faults = self.blind = self.stalled = self.nudges = self.turns = 0
        self.link: LocalFit | None = None
        """The latest fit of the reference's readings around where the bot is."""
        self.lowest_dbm = math.inf
        """The lowest estimate yet of the neighbours' mean level (for progress)."""
        self.stop_reason = "spread"
        self.last_leg_m = 0.0
        self._turn_rad: float | None = None
        self._leg: _Leg | None = None
        self._check: _Check | None = None
        self._motion_tag: Hashable | None = None
        self._motion_deadline: float | None = None
        self._backing = False

    @property
    def input_budget(self) -> int:
        """The most answers and due timers it takes to finish, stale inputs not counted.

        A check takes at most ``max_failed_windows + 1`` windows; a leg at most one
        window per sender and two motions (a turn and the drive), each answered or
        overrun and halted (two inputs); the survey, the legs (``max_legs``, plus one per
        halted motion), and at most ``max_nudges + 2`` back-ups, each with its check.
        """
        c = self.config
        check = c.max_failed_windows + 1
        leg = len(self.senders) + 4
        return (
            check + (c.max_legs + c.max_motion_faults + 1) * leg + (c.max_nudges + 2) * (2 + check)
        )

    # Guards.

    def faults_spent(self, inp: DescentStep) -> bool:
        return bool(inp.fault) and self.faults > self.config.max_motion_faults

    def level_at_stop(self, inp: DescentStep) -> bool:
        assert inp.level_dbm is not None  # see _lacks
        return inp.level_dbm <= self.config.stop_dbm

    def holds(self, inp: DescentStep) -> bool:
        assert inp.level_dbm is not None
        return inp.level_dbm >= self.config.confirm_dbm

    def past_floor(self, inp: DescentStep) -> bool:
        return self.link is not None and self.link.level_dbm < self.config.link_dbm

    def at_stop(self, inp: DescentStep) -> bool:
        return self.link is not None and self.link.level_dbm <= self.config.stop_dbm

    def blind_spent(self, inp: DescentStep) -> bool:
        return self.blind >= self.config.max_blind_legs

    def stalled_or_spent(self, inp: DescentStep) -> bool:
        return self.stalled >= self.config.max_stalled_legs or self.legs >= self.config.max_legs

    def keep_heading(self, inp: DescentStep) -> bool:
        return self._turn_rad is None

    def nudges_left(self, inp: DescentStep) -> bool:
        return self.nudges < self.config.max_nudges

    def was_backing(self, inp: DescentStep) -> bool:
        return self._backing

    # Effects.

    def _survey(self, inp: DescentStep) -> None:
        self._ask_check(inp.now)

    def _drive_leg(self, inp: DescentStep) -> None:
        self.legs += 1
        c = self.config
        drive = Drive(c.speed_m_s, distance_m=c.leg_m)
        duration = drive.planned_s + c.settle_s
        start = self.pose
        tag = self._move(drive, inp.now)
        windows = {}
        for sender in self.senders:
            wtag = self._tag("leg")
            windows[wtag] = sender
            self._emit(Measure(wtag, sender, None, duration, duration, include_moving=True))
        self._leg = _Leg(start, windows, inp.now + duration + c.answer_margin_s)
        assert tag == self._motion_tag

    def _turn(self, inp: DescentStep) -> None:
        assert self._turn_rad is not None
        self.turns += 1
        self._move(Turn(self._turn_rad, self.config.turn_rate_rad_s), inp.now)

    def _back_up(self, inp: DescentStep) -> None:
        if self.blind_spent(inp) and not self.past_floor(inp):
            self.stop_reason = "stalled"
        self._back(max(self.last_leg_m, self.config.nudge_m), inp.now)

    def _nudge(self, inp: DescentStep) -> None:
        self.nudges += 1
        self._back(self.config.nudge_m, inp.now)

    def _stop(self, inp: DescentStep) -> None:
        self.stop_reason = "spread"
        self._ask_check(inp.now)

    def _stop_stalled(self, inp: DescentStep) -> None:
        self.stop_reason = "stalled"
        self._ask_check(inp.now)

    def _check_here(self, inp: DescentStep) -> None:
        self._ask_check(inp.now)

    def _halt(self, inp: DescentStep) -> None:
        self._leg = None  # its windows' answers are stale from now on
        self._emit(Halt())
        self._motion_deadline = inp.now + self.config.halt_wait_s

    def _finish_at_start(self, inp: DescentStep) -> None:
        outcome = "spread" if self.holds(inp) else "weak_link"
        self._finish(outcome, inp, reason="at the stop level where it started")

    def _finish_stop(self, inp: DescentStep) -> None:
        self._finish(self.stop_reason, inp)

    def _finish_weak(self, inp: DescentStep) -> None:
        self._finish("weak_link", inp, reason=f"below the confirm level after {self.nudges} nudges")

    def _lost_reference(self, inp: DescentStep) -> None:
        self._finish("lost_reference", inp, reason=f"reference {self.reference} not heard at rest")

    def _give_up_motion(self, inp: DescentStep) -> None:
        self._finish("gave_up", inp, reason=f"{self.faults} motion faults, the last: {inp.fault}")

    def _give_up_halt(self, inp: DescentStep) -> None:
        self._finish("gave_up", inp, reason="the motors did not answer a halt")

    # Plumbing.

    def _lacks(self, trigger: DescentTrigger, inp: DescentStep) -> str | None:
        if trigger is DescentTrigger.HEARD and inp.level_dbm is None:
            return "a level"
        return None

    def _finish(self, outcome: str, inp: DescentStep, **detail: float | int | str) -> None:
        if inp.level_dbm is not None:
            detail["check_dbm"] = inp.level_dbm
        p = self.pose
        c = self.config
        here = local_fit(
            self.traces[self.reference], (p.x_m, p.y_m), c.fit_radius_m, c.min_fit_readings
        )
        if here is not None:  # where it stopped, not where its last leg ended
            detail["link_estimate_dbm"] = round(here.level_dbm, 2)
        self._emit(
            Finish.of(
                outcome,
                legs=self.legs,
                x_m=round(p.x_m, 3),
                y_m=round(p.y_m, 3),
                travelled_m=round(p.travelled_m, 3),
                **detail,
            )
        )

    def _move(self, motion: Motion, now: float) -> Hashable:
        self._motion_tag = self._tag("move")
        self._motion_deadline = now + motion.planned_s + self.config.motion_margin_s
        self._backing = isinstance(motion, Drive) and motion.planned_m < 0
        self._emit(Move(self._motion_tag, motion))
        return self._motion_tag

    def _back(self, distance_m: float, now: float) -> None:
        self._move(Drive(self.config.speed_m_s, distance_m=-distance_m), now)

    def _ask_check(self, now: float, failures: int = 0) -> None:
        c = self.config
        tag = self._tag("check")
        self._check = _Check(tag, now + c.check_timeout_s + c.answer_margin_s, failures)
        self._emit(Measure(tag, self.reference, c.check_readings, timeout_s=c.check_timeout_s))

    # Routing.

    def _route(self, item: Input, now: float) -> None:
        if isinstance(item, Start):
            if self.state is DescentState.IDLE:
                self.fire(DescentTrigger.START, DescentStep(now))
        elif isinstance(item, WindowResult):
            self._window(item, now)
        elif isinstance(item, MotionDone) and self._awaits_motion(item.tag):
            self._motion_done(item.report, now)

    def _awaits_motion(self, tag: Hashable) -> bool:
        return self._motion_tag is not None and tag == self._motion_tag

    def _motion_done(self, report: MotionReport, now: float) -> None:
        self._motion_tag = self._motion_deadline = None
        self.pose = self.pose.integrate(report)
        fault = "" if report.status is MotionStatus.DONE else f"motion {report.status.value}"
        if self.state is DescentState.HALTING:
            fault = fault or "motion overran"
        if fault:
            self.faults += 1
        if self.state is DescentState.HALTING:
            self.fire(DescentTrigger.HALTED, DescentStep(now, fault=fault))
        elif self.state is DescentState.DRIVING and self._leg is not None:
            self._leg.report = report
            self._leg.fault = fault
            assert isinstance(report.motion, Drive)  # a leg is a drive
            self.last_leg_m = abs(report.fraction * report.motion.planned_m)
            self._maybe_end_leg(now)
        else:
            self.fire(DescentTrigger.MOVED, DescentStep(now, fault=fault))

    def _window(self, result: WindowResult, now: float) -> None:
        leg, check = self._leg, self._check
        if leg is not None and result.tag in leg.windows:
            sender = leg.windows.pop(result.tag)
            leg.results[sender] = result.window
            self._maybe_end_leg(now)
        elif check is not None and result.tag == check.tag:
            window = result.window.at_rest()
            if len(window.readings) >= self.config.min_check_readings:
                self._check = None
                self._add_at_rest(window)
                level = float(statistics.median(window.readings))
                self.fire(DescentTrigger.HEARD, DescentStep(now, level_dbm=level))
            else:
                self._check_failed(check, now)

    def _check_failed(self, check: _Check, now: float) -> None:
        if check.failures >= self.config.max_failed_windows:
            self._check = None
            self.fire(DescentTrigger.DEAF, DescentStep(now))
        else:
            self._ask_check(now, check.failures + 1)
            self._emit(Report.of(ReportKind.NOTE, failed_check=check.failures + 1))

    def _maybe_end_leg(self, now: float) -> None:
        leg = self._leg
        if leg is None or leg.report is None or leg.windows:
            return
        self._leg = None
        self._place(leg)
        self.fire(DescentTrigger.LEG_ENDED, DescentStep(now, fault=leg.fault))

    def _place(self, leg: _Leg) -> None:
        """Put the leg's readings on the map, update the estimates, decide the heading."""
        assert leg.report is not None
        c = self.config
        heard = 0
        for sender, window in leg.results.items():
            if window is None or not window.readings:
                continue
            xs, ys = leg_positions(window.times_s, leg.report, leg.start)
            self.traces[sender].add(xs, ys, window.readings)
            heard += len(window.readings) if sender == self.reference else 0
        self.blind = 0 if heard >= c.min_leg_readings else self.blind + 1
        here = (self.pose.x_m, self.pose.y_m)
        self.link = local_fit(self.traces[self.reference], here, c.fit_radius_m, c.min_fit_readings)
        fits = [
            local_fit(self.traces[s], here, c.gradient_radius_m, c.min_fit_readings)
            for s in self.neighbours
        ]
        spread = mean_fit(fits)
        if spread is not None and spread.level_dbm < self.lowest_dbm - c.progress_db:
            self.lowest_dbm, self.stalled = spread.level_dbm, 0
        else:
            self.stalled += 1
        self._turn_rad = choose_turn(
            spread, self.pose.heading_rad, c.keep_slope_db_m, self.turns % 2 == 0
        )
        self._emit(self._estimate(spread))

    def _estimate(self, spread: LocalFit | None) -> Report:
        detail: dict[str, float | int | str] = {"legs": self.legs, "stalled": self.stalled}
        if self.link is not None:
            detail["link_dbm"] = round(self.link.level_dbm, 2)
        if spread is not None:
            detail["neighbours_dbm"] = round(spread.level_dbm, 2)
            detail["slope_db_m"] = round(spread.along(self.pose.heading_rad), 2)
        return Report.of(
            ReportKind.ESTIMATE, x_m=round(self.pose.x_m, 3), y_m=round(self.pose.y_m, 3), **detail
        )

    def _add_at_rest(self, window: Window) -> None:
        n = len(window.readings)
        xs, ys = np.full(n, self.pose.x_m), np.full(n, self.pose.y_m)
        self.traces[self.reference].add(xs, ys, window.readings)

    def _expire(self, now: float) -> None:
        check, leg = self._check, self._leg
        if check is not None:
            if now >= check.deadline_s:
                self._check_failed(check, now)
        elif self._motion_deadline is not None and now >= self._motion_deadline:
            if self.state is DescentState.HALTING:
                self._motion_tag = self._motion_deadline = None
            self.fire(DescentTrigger.TIMEOUT, DescentStep(now))
        elif leg is not None and now >= leg.deadline_s:
            leg.results.update({sender: None for sender in leg.windows.values()})
            leg.windows.clear()
            self._maybe_end_leg(now)

    def _deadline(self) -> float | None:
        if self._check is not None:
            return self._check.deadline_s
        deadlines = [self._motion_deadline]
        if self._leg is not None and self._leg.windows:
            deadlines.append(self._leg.deadline_s)
        known = [d for d in deadlines if d is not None]
        return min(known) if known else None


_D, _T, _N = DescentState, DescentTrigger, OurDescent
MOVING = (_D.DRIVING, _D.TURNING, _D.BACKING)
DescentRow = Row[DescentState, DescentTrigger, OurDescent, DescentStep]

DESCENT_TRANSITIONS: tuple[DescentRow, ...] = (
    Row(_T.START, (_D.IDLE,), _D.SURVEYING, then=_N._survey),
    Row(_T.HEARD, (_D.SURVEYING,), _D.FINISHED, when=_N.level_at_stop, then=_N._finish_at_start),
    Row(_T.HEARD, (_D.SURVEYING,), _D.DRIVING, then=_N._drive_leg),
    Row(_T.DEAF, (_D.SURVEYING, _D.CHECKING), _D.FINISHED, then=_N._lost_reference),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.FINISHED, when=_N.faults_spent, then=_N._give_up_motion),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.BACKING, when=_N.past_floor, then=_N._back_up),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.BACKING, when=_N.blind_spent, then=_N._back_up),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.CHECKING, when=_N.at_stop, then=_N._stop),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.CHECKING, when=_N.stalled_or_spent, then=_N._stop_stalled),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.DRIVING, when=_N.keep_heading, then=_N._drive_leg),
    Row(_T.LEG_ENDED, (_D.DRIVING,), _D.TURNING, then=_N._turn),
    Row(_T.MOVED, MOVING[1:], _D.FINISHED, when=_N.faults_spent, then=_N._give_up_motion),
    Row(_T.MOVED, (_D.TURNING,), _D.DRIVING, then=_N._drive_leg),
    Row(_T.MOVED, (_D.BACKING,), _D.CHECKING, then=_N._check_here),
    Row(_T.HEARD, (_D.CHECKING,), _D.FINISHED, when=_N.holds, then=_N._finish_stop),
    Row(_T.HEARD, (_D.CHECKING,), _D.BACKING, when=_N.nudges_left, then=_N._nudge),
    Row(_T.HEARD, (_D.CHECKING,), _D.FINISHED, then=_N._finish_weak),
    Row(_T.TIMEOUT, MOVING, _D.HALTING, then=_N._halt),
    Row(_T.TIMEOUT, (_D.HALTING,), _D.FINISHED, then=_N._give_up_halt),
    Row(_T.HALTED, (_D.HALTING,), _D.FINISHED, when=_N.faults_spent, then=_N._give_up_motion),
    Row(_T.HALTED, (_D.HALTING,), _D.CHECKING, when=_N.was_backing, then=_N._check_here),
    Row(_T.HALTED, (_D.HALTING,), _D.DRIVING, then=_N._drive_leg),
)  # fmt: skip
"""Our descent. Rows of one trigger and source are tried in order: faults first, then
the floor, then the stop level, then the heading."""


def make_descent(
    algorithm: Algorithm,
    *,
    reference: int,
    neighbours: Sequence[int] = (),
    link_dbm: float = DEFAULT_LINK_DBM,
    config: DescentConfig | None = None,
) -> PaperDescent | OurDescent:
    """The descent ``algorithm`` runs: away from ``neighbours`` (default: the reference).

    ``paper``: :class:`~swarm.behaviour.paper.PaperDescent` on the neighbours' mean, to
    its own −50 dBm (``link_dbm`` and ``config`` do not apply to it). ``ours``:
    :class:`OurDescent`, stopping at ``link_dbm + margin_db`` of the reference's link
    (``config``'s other fields; its ``link_dbm`` is replaced by the argument).
    """
    spread_from = tuple(neighbours) or (reference,)
    if algorithm is Algorithm.PAPER:
        return PaperDescent(spread_from)
    base = config if config is not None else DescentConfig()
    return OurDescent(reference, spread_from, config=replace(base, link_dbm=link_dbm))
