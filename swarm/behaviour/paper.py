"""The seed paper's gradient ascent and descent (§IV.A–B), as its authors' code runs them.

Sources: the paper §IV.A (ascent), §IV.B (descent), §VI.A (distrusting high-spread
readings) and the authors' ``python/Swarm algoritms/GAscent_beta.py``, ``GDscent.py``,
``GDscent_multiBot.py`` and ``python/LCMBot.py`` (docs/hardware.md §2.3, §4.4, §4.5).
Where the paper and the code disagree, this module follows the code, and says so.

Theory of operation (one table, :data:`PAPER_TRANSITIONS`, for both directions)::

    IDLE --start--> SURVEYING                        the first reading ("waiting for signal")
    every reading: above -38 dBm (ascent) / below -50 dBm (descent)  --> FINISHED
    SURVEYING --measured--> MEASURING_START          the drive time's reading := it
    MEASURING_START --measured--> DRIVING            start := it; forward for the drive time
    DRIVING --moved--> MEASURING_END
    MEASURING_END --measured [better]--> MEASURING_START   a new stop: stage 0, reading := it
    MEASURING_END --measured--> BACKING              back for the same time
    BACKING --moved [refining]--> TURNING_RIGHT --moved--> RETRACING --moved--> MEASURING_START
    BACKING --moved--> TURNING_LEFT --moved--> MEASURING_START (next heading; after the
                                               4th, the next stage: 0, 1, 0, ...)

One *routine* (the code's ``calibration()``) tries up to four headings from one place:
measure where it stands, drive forward, measure again. A better end reading makes the end
the new place (stage back to 0). Otherwise the robot drives back the same time and turns
90° left for the next heading, or, with the right-turn refinement (§IV.A.3; the ascent's
default), when this heading's end reading is also worse than the previous heading's,
turns right, drives forward on that previous, better heading, and starts a new routine
from there. After four headings with nothing better it enters the next navigation stage
at the same place.

The rules as implemented:

- **Reading**: the maximum of 30 readings at rest from the target (ascent); for the
  descent, the mean over all neighbours of each neighbour's maximum of 30
  (``GDscent_multiBot.measure_rssi``; the code divides integers in Python 2, so floors
  the mean: we keep the real mean). High-spread windows are distrusted: measured once
  more, and the one that spread less is used (:mod:`swarm.behaviour.measure`).
- **Drive time**: ``(|RSSI| - 40) * 0.05 + 0.2`` s, where RSSI is the reading of the last
  place the robot moved to for being better (it changes only then, as ``lastRSSI`` does in
  the code), **plus 0.3 s per navigation stage**, the stage counter cycling 0, 1, 0, 1
  (``counter_threshold = 1``). The paper's text says instead that stage ``n`` travels
  ``n * 10 cm`` "because 10cm is the wavelength of the Xbee signal" (§IV.A.2; the
  wavelength at 2.4 GHz is 12.3 cm, docs/hardware.md §4.4). We follow the code: it is what
  ran in the paper's trials, it keeps the RSSI-dependent distance of §IV.A.1 in every
  stage (the text's rule would drop it), and the code's stage step, 0.3 s at about
  0.14 m/s, is about 4 cm, not 10. The descent's constant is 0.4 s, not 0.2
  (``GDscent_multiBot.drive_time_function``). The code never clamps the time; ours is
  at least ``min_drive_s`` (0.1 s), since near a neighbour the descent's formula goes
  negative (the code's ``time.sleep`` would then raise, and the robot would not move).
- **Drive**: at the speed of the code's duties 0.22 / 0.20 (mean 0.21) on the nominal
  robot (:class:`~swarm.motion.calibration.Calibration` defaults): ``(0.21 - 0.02) *
  0.74``, about 0.14 m/s, as ``Drive(duration_s=..., speed_m_s=...)``; back-ups drive
  back the same time. Turns are 90° in 0.55 s (``LCMBot.turn90``: ±0.18 duty for 0.55 s,
  about 164°/s).
- **Measuring twice at a new place**: the code measures the start of every heading anew,
  also right after a better end reading was taken at the same place; so do we.
- **Right-turn refinement**: as in ``GAscent_beta.py``: from the second heading on, when
  the end reading is no better than the start and worse than the previous heading's end
  reading: back up, turn right, go forward (the same drive time), and start a new routine
  at heading 0 of the same stage. The descent's code has it commented out, so it is off
  by default for the descent.
- **End**: the ascent finishes ``arrived`` (after ``Report(ARRIVED)``) when a reading
  exceeds ``arrive_above_dbm`` (−38 dBm); the descent finishes ``spread`` when the mean
  falls below ``spread_below_dbm``. The paper gives −50 dBm (§IV.B), the code −50 with
  several neighbours and −60 with one (``GDscent.py``, docs/hardware.md §4.5): we follow
  the paper's −50 in both cases, as the issue asks. Every reading is tested, the first
  included (the code's ``check_end``).

What the code lacked (it waited forever for every reading and every command): here every
request is answered by its timeout, and the machine keeps deadlines of its own
(:class:`~swarm.behaviour.measure.WindowPolicy` for windows; a motion's planned time plus
``motion_margin_s``). A reading that fails is :class:`~swarm.behaviour.io.Finish`
``gave_up``; a motion that ends other than DONE (stopped, preempted, lease expired,
failed) or overruns (then the machine halts and waits ``halt_wait_s`` for its end) is a
*motion fault*: the routine resumes by measuring where the robot now is, on the same
heading, until ``max_motion_faults`` faults have happened, then ``gave_up``. After
``max_legs`` forward legs without an end, it gives up too.

Guaranteed (tests/behaviour/): it only ever emits Measure, Move, Halt, Report and Finish;
it has at most one motion unanswered, and after a Halt no Move until that motion's
answer; while it runs it has a deadline, and a timer at the deadline moves it on; it
finishes after at most :attr:`PaperNavigator.input_budget` answers and timers.
Not guaranteed: that it arrives. The paper's arrival test sits in the radio's
saturated band and is mostly a lucky fade (docs/hardware.md §7).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

from swarm.behaviour.io import Finish, Halt, Input, Move, Report, ReportKind, Start
from swarm.behaviour.machine import MachineBehaviour
from swarm.behaviour.measure import Measurement
from swarm.behaviour.paper_config import (
    ASCENT_CONFIG,
    DESCENT_CONFIG,
    PAPER_DUTY,
    PAPER_SPEED_M_S,
    PAPER_TURN_S,
    PaperConfig,
)
from swarm.errors import UsageError
from swarm.machines import Row
from swarm.motion.commands import Drive, Motion, MotionDone, MotionStatus, Turn
from swarm.rssi.readings import WindowResult

__all__ = [
    "ASCENT_CONFIG",
    "DESCENT_CONFIG",
    "PAPER_DUTY",
    "PAPER_SPEED_M_S",
    "PAPER_TRANSITIONS",
    "PAPER_TURN_S",
    "PaperAscent",
    "PaperConfig",
    "PaperDescent",
    "PaperNavigator",
    "PaperState",
    "PaperTrigger",
    "Step",
]


class PaperState(enum.Enum):
    IDLE = "idle"
    SURVEYING = "surveying"
    MEASURING_START = "measuring_start"
    DRIVING = "driving"
    MEASURING_END = "measuring_end"
    BACKING = "backing"
    TURNING_LEFT = "turning_left"
    TURNING_RIGHT = "turning_right"
    RETRACING = "retracing"
    HALTING = "halting"
    FINISHED = "finished"


class PaperTrigger(enum.StrEnum):
    START = enum.auto()
    MEASURED = enum.auto()
    """A reading is complete (``Step.reading_dbm``)."""
    MEASURE_FAILED = enum.auto()
    MOVED = enum.auto()
    """The motion in flight ended DONE."""
    MOTION_FAULT = enum.auto()
    """The motion in flight ended otherwise (``Step.reason``)."""
    TIMEOUT = enum.auto()
    """The motion in flight overran, or the halt of it was not answered."""


@dataclass(frozen=True, slots=True)
class Step:
    """What a trigger is pulled with."""

    now: float
    reading_dbm: float | None = None
    done: MotionDone | None = None
    reason: str = ""


class PaperNavigator(MachineBehaviour[PaperState, PaperTrigger, Step]):
    """The paper's routine toward a better reading; ``sign`` +1 ascends, −1 descends."""

    def __init__(
        self,
        senders: Sequence[int],
        *,
        sign: int,
        goal_dbm: float,
        outcome: str,
        config: PaperConfig,
        name: str,
    ) -> None:
        super().__init__(PaperState, [row.config(self) for row in PAPER_TRANSITIONS])
        if sign not in (1, -1) or not math.isfinite(goal_dbm):
            raise UsageError(f"a navigator needs sign ±1 and a finite goal, got {sign}, {goal_dbm}")
        if not senders or len(set(senders)) != len(senders):
            raise UsageError(f"a navigator needs distinct senders, got {list(senders)}")
        self.name = name
        self.senders = tuple(senders)
        self.sign = sign
        self.goal_dbm = goal_dbm
        self.outcome = outcome
        self.config = config
        self.stage = 0
        self.heading = 0
        self.legs = 0
        self.faults = 0
        self.reference_dbm: float | None = None
        """The reading the drive time is computed from (``lastRSSI`` in the code)."""
        self.start_dbm: float | None = None
        self.previous_end_dbm: float | None = None
        self.refine = False
        self._measurement: Measurement | None = None
        self._motion_tag: Hashable | None = None
        self._motion_deadline: float | None = None

    @property
    def input_budget(self) -> int:
        """The most answers and due timers it takes to finish, stale inputs not counted.

        A reading takes at most ``senders * windows_per_sender``; a leg at most two
        readings and four motions (drive, back up, turn, retrace), each answered or
        overrun, halted and answered (two inputs); then the survey, the start and the
        reading that finds the legs spent.
        """
        reading = len(self.senders) * self.config.window.windows_per_sender
        return 1 + 2 * reading + self.config.max_legs * (2 * reading + 8)

    # Guards.

    def reached(self, inp: Step) -> bool:
        assert inp.reading_dbm is not None  # see _lacks
        return self.sign * (inp.reading_dbm - self.goal_dbm) > 0

    def legs_left(self, inp: Step) -> bool:
        return self.legs < self.config.max_legs

    def better(self, inp: Step) -> bool:
        assert inp.reading_dbm is not None
        assert self.start_dbm is not None
        return self.sign * (inp.reading_dbm - self.start_dbm) > 0

    def refining(self, inp: Step) -> bool:
        return self.refine

    def last_heading(self, inp: Step) -> bool:
        return self.heading >= self.config.headings - 1

    def faults_left(self, inp: Step) -> bool:
        return self.faults < self.config.max_motion_faults

    # Effects.

    def _first_routine(self, inp: Step) -> None:
        self.reference_dbm = inp.reading_dbm
        self._new_routine(inp)

    def _drive_out(self, inp: Step) -> None:
        self.start_dbm = inp.reading_dbm
        self.legs += 1
        self._move(Drive(self.config.speed_m_s, duration_s=self._drive_s()), inp.now)

    def _next_stop(self, inp: Step) -> None:
        self.stage = 0
        self.reference_dbm = inp.reading_dbm
        self._new_routine(inp)

    def _back_up(self, inp: Step) -> None:
        end = inp.reading_dbm
        assert end is not None
        previous = self.previous_end_dbm
        worse = previous is not None and self.sign * (end - previous) < 0
        self.refine = self.config.right_turn_refinement and self.heading > 0 and worse
        self.previous_end_dbm = end
        self._move(Drive(-self.config.speed_m_s, duration_s=self._drive_s()), inp.now)

    def _turn_left(self, inp: Step) -> None:
        self._turn(1.0, inp.now)

    def _turn_right(self, inp: Step) -> None:
        self._turn(-1.0, inp.now)

    def _retrace(self, inp: Step) -> None:
        self._move(Drive(self.config.speed_m_s, duration_s=self._drive_s()), inp.now)

    def _next_heading(self, inp: Step) -> None:
        self.heading += 1
        self._measure(inp)

    def _new_stage(self, inp: Step) -> None:
        self.stage = (self.stage + 1) % self.config.stages
        self._new_routine(inp)

    def _new_routine(self, inp: Step) -> None:
        self.heading = 0
        self.previous_end_dbm = None
        self._measure(inp)

    def _after_fault(self, inp: Step) -> None:
        self.faults += 1
        self._measure(inp)

    def _halt(self, inp: Step) -> None:
        self._emit(Halt())
        self._motion_deadline = inp.now + self.config.halt_wait_s

    def _finish_reached(self, inp: Step) -> None:
        if self.sign > 0:
            self._emit(Report.of(ReportKind.ARRIVED, target=self.senders[0]))
        self._emit(Finish.of(self.outcome, **self._progress(inp)))

    def _give_up(self, inp: Step) -> None:
        self._emit(Finish.of("gave_up", reason=inp.reason, **self._progress(inp)))

    def _give_up_motion(self, inp: Step) -> None:
        reason = f"{self.faults + 1} motion faults, the last: {inp.reason}"
        self._emit(Finish.of("gave_up", reason=reason, **self._progress(inp)))

    def _out_of_legs(self, inp: Step) -> None:
        reason = f"not there after {self.legs} legs"
        self._emit(Finish.of("gave_up", reason=reason, **self._progress(inp)))

    # Plumbing.

    def _lacks(self, trigger: PaperTrigger, inp: Step) -> str | None:
        if trigger is PaperTrigger.MEASURED and inp.reading_dbm is None:
            return "a reading"
        return None

    def _progress(self, inp: Step) -> dict[str, float | int | str]:
        progress: dict[str, float | int | str] = {"legs": self.legs, "stage": self.stage}
        if inp.reading_dbm is not None:
            progress["rssi_dbm"] = inp.reading_dbm
        return progress

    def _drive_s(self) -> float:
        assert self.reference_dbm is not None  # set by the survey, before any drive
        return self.config.drive_s(self.reference_dbm, self.stage)

    def _measure(self, inp: Step) -> None:
        self._measurement = Measurement(
            self.senders, self.config.window, now=inp.now, tags=self._tag
        )
        self._emit(*self._measurement.requests())

    def _move(self, motion: Motion, now: float) -> None:
        self._motion_tag = self._tag("move")
        self._motion_deadline = now + motion.planned_s + self.config.motion_margin_s
        self._emit(Move(self._motion_tag, motion))

    def _turn(self, direction: float, now: float) -> None:
        angle = direction * self.config.turn_angle_rad
        self._move(Turn(angle, self.config.turn_rate_rad_s), now)

    # Routing.

    def _route(self, item: Input, now: float) -> None:
        if isinstance(item, Start):
            if self.state is PaperState.IDLE:
                self.fire(PaperTrigger.START, Step(now))
        elif isinstance(item, WindowResult):
            m = self._measurement
            if m is not None and m.owns(item.tag):
                self._emit(*m.take(item, now=now))
                self._settle(m, now)
        elif isinstance(item, MotionDone) and self._awaits_motion(item.tag):
            self._motion_tag = self._motion_deadline = None
            status = item.report.status
            done = status is MotionStatus.DONE
            trigger = PaperTrigger.MOVED if done else PaperTrigger.MOTION_FAULT
            self.fire(trigger, Step(now, done=item, reason=f"motion {status.value}"))

    def _awaits_motion(self, tag: Hashable) -> bool:
        return self._motion_tag is not None and tag == self._motion_tag

    def _expire(self, now: float) -> None:
        m = self._measurement
        if m is not None:
            self._emit(*m.expire(now=now))
            self._settle(m, now)
        elif self._motion_deadline is not None and now >= self._motion_deadline:
            halted = self.state is PaperState.HALTING
            reason = "the motors did not answer a halt" if halted else "motion overran"
            if halted:
                self._motion_tag = self._motion_deadline = None
            self.fire(PaperTrigger.TIMEOUT, Step(now, reason=reason))

    def _deadline(self) -> float | None:
        if self._measurement is not None:
            return self._measurement.deadline
        return self._motion_deadline

    def _settle(self, m: Measurement, now: float) -> None:
        value = m.value_dbm
        if value is not None:
            self._measurement = None
            detail = {f"from_{k}_dbm": v for k, v in m.maxima.items()}
            self._emit(
                Report.of(
                    ReportKind.ESTIMATE,
                    rssi_dbm=value,
                    stage=self.stage,
                    heading=self.heading,
                    **detail,
                )
            )
            self.fire(PaperTrigger.MEASURED, Step(now, reading_dbm=value))
        elif m.failure is not None:
            self._measurement = None
            self.fire(PaperTrigger.MEASURE_FAILED, Step(now, reason=m.failure))


