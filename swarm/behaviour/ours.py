"""Our ascent: find the target by the walker's own antenna pattern, spin after spin.

The method (docs/behaviour.md, "Our ascent"): spin on the spot while the target beacons
fast (:data:`~swarm.behaviour.ours_config.OURS_BEACON_PERIOD_S`, asked for by the
approach); fit the spin's RSSI against the dead-reckoned heading
(:mod:`swarm.behaviour.spin_fit`), which gives the target's bearing modulo pi; fuse the
bearings from every place in a particle filter of the target's position in the walker's
body frame (:mod:`swarm.behaviour.bearing_filter`); move to parallax waypoints that close
in on the estimate, stop short of it, and report arrival only when the belief is
confident the target is within the arrival band (:mod:`swarm.behaviour.ours_plan`).

Theory of operation (:data:`OURS_TRANSITIONS`)::

    IDLE --start--> SPINNING                  Move(Turn(±spin_angle)) and a Measure of the spin
    SPINNING --spun [arrived]--> FINISHED     Report(ARRIVED), Finish("arrived")
    SPINNING --spun [blind]--> FINISHED       no usable fit in max_blind_spins spins: gave_up
    SPINNING --spun [!spins_left]--> FINISHED gave_up
    SPINNING --spun [turns_first]--> TURNING  turn toward the next point ...
    SPINNING --spun [has_leg]--> DRIVING      ... or drive straight to it (backwards if nearer)
    SPINNING --spun--> SPINNING               no belief yet: spin again
    TURNING --moved--> DRIVING
    DRIVING --moved--> SPINNING               (FINISHED gave_up when no spin is left)
    SPINNING | TURNING | DRIVING | HALTING --motion_fault--> SPINNING   (faults and spins left)
    SPINNING | TURNING | DRIVING --timeout--> HALTING       the motion overran: Halt
    HALTING --moved--> SPINNING               the halted motion ended after all
    HALTING --timeout--> FINISHED             the motors did not answer the halt: gave_up

A spin is *spun* when its motion ended DONE and its window came back (or was lost: its
end plus ``answer_margin_s`` passed; then there is no fit). Each reading's heading is the
spin's turn times :func:`~swarm.motion.odometry.motion_share` of its time (minus
``reading_latency_s``), from the motor actor's ``started_s`` and ``stopped_s`` and the
motors' lag ``motor_lag_s``. A fit with at least ``min_readings`` readings and an
amplitude of ``min_significance`` standard errors is a bearing at the mid-spin heading;
after every fit an ``ESTIMATE`` report gives the belief in the walker's odometry frame.

Every motion, however it ended, moves the dead-reckoned pose and the filter by the share
that ran (:mod:`swarm.motion.odometry`). A motion that ends other than DONE (STOPPED,
PREEMPTED, LEASE_EXPIRED, FAILED) is a *motion fault*: the walker spins again where it
now is, until ``max_motion_faults`` faults, then ``gave_up``. A motion with no answer by
its planned time plus ``motion_margin_s`` is halted; a halt unanswered in ``halt_wait_s``
is ``gave_up``.

Guaranteed (tests/behaviour/): it only emits Measure, Move, Halt, Report and Finish; at
most one motion is unanswered, and after a Halt no Move until that motion's answer;
while it runs it has a deadline, and a timer at the deadline moves it on; it finishes
after at most :attr:`OursAscent.input_budget` answers and timers; randomness only from
the generator given. Not guaranteed: that it arrives, nor that an arrival is true. It
depends on the walker's antenna pattern: with no null there is no bearing, and it gives
up blind (docs/behaviour.md).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np

from swarm.arrays import wrap_angle
from swarm.behaviour.bearing_filter import BearingFilter
from swarm.behaviour.io import Finish, Halt, Input, Measure, Move, Report, ReportKind, Start
from swarm.behaviour.machine import MachineBehaviour
from swarm.behaviour.ours_config import OURS_BEACON_PERIOD_S, OURS_CONFIG, OursConfig
from swarm.behaviour.ours_plan import Decision, Planner
from swarm.behaviour.spin_fit import AxisFit, fit_axis
from swarm.errors import UsageError
from swarm.machines import Row
from swarm.motion.commands import Drive, Motion, MotionDone, MotionReport, MotionStatus, Turn
from swarm.motion.odometry import ORIGIN, displacement, motion_share
from swarm.rssi.readings import Window, WindowResult

__all__ = [
    "OURS_BEACON_PERIOD_S",
    "OURS_CONFIG",
    "OURS_TRANSITIONS",
    "OursAscent",
    "OursConfig",
    "OursState",
    "OursStep",
    "OursTrigger",
    "ours_ascent",
]


class OursState(enum.Enum):
    IDLE = "idle"
    SPINNING = "spinning"
    TURNING = "turning"
    DRIVING = "driving"
    HALTING = "halting"
    FINISHED = "finished"


class OursTrigger(enum.StrEnum):
    START = enum.auto()
    SPUN = enum.auto()
    """The spin ended DONE and its window is in (or lost): ``OursStep.decision``."""
    MOVED = enum.auto()
    """The turn or drive in flight (or the halted motion) ended DONE."""
    MOTION_FAULT = enum.auto()
    """The motion in flight ended otherwise (``OursStep.reason``)."""
    TIMEOUT = enum.auto()
    """The motion in flight overran, or the halt of it was not answered."""


@dataclass(frozen=True, slots=True)
class OursStep:
    """What a trigger is pulled with."""

    now: float
    decision: Decision | None = None
    reason: str = ""


class OursAscent(MachineBehaviour[OursState, OursTrigger, OursStep]):
    """Our ascent to ``target``; see the module docstring."""

    def __init__(
        self,
        target: int,
        *,
        rng: np.random.Generator,
        config: OursConfig = OURS_CONFIG,
        name: str = "ours_ascent",
    ) -> None:
        super().__init__(OursState, [row.config(self) for row in OURS_TRANSITIONS])
        if not isinstance(rng, np.random.Generator):
            raise UsageError(f"our ascent needs a numpy Generator, got {rng!r}")
        self.name = name
        self.target = target
        self.config = config
        self.filter = BearingFilter(rng, config.filter)
        self.planner = Planner(config)
        self.pose = ORIGIN
        """Where the walker believes it is, in its odometry frame."""
        self.spins = 0
        self.fits = 0
        self.blind = 0
        """Spins in a row without a usable fit."""
        self.legs = 0
        self.faults = 0
        self._spin_sign = 1.0
        self._leg: tuple[float, float] = (0.0, 0.0)
        """The next leg: (turn_rad, signed distance_m)."""
        self._motion_tag: Hashable | None = None
        self._motion_deadline: float | None = None
        self._spun: MotionReport | None = None
        self._window_tag: Hashable | None = None
        self._window_deadline: float | None = None
        self._window: Window | None = None
        self._window_lost = False

    @property
    def input_budget(self) -> int:
        """The most answers and due timers it takes to finish, stale inputs not counted:
        the start, then per spin at most seven: the spin's motion (answered, or overrun,
        halted and answered: two), its window (answered or lost: one), a turn and a drive
        (two each)."""
        return 1 + 7 * self.config.max_spins

    # Guards.

    def arrived(self, inp: OursStep) -> bool:
        return inp.decision is not None and inp.decision.arrives

    def blinded(self, inp: OursStep) -> bool:
        return self.blind >= self.config.max_blind_spins

    def spins_left(self, inp: OursStep) -> bool:
        return self.spins < self.config.max_spins

    def faults_left(self, inp: OursStep) -> bool:
        return self.faults < self.config.max_motion_faults

    def has_leg(self, inp: OursStep) -> bool:
        return inp.decision is not None and not inp.decision.arrives

    def turns_first(self, inp: OursStep) -> bool:
        if not self.has_leg(inp):
            return False
        assert inp.decision is not None
        return abs(_leg(inp.decision)[0]) >= self.config.min_turn_rad

    # Effects.

    def _spin(self, inp: OursStep) -> None:
        c = self.config
        self.spins += 1
        angle = self._spin_sign * c.spin_angle_rad
        self._spin_sign = -self._spin_sign
        self._move(Turn(angle, c.spin_rate_rad_s, answer_after_s=c.spin_answer_s), inp.now)
        duration = c.spin_s + c.spin_tail_s
        self._window_tag = self._tag("spin")
        self._window_deadline = inp.now + duration + c.answer_margin_s
        self._window, self._window_lost, self._spun = None, False, None
        self._emit(
            Measure(
                self._window_tag,
                self.target,
                count=None,
                duration_s=duration,
                timeout_s=duration,
                include_moving=True,
            )
        )

    def _turn_first(self, inp: OursStep) -> None:
        assert inp.decision is not None
        self._leg = _leg(inp.decision)
        c = self.config
        self._move(Turn(self._leg[0], c.turn_rate_rad_s, answer_after_s=c.move_answer_s), inp.now)

    def _plan_and_drive(self, inp: OursStep) -> None:
        assert inp.decision is not None
        self._leg = (0.0, _leg(inp.decision)[1])
        self._drive(inp)

    def _drive(self, inp: OursStep) -> None:
        self.legs += 1
        c = self.config
        drive = Drive(c.speed_m_s, distance_m=self._leg[1], answer_after_s=c.move_answer_s)
        self._move(drive, inp.now)

    def _after_fault(self, inp: OursStep) -> None:
        self.faults += 1
        self._spin(inp)

    def _halt(self, inp: OursStep) -> None:
        self._emit(Halt())
        self._window_tag = self._window_deadline = None
        self._motion_deadline = inp.now + self.config.halt_wait_s

    def _arrive(self, inp: OursStep) -> None:
        assert inp.decision is not None
        self._emit(Report.of(ReportKind.ARRIVED, target=self.target))
        p_in = inp.decision.p_in_band
        detail = self._progress() | {"p_in_band": p_in if p_in is not None else -1.0}
        self._emit(Finish.of("arrived", **detail))

    def _give_up_blind(self, inp: OursStep) -> None:
        self._give_up(OursStep(inp.now, reason=f"no bearing in {self.blind} spins in a row"))

    def _out_of_spins(self, inp: OursStep) -> None:
        self._give_up(OursStep(inp.now, reason=f"not there after {self.spins} spins"))

    def _give_up_motion(self, inp: OursStep) -> None:
        reason = f"{self.faults + 1} motion faults, the last: {inp.reason}"
        self._give_up(OursStep(inp.now, reason=reason))

    def _give_up(self, inp: OursStep) -> None:
        self._emit(Finish.of("gave_up", reason=inp.reason, **self._progress()))

    # Plumbing.

    def _progress(self) -> dict[str, float | int | str]:
        return {"spins": self.spins, "fits": self.fits, "legs": self.legs}

    def _move(self, motion: Motion, now: float) -> None:
        self._motion_tag = self._tag("move")
        self._motion_deadline = now + motion.planned_s + self.config.motion_margin_s
        self._emit(Move(self._motion_tag, motion))

    # Routing.

    def _route(self, item: Input, now: float) -> None:
        if isinstance(item, Start):
            if self.state is OursState.IDLE:
                self.fire(OursTrigger.START, OursStep(now))
        elif isinstance(item, WindowResult) and self._awaits(self._window_tag, item.tag):
            self._window_tag = self._window_deadline = None
            self._window = item.window
            self._check_spun(now)
        elif isinstance(item, MotionDone) and self._awaits(self._motion_tag, item.tag):
            self._motion_tag = self._motion_deadline = None
            self._motion_done(item.report, now)

    @staticmethod
    def _awaits(awaited: Hashable | None, tag: Hashable) -> bool:
        return awaited is not None and tag == awaited

    def _motion_done(self, report: MotionReport, now: float) -> None:
        done = report.status is MotionStatus.DONE
        if done and self.state is OursState.SPINNING:
            self._spun = report
            self._check_spun(now)
            return
        self._integrate(report)
        if done:
            self.fire(OursTrigger.MOVED, OursStep(now))
        else:
            reason = f"motion {report.status.value}"
            self.fire(OursTrigger.MOTION_FAULT, OursStep(now, reason=reason))

    def _expire(self, now: float) -> None:
        if self._window_deadline is not None and now >= self._window_deadline:
            self._window_tag = self._window_deadline = None
            self._window_lost = True
            self._check_spun(now)
        if self._motion_deadline is not None and now >= self._motion_deadline:
            halted = self.state is OursState.HALTING
            reason = "the motors did not answer a halt" if halted else "motion overran"
            if halted:
                self._motion_tag = self._motion_deadline = None
            self.fire(OursTrigger.TIMEOUT, OursStep(now, reason=reason))

    def _deadline(self) -> float | None:
        pending = [d for d in (self._window_deadline, self._motion_deadline) if d is not None]
        return min(pending, default=None)

    def _check_spun(self, now: float) -> None:
        if self.state is not OursState.SPINNING or self._spun is None:
            return
        if self._window is None and not self._window_lost:
            return
        report, window = self._spun, self._window
        self._spun = self._window = None
        self._assimilate(report, window)
        decision = self.planner.decide(self.filter) if self.filter.ready else None
        self.fire(OursTrigger.SPUN, OursStep(now, decision=decision))

    # Dead reckoning and the filter.

    def _integrate(self, report: MotionReport) -> None:
        fraction = min(max(report.fraction, 0.0), 1.0)
        forward, left, turn = displacement(report.motion, fraction)
        jitter = self.config.command_jitter_s
        if isinstance(report.motion, Turn):
            self.filter.move(0.0, 0.0, turn, extra_turn_sd_rad=report.motion.rate_rad_s * jitter)
        else:
            speed = abs(report.motion.velocity_m_s)
            self.filter.move(forward, left, turn, extra_along_sd_m=speed * jitter)
        self.pose = self.pose.integrate(report, None)

    def _assimilate(self, report: MotionReport, window: Window | None) -> None:
        """The spin's bearing (if its fit is usable) at the mid-spin heading."""
        c = self.config
        _, _, turn = displacement(report.motion, 1.0)
        fit = self._fit(report, window, turn)
        mid = turn / 2.0
        self.filter.move(0.0, 0.0, mid)
        if fit is not None:
            sigma = math.hypot(max(fit.axis_sd_rad, c.sigma_floor_rad), c.spin_extra_sd_rad)
            self.filter.bearing(wrap_angle(fit.axis_rad - mid), sigma)
        assert isinstance(report.motion, Turn)
        jitter_sd = report.motion.rate_rad_s * c.command_jitter_s
        self.filter.move(0.0, 0.0, turn - mid, extra_turn_sd_rad=jitter_sd)
        self.pose = self.pose.integrate(report, None)
        if fit is None:
            self.blind += 1
            return
        self.blind = 0
        self.fits += 1
        self._emit(self._estimate(fit))

    def _fit(self, report: MotionReport, window: Window | None, turn: float) -> AxisFit | None:
        """The axis in the frame of the spin's start; None when unusable."""
        c = self.config
        if window is None or not window.readings:
            return None
        times = np.asarray(window.times_s) - c.reading_latency_s
        share = motion_share(times, report.started_s, report.stopped_s, c.motor_lag_s)
        fit = fit_axis(times, window.readings, turn * share, min_readings=c.min_readings)
        if fit is None or fit.significance <= c.min_significance:
            return None
        return fit

    def _estimate(self, fit: AxisFit) -> Report:
        b = self.filter.belief()
        h = self.pose.heading_rad
        x = self.pose.x_m + b.x_m * math.cos(h) - b.y_m * math.sin(h)
        y = self.pose.y_m + b.x_m * math.sin(h) + b.y_m * math.cos(h)
        return Report.of(
            ReportKind.ESTIMATE,
            machine=self.name,
            target_x_m=x,
            target_y_m=y,
            walker_x_m=self.pose.x_m,
            walker_y_m=self.pose.y_m,
            walker_heading_rad=h,
            range_m=b.range_m,
            error90_m=b.error90_m,
            minority=b.minority,
            amplitude_db=fit.amplitude_db,
            readings=fit.readings,
            spins=self.spins,
        )


