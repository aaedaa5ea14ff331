"""The approach: ask a target to beacon, navigate to it, tell it, and let it stop.

The approach is the protocol around a navigator (the paper's ascent, or ours): it
composes the commands of the paper (§V.B: TRANSMIT_START, ARRIVAL, TRANSMIT_STOP) with a
navigator run as a :class:`~swarm.behaviour.compose.Part` named ``nav``. Theory of
operation (:data:`APPROACH_TRANSITIONS`)::

    IDLE --start--> REQUESTING            Send TRANSMIT_START (payload: the beacon period)
    REQUESTING --sent--> NAVIGATING       the target acknowledged: start the navigator
    NAVIGATING --forward--> NAVIGATING    an input or a timer for the navigator
    NAVIGATING --navigated [arrived]--> ANNOUNCING    Send ARRIVAL
    NAVIGATING --navigated--> RELEASING   the navigator gave up: Send TRANSMIT_STOP
    ANNOUNCING --sent--> RELEASING        Send TRANSMIT_STOP
    RELEASING --sent--> FINISHED          Finish: the navigator's outcome
    REQUESTING, ANNOUNCING, RELEASING --send_failed [attempts left]--> resend
    REQUESTING, ANNOUNCING, RELEASING --send_failed--> FINISHED  Finish("failed", command=...)

A command *fails* when its cycle ends ``Failed`` (the protocol's own retry budget ran
out: :class:`~swarm.protocol.events.CommandResult`) or when no result comes within
``command_timeout_s``; it is sent again, up to ``command_attempts`` sends in all, each
with a new tag (so the late result of an earlier send is stale and changes nothing).
While navigating, the approach's deadline is the navigator's.

Guaranteed: the navigator's answers reach it and only it (its tags are scoped, see
:mod:`swarm.behaviour.compose`); it is started only after the target acknowledged
TRANSMIT_START; while the approach runs it has a deadline (the navigator keeps its own);
it finishes after at most :attr:`Approach.input_budget` answers and timers. The outcome is
``arrived`` only if the navigator arrived and both ARRIVAL and TRANSMIT_STOP were
acknowledged; a navigator that gave up still releases the target, then the approach ends
with the navigator's outcome and detail.

Not guaranteed: that the target beacons. An acknowledged TRANSMIT_START means the target
received it; a silent target shows up as the navigator's windows timing out.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable
from dataclasses import dataclass

from swarm.behaviour.compose import Part
from swarm.behaviour.io import Behaviour, Finish, Input, Send, Start, beacon_request
from swarm.behaviour.machine import MachineBehaviour
from swarm.errors import UsageError
from swarm.machines import Row
from swarm.protocol.events import CommandResult, Completed
from swarm.protocol.message import Kind

__all__ = [
    "APPROACH_TRANSITIONS",
    "Approach",
    "ApproachState",
    "ApproachStep",
    "ApproachTrigger",
]


class ApproachState(enum.Enum):
    IDLE = "idle"
    REQUESTING = "requesting"
    NAVIGATING = "navigating"
    ANNOUNCING = "announcing"
    RELEASING = "releasing"
    FINISHED = "finished"


class ApproachTrigger(enum.StrEnum):
    START = enum.auto()
    SENT = enum.auto()
    """The command in flight was acknowledged."""
    SEND_FAILED = enum.auto()
    """The command in flight failed, or had no result in time (``ApproachStep.reason``)."""
    FORWARD = enum.auto()
    """An input for the navigator (``ApproachStep.item``; None: its timer)."""
    NAVIGATED = enum.auto()
    """The navigator finished."""


@dataclass(frozen=True, slots=True)
class ApproachStep:
    """What a trigger is pulled with."""

    now: float
    item: Input | None = None
    reason: str = ""


class Approach(MachineBehaviour[ApproachState, ApproachTrigger, ApproachStep]):
    """Approach ``target`` with ``navigator``; see the module docstring."""

    def __init__(
        self,
        target: int,
        navigator: Behaviour,
        *,
        beacon_period_s: float | None = None,
        command_attempts: int = 3,
        command_timeout_s: float = 30.0,
        name: str = "approach",
    ) -> None:
        super().__init__(ApproachState, [row.config(self) for row in APPROACH_TRANSITIONS])
        if not (isinstance(command_attempts, int) and command_attempts >= 1):
            raise UsageError(f"command_attempts must be an integer >= 1, got {command_attempts!r}")
        if not (math.isfinite(command_timeout_s) and command_timeout_s > 0):
            raise UsageError(f"command_timeout_s must be > 0, got {command_timeout_s!r}")
        self.name = name
        self.target = target
        self.nav = Part("nav", navigator)
        self.command_attempts = command_attempts
        self.command_timeout_s = command_timeout_s
        self._beacons = beacon_request(beacon_period_s)
        self._kind: Kind | None = None
        self._attempts = 0
        self._command_tag: Hashable | None = None
        self._command_deadline: float | None = None

    @property
    def input_budget(self) -> int:
        """The most answers and due timers it takes to finish, stale inputs not counted:
        three commands, each sent up to ``command_attempts`` times, and the navigator's
        own budget (when it states one; its Start is the approach's)."""
        nav = getattr(self.nav.core, "input_budget", None)
        if not isinstance(nav, int):
            raise UsageError(f"navigator {self.nav.core.name} states no input budget")
        return 3 * self.command_attempts + nav

    # Guards.

    def arrived(self, inp: ApproachStep) -> bool:
        assert self.nav.result is not None  # see _lacks
        return self.nav.result.outcome == "arrived"

    def attempts_left(self, inp: ApproachStep) -> bool:
        return self._attempts < self.command_attempts

    # Effects.

    def _request_beacons(self, inp: ApproachStep) -> None:
        self._send(Kind.TRANSMIT_START, inp.now)

    def _navigate(self, inp: ApproachStep) -> None:
        self._emit(*self.nav.start(now=inp.now))

    def _forward(self, inp: ApproachStep) -> None:
        if inp.item is None:
            self._emit(*self.nav.handle_timer(now=inp.now))
        else:
            self._emit(*self.nav.handle(inp.item, now=inp.now))

    def _announce(self, inp: ApproachStep) -> None:
        self._send(Kind.ARRIVAL, inp.now)

    def _release(self, inp: ApproachStep) -> None:
        self._send(Kind.TRANSMIT_STOP, inp.now)

    def _resend(self, inp: ApproachStep) -> None:
        assert self._kind is not None  # every sending state has a command in flight
        self._attempt(inp.now)

    def _finish(self, inp: ApproachStep) -> None:
        assert self.nav.result is not None  # RELEASING comes after the navigator finished
        detail = dict(self.nav.result.detail)
        detail["target"] = self.target
        self._clear()
        self._emit(Finish.of(self.nav.result.outcome, **detail))

    def _fail(self, inp: ApproachStep) -> None:
        assert self._kind is not None
        detail: dict[str, float | int | str] = {
            "command": self._kind.name,
            "attempts": self._attempts,
            "reason": inp.reason,
            "target": self.target,
        }
        if self.nav.result is not None:
            detail["navigator"] = self.nav.result.outcome
        self._clear()
        self._emit(Finish.of("failed", **detail))

    # Plumbing.

    def _lacks(self, trigger: ApproachTrigger, inp: ApproachStep) -> str | None:
        if trigger is ApproachTrigger.NAVIGATED and self.nav.result is None:
            return "the navigator's finish"
        if trigger is ApproachTrigger.FORWARD and inp.item is not None:
            return None if self.nav.wants(inp.item) else "an input the navigator waits for"
        return None

    def _send(self, kind: Kind, now: float) -> None:
        self._kind = kind
        self._attempts = 0
        self._attempt(now)

    def _attempt(self, now: float) -> None:
        assert self._kind is not None
        self._attempts += 1
        self._command_tag = self._tag("command")
        self._command_deadline = now + self.command_timeout_s
        payload = self._beacons if self._kind is Kind.TRANSMIT_START else b""
        self._emit(Send(self._command_tag, self.target, self._kind, payload))

    def _clear(self) -> None:
        self._kind = self._command_tag = self._command_deadline = None

    # Routing.

    def _route(self, item: Input, now: float) -> None:
        if isinstance(item, Start):
            if self.state is ApproachState.IDLE:
                self.fire(ApproachTrigger.START, ApproachStep(now))
        elif isinstance(item, CommandResult) and self._awaits(item.tag):
            self._command_tag = self._command_deadline = None
            self._result(item, now)
        elif self.state is ApproachState.NAVIGATING and self.nav.wants(item):
            self.fire(ApproachTrigger.FORWARD, ApproachStep(now, item))
        self._check_navigator(now)

    def _awaits(self, tag: Hashable) -> bool:
        return self._command_tag is not None and tag == self._command_tag

    def _result(self, result: CommandResult, now: float) -> None:
        if isinstance(result.outcome, Completed):
            self.fire(ApproachTrigger.SENT, ApproachStep(now))
        else:
            reason = f"{result.outcome.kind.name} failed: {result.outcome.reason}"
            self.fire(ApproachTrigger.SEND_FAILED, ApproachStep(now, reason=reason))

    def _expire(self, now: float) -> None:
        if self.state is ApproachState.NAVIGATING:
            self.fire(ApproachTrigger.FORWARD, ApproachStep(now))
        elif self._command_deadline is not None and now >= self._command_deadline:
            self._command_tag = self._command_deadline = None
            reason = f"no result in {self.command_timeout_s} s"
            self.fire(ApproachTrigger.SEND_FAILED, ApproachStep(now, reason=reason))
        self._check_navigator(now)

    def _check_navigator(self, now: float) -> None:
        if self.state is ApproachState.NAVIGATING and self.nav.finished:
            self.fire(ApproachTrigger.NAVIGATED, ApproachStep(now))

    def _deadline(self) -> float | None:
        if self.state is ApproachState.NAVIGATING:
            return self.nav.next_deadline()
        return self._command_deadline


_A, _T, _M = ApproachState, ApproachTrigger, Approach
SENDING = (_A.REQUESTING, _A.ANNOUNCING, _A.RELEASING)
ApproachRow = Row[ApproachState, ApproachTrigger, Approach, ApproachStep]

APPROACH_TRANSITIONS: tuple[ApproachRow, ...] = (
    Row(_T.START, (_A.IDLE,), _A.REQUESTING, then=_M._request_beacons),
    Row(_T.SENT, (_A.REQUESTING,), _A.NAVIGATING, then=_M._navigate),
    Row(_T.FORWARD, (_A.NAVIGATING,), None, then=_M._forward),
    Row(_T.NAVIGATED, (_A.NAVIGATING,), _A.ANNOUNCING, when=_M.arrived, then=_M._announce),
    Row(_T.NAVIGATED, (_A.NAVIGATING,), _A.RELEASING, then=_M._release),
    Row(_T.SENT, (_A.ANNOUNCING,), _A.RELEASING, then=_M._release),
    Row(_T.SENT, (_A.RELEASING,), _A.FINISHED, then=_M._finish),
    Row(_T.SEND_FAILED, SENDING, None, when=_M.attempts_left, then=_M._resend),
    Row(_T.SEND_FAILED, SENDING, _A.FINISHED, then=_M._fail),
)
"""The approach's table."""