class PaperAscent(PaperNavigator):
    """The paper's gradient ascent on ``target``'s RSSI (§IV.A, ``GAscent_beta.py``)."""

    def __init__(
        self,
        target: int,
        *,
        arrive_above_dbm: float = -38.0,
        config: PaperConfig = ASCENT_CONFIG,
        name: str = "paper_ascent",
    ) -> None:
        super().__init__(
            (target,),
            sign=1,
            goal_dbm=arrive_above_dbm,
            outcome="arrived",
            config=config,
            name=name,
        )
        self.target = target


class PaperDescent(PaperNavigator):
    """The paper's gradient descent on its ``neighbours``' mean RSSI (§IV.B)."""

    def __init__(
        self,
        neighbours: Sequence[int],
        *,
        spread_below_dbm: float = -50.0,
        config: PaperConfig = DESCENT_CONFIG,
        name: str = "paper_descent",
    ) -> None:
        super().__init__(
            neighbours,
            sign=-1,
            goal_dbm=spread_below_dbm,
            outcome="spread",
            config=config,
            name=name,
        )
        self.neighbours = tuple(neighbours)


_P, _T, _N = PaperState, PaperTrigger, PaperNavigator
MEASURING = (_P.SURVEYING, _P.MEASURING_START, _P.MEASURING_END)
MOVING = (_P.DRIVING, _P.BACKING, _P.TURNING_LEFT, _P.TURNING_RIGHT, _P.RETRACING)
IN_MOTION = (*MOVING, _P.HALTING)
PaperRow = Row[PaperState, PaperTrigger, PaperNavigator, Step]