def _leg(decision: Decision) -> tuple[float, float]:
    """(turn_rad, signed distance_m) to the decision's point: backwards when that turns less."""
    angle = math.atan2(decision.y_m, decision.x_m)
    distance = math.hypot(decision.x_m, decision.y_m)
    if abs(angle) > math.pi / 2:
        return wrap_angle(angle + math.pi), -distance
    return angle, distance


def ours_ascent(
    target: int,
    seed: int | np.random.Generator,
    *,
    config: OursConfig = OURS_CONFIG,
    name: str = "ours_ascent",
) -> OursAscent:
    """Our ascent to ``target``, its filter's randomness from ``seed`` (an int seeds a
    fresh ``numpy.random.default_rng``; a Generator is used as it is).
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    return OursAscent(target, rng=rng, config=config, name=name)


_O, _T, _M = OursState, OursTrigger, OursAscent
MOVING = (_O.SPINNING, _O.TURNING, _O.DRIVING)
IN_MOTION = (*MOVING, _O.HALTING)
OursRow = Row[OursState, OursTrigger, OursAscent, OursStep]

OURS_TRANSITIONS: tuple[OursRow, ...] = (
    Row(_T.START, (_O.IDLE,), _O.SPINNING, then=_M._spin),
    Row(_T.SPUN, (_O.SPINNING,), _O.FINISHED, when=_M.arrived, then=_M._arrive),
    Row(_T.SPUN, (_O.SPINNING,), _O.FINISHED, when=_M.blinded, then=_M._give_up_blind),
    Row(_T.SPUN, (_O.SPINNING,), _O.FINISHED, unless=_M.spins_left, then=_M._out_of_spins),
    Row(_T.SPUN, (_O.SPINNING,), _O.TURNING, when=_M.turns_first, then=_M._turn_first),
    Row(_T.SPUN, (_O.SPINNING,), _O.DRIVING, when=_M.has_leg, then=_M._plan_and_drive),
    Row(_T.SPUN, (_O.SPINNING,), _O.SPINNING, then=_M._spin),
    Row(_T.MOVED, (_O.TURNING,), _O.DRIVING, then=_M._drive),
    Row(_T.MOVED, (_O.DRIVING, _O.HALTING), _O.FINISHED, unless=_M.spins_left,
        then=_M._out_of_spins),
    Row(_T.MOVED, (_O.DRIVING,), _O.SPINNING, then=_M._spin),
    Row(_T.MOVED, (_O.HALTING,), _O.FINISHED, unless=_M.faults_left, then=_M._give_up_motion),
    Row(_T.MOVED, (_O.HALTING,), _O.SPINNING, then=_M._after_fault),
    Row(_T.MOTION_FAULT, IN_MOTION, _O.FINISHED, unless=_M.faults_left, then=_M._give_up_motion),
    Row(_T.MOTION_FAULT, IN_MOTION, _O.FINISHED, unless=_M.spins_left, then=_M._out_of_spins),
    Row(_T.MOTION_FAULT, IN_MOTION, _O.SPINNING, then=_M._after_fault),
    Row(_T.TIMEOUT, MOVING, _O.HALTING, then=_M._halt),
    Row(_T.TIMEOUT, (_O.HALTING,), _O.FINISHED, then=_M._give_up),
)  # fmt: skip
"""Our ascent's table. Rows of one trigger and source are tried in order."""