PAPER_TRANSITIONS: tuple[PaperRow, ...] = (
    Row(_T.START, (_P.IDLE,), _P.SURVEYING, then=_N._measure),
    Row(_T.MEASURED, MEASURING, _P.FINISHED, when=_N.reached, then=_N._finish_reached),
    Row(_T.MEASURED, (_P.SURVEYING,), _P.MEASURING_START, then=_N._first_routine),
    Row(_T.MEASURED, (_P.MEASURING_START,), _P.FINISHED, unless=_N.legs_left, then=_N._out_of_legs),
    Row(_T.MEASURED, (_P.MEASURING_START,), _P.DRIVING, then=_N._drive_out),
    Row(_T.MOVED, (_P.DRIVING,), _P.MEASURING_END, then=_N._measure),
    Row(_T.MEASURED, (_P.MEASURING_END,), _P.MEASURING_START, when=_N.better, then=_N._next_stop),
    Row(_T.MEASURED, (_P.MEASURING_END,), _P.BACKING, then=_N._back_up),
    Row(_T.MOVED, (_P.BACKING,), _P.TURNING_RIGHT, when=_N.refining, then=_N._turn_right),
    Row(_T.MOVED, (_P.BACKING,), _P.TURNING_LEFT, then=_N._turn_left),
    Row(_T.MOVED, (_P.TURNING_RIGHT,), _P.RETRACING, then=_N._retrace),
    Row(_T.MOVED, (_P.RETRACING,), _P.MEASURING_START, then=_N._new_routine),
    Row(_T.MOVED, (_P.TURNING_LEFT,), _P.MEASURING_START, when=_N.last_heading, then=_N._new_stage),
    Row(_T.MOVED, (_P.TURNING_LEFT,), _P.MEASURING_START, then=_N._next_heading),
    Row(_T.MEASURE_FAILED, MEASURING, _P.FINISHED, then=_N._give_up),
    Row(_T.TIMEOUT, MOVING, _P.HALTING, then=_N._halt),
    Row(_T.TIMEOUT, (_P.HALTING,), _P.FINISHED, then=_N._give_up),
    Row(_T.MOTION_FAULT, IN_MOTION, _P.MEASURING_START, when=_N.faults_left, then=_N._after_fault),
    Row(_T.MOTION_FAULT, IN_MOTION, _P.FINISHED, then=_N._give_up_motion),
    Row(_T.MOVED, (_P.HALTING,), _P.MEASURING_START, when=_N.faults_left, then=_N._after_fault),
    Row(_T.MOVED, (_P.HALTING,), _P.FINISHED, then=_N._give_up_motion),
)  # fmt: skip
"""The paper's routine, both directions. Rows of one trigger and source are tried in
order: the end test comes first for every reading, as the code's ``check_end`` does."""
