"""The chain: one bot's part in a mission, as a hierarchical machine of sentry and walker.

Every bot of a swarm runs a :class:`Chain` of the same :class:`~swarm.behaviour.missions.ChainPlan`.
It is the seed paper's Fig. 5 made explicit: two refined states, ``SENTRY`` and
``WALKER``, plus ``WAITING`` for a bot that has not entered yet
(:data:`CHAIN_TRANSITIONS`, diagram ``chain``)::

    WAITING --walk--> WALKER.ASCENDING            an ASCEND_START for this bot
    SENTRY.STANDING --start [the plan starts here]--> SENTRY.RELAYING (send the first order)
                    --start [the plan walks first]--> WALKER.ASCENDING
    SENTRY.STANDING | BEACONING --walk--> WALKER.ASCENDING
                                --descend--> WALKER.REQUESTING    a DESCEND_START for this bot
                                --relay--> SENTRY.RELAYING        an order for a bot farther on
                                --beacons--> BEACONING | STANDING  TRANSMIT_START / _STOP seen
    WALKER.ASCENDING --part_done [targets left]--> ASCENDING      the next sentry of the chain
                     --part_done [the plan descends]--> REQUESTING
                     --part_done [an order to send]--> SENTRY.RELAYING
                     --part_done--> SENTRY.STANDING               the mission is complete
    WALKER.REQUESTING --sent | send_failed--> REQUESTING (next neighbour) | ORIENTING | DESCENDING
    WALKER.ORIENTING --moved--> DESCENDING                         its own turn ended
    WALKER.DESCENDING --part_done [stalled, attempts left]--> ORIENTING (a right angle)
                      --part_done--> WALKER.RELEASING             TRANSMIT_STOP to each
    WALKER.RELEASING --sent | send_failed--> RELEASING | SENTRY.RELAYING | SENTRY.STANDING
    SENTRY.RELAYING --sent | send_failed [given up]--> RELAYING (queued orders) |
                    the history: BEACONING if it was beaconing, else STANDING

- **Walking** is composition, not copy: each sentry of the chain is approached by an
  :class:`~swarm.behaviour.approach.Approach` run as a :class:`~swarm.behaviour.compose.Part`
  (``ascent1``, ``ascent2``, ...: TRANSMIT_START to the sentry, the algorithm's navigator,
  ARRIVAL, TRANSMIT_STOP), and the descent is
  :func:`~swarm.behaviour.descent.make_descent` run as the part ``descent``, after the
  walker has asked its neighbours to beacon (TRANSMIT_START, the radio's default period),
  and followed by TRANSMIT_STOP to each.
- **Onward** (explore, ``ours``). The walker keeps its own dead reckoning of every motion
  it made (:class:`~swarm.motion.odometry.PoseEstimate`, from the motion reports that pass
  through it) and notes where it was when it arrived at each sentry. Before descending it
  turns to face the way the chain has been going, from the last two sentries it met (at
  least ``MIN_BASELINE_M`` apart), so the descent's first legs go onward rather than back
  or into a wall, and the descent keeps that heading (``ONWARD_KEEP_SLOPE_DB_M``) until
  its legs stop making progress. A descent that ends ``stalled`` (held by a wall or a
  corner: no robot senses walls), or less than ``MIN_PROGRESS_M`` onward of the last
  sentry, is run again, facing onward when that is known, else after a right-angle turn
  (alternately left and right), up to the plan's ``descent_attempts``.
- **Sentries** never move: no state of ``SENTRY`` or ``WAITING`` emits a ``Move``. They beacon
  only when asked (the bot's beacon controller answers TRANSMIT_START/STOP; the machine only
  notes it, for its history) and forward orders (:mod:`swarm.behaviour.chain_orders`).
- **Faults** have a stated next action each:

  ===========================================  ==========================================
  failure                                      next action
  ===========================================  ==========================================
  an approach ends other than ``arrived``      go on to the next sentry, or descend / stay
  a neighbour does not acknowledge TRANSMIT_START  descend without its beacons
  a TRANSMIT_STOP fails                        go on (the sentry's beacons stay on)
  a relay hop fails                            skip it: send to the hop after it
  the order's last hop fails                   report ``relay_failed``; back to the history
  an order for this bot comes while it relays  hold it; obey it when the relay is over
  a malformed or unexpected order              report it; change nothing
  the walker's own turn overruns               halt, and descend from where it faces
  a descent stalls, or ends behind the chain   face onward (or turn aside) and descend again
  ===========================================  ==========================================

  A command *fails* when its cycle ends ``Failed`` (the protocol's retry budget) or when no
  result comes within ``command_timeout_s``; it is sent up to ``command_attempts`` times.

Reports (``Report(NOTE)``, for the run's summary and log): ``event=ascent`` with the target
and the approach's outcome; ``event=descent`` with its outcome; ``event=relay_failed``;
``event=ignored`` with the reason; ``event=mission_complete`` from the plan's last bot.

Guaranteed (tests/behaviour/test_chain*.py): every command has a deadline, so none is left
unanswered past ``command_attempts × command_timeout_s`` per hop; a sentry emits no
``Move``; orders that arrive while relaying are queued, not lost; a duplicate order (a
resent command whose first copy arrived) changes nothing. The machine is pure: it reads
only its inputs, never another bot's state or the ground truth. Not guaranteed: that a
relayed order gets through when every hop on its route fails; the mission then stalls,
reported, and ``sim``'s ``--until`` ends it.
"""

from __future__ import annotations

import collections
import enum
import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, replace

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.approach import Approach
from swarm.behaviour.chain_orders import Order, decode_order
from swarm.behaviour.compose import Part
from swarm.behaviour.descent import make_descent
from swarm.behaviour.io import (
    Behaviour,
    Halt,
    Input,
    Move,
    Report,
    ReportKind,
    Send,
    Start,
    beacon_request,
)
from swarm.behaviour.machine import MachineBehaviour
from swarm.behaviour.missions import ChainPlan, Dispatch
from swarm.behaviour.navigators import ascent_navigator, beacon_period_s
from swarm.errors import RemoteProtocolError
from swarm.machines import Nested, Row
from swarm.motion.commands import MotionDone, Turn
from swarm.motion.odometry import ORIGIN
from swarm.protocol.events import CommandResult, Completed, Delivered
from swarm.protocol.message import Kind

__all__ = [
    "CHAIN_STATES",
    "CHAIN_TRANSITIONS",
    "Chain",
    "ChainRole",
    "ChainStep",
    "ChainTrigger",
    "SentryState",
    "WalkerState",
    "plan_ascent",
    "plan_descent",
]


class ChainRole(enum.Enum):
    WAITING = "waiting"
    SENTRY = "sentry"
    WALKER = "walker"


class SentryState(enum.Enum):
    STANDING = "standing"
    BEACONING = "beaconing"
    RELAYING = "relaying"


class WalkerState(enum.Enum):
    ASCENDING = "ascending"
    REQUESTING = "requesting"
    ORIENTING = "orienting"
    DESCENDING = "descending"
    RELEASING = "releasing"


RETRIED_DESCENTS = frozenset({"stalled"})
"""Descent outcomes that are tried again, turned a right angle: stuck (at a wall, in a
corner) while the link still held."""
TURN_MARGIN_S = 5.0
"""How long past its planned time the chain's own turn may take before it is halted."""
MIN_BASELINE_M = 1.0
"""The onward heading needs the last two sentries met at least this far apart."""
ONWARD_KEEP_SLOPE_DB_M = 1000.0
"""Facing onward, our descent keeps its heading whatever the gradient says (it turns only
when its legs stop making progress): in a corridor every turn is a wall."""
MIN_PROGRESS_M = 1.0
"""A descent that ends less than this far onward of the last sentry (by the walker's own
dead reckoning) did not extend the chain: it is run again, facing onward."""


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


CHAIN_STATES = (
    ChainRole.WAITING,
    Nested(ChainRole.SENTRY, SentryState, SentryState.STANDING),
    Nested(ChainRole.WALKER, WalkerState, WalkerState.ASCENDING),
)
"""The chain's states: ``WAITING`` and the refined ``SENTRY`` and ``WALKER``."""

ChainState = ChainRole | SentryState | WalkerState


class ChainTrigger(enum.StrEnum):
    START = enum.auto()
    WALK = enum.auto()
    """An ASCEND_START for this bot arrived (``ChainStep.order``)."""
    DESCEND = enum.auto()
    """A DESCEND_START for this bot arrived (``ChainStep.order``)."""
    RELAY = enum.auto()
    """An order for a bot farther on arrived (``ChainStep.order``, ``ChainStep.kind``)."""
    BEACONS = enum.auto()
    """A TRANSMIT_START (``ChainStep.on``) or TRANSMIT_STOP arrived."""
    FORWARD = enum.auto()
    """An input for the running part (``ChainStep.item``; None: its timer)."""
    PART_DONE = enum.auto()
    MOVED = enum.auto()
    """The chain's own turn ended (or overran)."""
    SENT = enum.auto()
    SEND_FAILED = enum.auto()


@dataclass(frozen=True, slots=True)
class ChainStep:
    """What a trigger is pulled with."""

    now: float
    item: Input | None = None
    order: Order | None = None
    kind: Kind | None = None
    on: bool = False
    reason: str = ""


AscentFactory = Callable[[ChainPlan, int, int], Behaviour]
"""Makes the navigator toward ``target`` (plan, target, seed)."""
DescentFactory = Callable[[ChainPlan, int, tuple[int, ...]], Behaviour]
"""Makes the descent (plan, reference, neighbours)."""


def plan_ascent(plan: ChainPlan, target: int, seed: int) -> Behaviour:
    """The plan's algorithm's navigator toward ``target``."""
    return ascent_navigator(plan.algorithm, target, seed=seed)


def plan_descent(plan: ChainPlan, reference: int, neighbours: tuple[int, ...]) -> Behaviour:
    """The plan's algorithm's descent, to the plan's link level."""
    return make_descent(
        plan.algorithm,
        reference=reference,
        neighbours=neighbours,
        link_dbm=plan.link_dbm,
        config=replace(plan.descent, link_dbm=plan.link_dbm),
    )


@dataclass(slots=True)
class _Command:
    """The one command in flight: what, to whom, how often sent, its tag and deadline."""

    kind: Kind
    dst: int
    payload: bytes
    attempts: int = 0
    tag: Hashable = None
    deadline: float | None = None


@dataclass(slots=True)
class _Relay:
    """An order being sent on: the dispatch and which hop of its route is tried now."""

    dispatch: Dispatch
    hop: int = 0


class Chain(MachineBehaviour[ChainState, ChainTrigger, ChainStep]):
    """Bot ``me``'s part in ``plan``; see the module docstring."""

    name = "chain"

    def __init__(
        self,
        plan: ChainPlan,
        me: int,
        *,
        seed: int = 0,
        ascent: AscentFactory = plan_ascent,
        descent: DescentFactory = plan_descent,
    ) -> None:
        plan.index(me)
        initial: ChainState = ChainRole.WAITING if plan.waits(me) else SentryState.STANDING
        super().__init__(
            CHAIN_STATES,
            [row.config(self) for row in CHAIN_TRANSITIONS],
            initial=initial,
        )
        self.plan = plan
        self.me = me
        self.seed = seed
        self._make_ascent = ascent
        self._make_descent = descent
        self.part: Part | None = None
        self._parts = 0
        self._targets: tuple[int, ...] = ()
        self._target = 0
        self._chain: tuple[int, ...] = ()
        self._descent_order = False
        """The walk is a DESCEND_START's (leapfrog's spreading), not an ASCEND_START's."""
        self._asked: tuple[int, ...] = ()
        self._ask = 0
        self._command: _Command | None = None
        self._relay: _Relay | None = None
        self._queue: collections.deque[Dispatch] = collections.deque()
        self._beaconing = False
        self.pose = ORIGIN
        """Where the bot believes it is (its own dead reckoning of every motion it made)."""
        self._met: dict[int, tuple[float, float]] = {}
        """Where (in its own frame) the walker was when it arrived at each sentry."""
        self._descents = 0
        self._motion_tag: Hashable | None = None
        self._motion_deadline: float | None = None
        self._held: tuple[ChainTrigger, ChainStep] | None = None
        """An order for this bot that came while it relayed, obeyed when the relay ends."""
        self._obeyed: set[tuple[Kind, tuple[int, ...], tuple[int, ...]]] = set()
        """The orders acted on (walked, descended, relayed or queued): a resent copy of one
        (its first copy arrived, its acknowledgement did not) is a duplicate."""
        self.complete = False
        """True once this bot, the plan's last, has completed the mission."""

    # Guards.

    def orders_first(self, inp: ChainStep) -> bool:
        return isinstance(self.plan.start(self.me), Dispatch)

    def starts_walking(self, inp: ChainStep) -> bool:
        return isinstance(self.plan.start(self.me), tuple)

    def targets_left(self, inp: ChainStep) -> bool:
        return self._target + 1 < len(self._targets)

    def descends(self, inp: ChainStep) -> bool:
        return self.plan.descends_after_walk()

    def has_order(self, inp: ChainStep) -> bool:
        return self._next_dispatch() is not None

    def attempts_left(self, inp: ChainStep) -> bool:
        assert self._command is not None
        return self._command.attempts < self.plan.command_attempts

    def more_to_ask(self, inp: ChainStep) -> bool:
        return self._ask + 1 < len(self._asked)

    def hops_left(self, inp: ChainStep) -> bool:
        assert self._relay is not None
        return self._relay.hop + 1 < len(self._relay.dispatch.route)

    def relays_queued(self, inp: ChainStep) -> bool:
        return bool(self._queue)

    def onward_known(self, inp: ChainStep) -> bool:
        return self._onward() is not None

    def descent_again(self, inp: ChainStep) -> bool:
        assert self.part is not None
        assert self.part.result is not None
        if self._descents >= self.plan.descent_attempts:
            return False
        progress = self._progress_m()
        behind = progress is not None and progress < MIN_PROGRESS_M
        return self.part.result.outcome in RETRIED_DESCENTS or behind

    def was_beaconing(self, inp: ChainStep) -> bool:
        return self._beaconing

    def on(self, inp: ChainStep) -> bool:
        return inp.on

    # Effects: sentry.

    def _first_order(self, inp: ChainStep) -> None:
        dispatch = self.plan.start(self.me)
        assert isinstance(dispatch, Dispatch)
        self._start_relay(dispatch, inp.now)

    def _relay_start(self, inp: ChainStep) -> None:
        self._start_relay(self._as_dispatch(inp), inp.now)

    def _queue_relay(self, inp: ChainStep) -> None:
        self._queue.append(self._as_dispatch(inp))

    def _relay_next(self, inp: ChainStep) -> None:
        self._start_relay(self._queue.popleft(), inp.now)

    def _skip_hop(self, inp: ChainStep) -> None:
        assert self._relay is not None
        skipped = self._relay.dispatch.route[self._relay.hop]
        self._note("hop_skipped", hop=skipped, reason=inp.reason)
        self._relay.hop += 1
        self._send_hop(inp.now)

    def _abandon(self, inp: ChainStep) -> None:
        assert self._relay is not None
        d = self._relay.dispatch
        self._note("relay_failed", command=d.kind.name, to=d.route[-1], reason=inp.reason)
        self._relay = None
        self._command = None

    def _drop_and_next(self, inp: ChainStep) -> None:
        self._abandon(inp)
        self._relay_next(inp)

    def _relayed(self, inp: ChainStep) -> None:
        self._relay = None
        self._command = None

    def _hold(self, inp: ChainStep) -> None:
        assert inp.kind is not None
        walk = inp.kind is Kind.ASCEND_START
        self._held = (ChainTrigger.WALK if walk else ChainTrigger.DESCEND, inp)

    def _note_beacons(self, inp: ChainStep) -> None:
        self._beaconing = inp.on

    # Effects: walker.

    def _walk_first(self, inp: ChainStep) -> None:
        start = self.plan.start(self.me)
        assert isinstance(start, tuple)
        self._begin_walk(start, inp.now)

    def _walk(self, inp: ChainStep) -> None:
        assert inp.order is not None
        self._begin_walk(inp.order.chain, inp.now)

    def _next_target(self, inp: ChainStep) -> None:
        self._end_ascent()
        self._target += 1
        self._approach(inp.now)

    def _ask_after_walk(self, inp: ChainStep) -> None:
        self._end_ascent()
        self._request(self.plan.neighbours(self.me, self._chain), inp.now)

    def _request_ordered(self, inp: ChainStep) -> None:
        assert inp.order is not None
        self._beaconing = False
        self._descents = 0
        self._descent_order = True
        self._chain = inp.order.chain
        self._request(self.plan.neighbours(self.me, self._chain), inp.now)

    def _ask_next(self, inp: ChainStep) -> None:
        self._ask += 1
        self._ask_current(inp.now)

    def _resend(self, inp: ChainStep) -> None:
        self._attempt(inp.now)

    def _orient(self, inp: ChainStep) -> None:
        self._command = None
        onward = self._onward()
        assert onward is not None
        self._turn(_wrap(onward - self.pose.heading_rad), inp.now)

    def _turn_aside(self, inp: ChainStep) -> None:
        assert self.part is not None
        assert self.part.result is not None
        self._note("descent", outcome=self.part.result.outcome, again=self._descents + 1)
        self.part = None
        onward = self._onward()
        if onward is not None:
            self._turn(_wrap(onward - self.pose.heading_rad), inp.now)
        else:
            side = 1.0 if self._descents % 2 else -1.0
            self._turn(side * math.pi / 2, inp.now)

    def _descend(self, inp: ChainStep) -> None:
        self._command = None
        self._motion_tag = self._motion_deadline = None
        self._descents += 1
        reference, *neighbours = self._asked
        plan = self.plan
        if self._onward() is not None:
            straight = replace(plan.descent, keep_slope_db_m=ONWARD_KEEP_SLOPE_DB_M)
            plan = replace(plan, descent=straight)
        core = self._make_descent(plan, reference, tuple(neighbours) or (reference,))
        name = "descent" if self._descents == 1 else f"descent{self._descents}"
        self._start_part(Part(name, core), inp.now)

    def _release_first(self, inp: ChainStep) -> None:
        assert self.part is not None
        assert self.part.result is not None
        self._note("descent", outcome=self.part.result.outcome)
        self.part = None
        self._ask = 0
        self._release_current(inp.now)

    def _release_next(self, inp: ChainStep) -> None:
        self._ask += 1
        self._release_current(inp.now)

    def _order_next(self, inp: ChainStep) -> None:
        if self.part is not None:
            self._end_ascent()
        dispatch = self._next_dispatch()
        assert dispatch is not None
        self._reset_walk()
        self._start_relay(dispatch, inp.now)

    def _complete(self, inp: ChainStep) -> None:
        if self.part is not None:
            self._end_ascent()
        self._reset_walk()
        if self.me == self.plan.last:
            self.complete = True
            self._note("mission_complete")

    def _forward(self, inp: ChainStep) -> None:
        assert self.part is not None
        if inp.item is None:
            self._emit(*self.part.handle_timer(now=inp.now))
        else:
            self._emit(*self.part.handle(inp.item, now=inp.now))

    # Plumbing.

    def _begin_walk(self, chain: tuple[int, ...], now: float) -> None:
        self._met.clear()
        self._descents = 0
        self._beaconing = False
        self._descent_order = False
        self._chain = chain
        self._targets = chain
        self._target = 0
        self._approach(now)

    def _approach(self, now: float) -> None:
        target = self._targets[self._target]
        self._parts += 1
        seed = self.seed * 1009 + self._parts
        core = Approach(
            target,
            self._make_ascent(self.plan, target, seed),
            beacon_period_s=beacon_period_s(self.plan.algorithm),
            command_attempts=self.plan.command_attempts,
            command_timeout_s=self.plan.command_timeout_s,
        )
        self._start_part(Part(f"ascent{self._parts}", core), now)

    def _start_part(self, part: Part, now: float) -> None:
        self.part = part
        self._emit(*part.start(now=now))

    def _end_ascent(self) -> None:
        assert self.part is not None
        assert self.part.result is not None
        result = self.part.result
        target = self._targets[self._target]
        if result.outcome == "arrived":
            self._met[target] = (self.pose.x_m, self.pose.y_m)
        self._note("ascent", target=target, outcome=result.outcome)
        self.part = None

    def _turn(self, angle_rad: float, now: float) -> None:
        turn = Turn(angle_rad)
        self._motion_tag = self._tag("turn")
        self._motion_deadline = now + turn.planned_s + TURN_MARGIN_S
        self._emit(Move(self._motion_tag, turn))

    def _onward(self) -> float | None:
        """The heading onward from the last two sentries met (explore, ours): the way the
        chain has been going, by the walker's own dead reckoning."""
        if not (self.plan.descends_after_walk() and self.plan.algorithm is Algorithm.OURS):
            return None
        if len(self._chain) < 2 or any(b not in self._met for b in self._chain[-2:]):
            return None
        (x0, y0), (x1, y1) = (self._met[b] for b in self._chain[-2:])
        if math.hypot(x1 - x0, y1 - y0) < MIN_BASELINE_M:
            return None
        return math.atan2(y1 - y0, x1 - x0)

    def _progress_m(self) -> float | None:
        """How far onward of the last sentry met the walker believes it is (None: unknown)."""
        onward = self._onward()
        if onward is None:
            return None
        x, y = self._met[self._chain[-1]]
        return (self.pose.x_m - x) * math.cos(onward) + (self.pose.y_m - y) * math.sin(onward)

    def _request(self, asked: tuple[int, ...], now: float) -> None:
        self._asked = tuple(dict.fromkeys(asked))
        self._ask = 0
        self._ask_current(now)

    def _ask_current(self, now: float) -> None:
        self._command = _Command(Kind.TRANSMIT_START, self._asked[self._ask], beacon_request(None))
        self._attempt(now)

    def _release_current(self, now: float) -> None:
        self._command = _Command(Kind.TRANSMIT_STOP, self._asked[self._ask], b"")
        self._attempt(now)

    def _next_dispatch(self) -> Dispatch | None:
        if self._descent_order:
            return self.plan.after_descent(self.me)
        return self.plan.after_walk(self.me)

    def _reset_walk(self) -> None:
        self.part = None
        self._command = None
        self._targets = self._asked = ()
        self._descent_order = False

    def _as_dispatch(self, inp: ChainStep) -> Dispatch:
        assert inp.order is not None
        assert inp.kind is not None
        return Dispatch(inp.kind, inp.order.route, inp.order.chain)

    def _start_relay(self, dispatch: Dispatch, now: float) -> None:
        self._relay = _Relay(dispatch)
        self._send_hop(now)

    def _send_hop(self, now: float) -> None:
        assert self._relay is not None
        d, hop = self._relay.dispatch, self._relay.hop
        self._command = _Command(d.kind, d.route[hop], d.order(hop).encode())
        self._attempt(now)

    def _attempt(self, now: float) -> None:
        c = self._command
        assert c is not None
        c.attempts += 1
        c.tag = self._tag("command")
        c.deadline = now + self.plan.command_timeout_s
        self._emit(Send(c.tag, c.dst, c.kind, c.payload))

    def _note(self, event: str, **detail: float | int | str) -> None:
        self._emit(Report.of(ReportKind.NOTE, machine=self.name, event=event, **detail))

    # Routing.

    def _route(self, item: Input, now: float) -> None:
        if isinstance(item, Start):
            self.fire(ChainTrigger.START, ChainStep(now))
        elif isinstance(item, CommandResult):
            if self._command is not None and item.tag == self._command.tag:
                self._result(item, now)
            elif self.part is not None and self.part.wants(item):
                self.fire(ChainTrigger.FORWARD, ChainStep(now, item))
        elif isinstance(item, Delivered):
            self._delivered(item, now)
        elif isinstance(item, MotionDone):
            self.pose = self.pose.integrate(item.report)
            if self._motion_tag is not None and item.tag == self._motion_tag:
                self.fire(ChainTrigger.MOVED, ChainStep(now))
            elif self.part is not None and self.part.wants(item):
                self.fire(ChainTrigger.FORWARD, ChainStep(now, item))
        elif self.part is not None and self.part.wants(item):
            self.fire(ChainTrigger.FORWARD, ChainStep(now, item))
        self._settle(now)

    def _delivered(self, item: Delivered, now: float) -> None:
        if item.kind in (Kind.ASCEND_START, Kind.DESCEND_START):
            self._order(item, now)
        elif item.kind in (Kind.TRANSMIT_START, Kind.TRANSMIT_STOP) and self.can(_T.BEACONS):
            self.fire(ChainTrigger.BEACONS, ChainStep(now, on=item.kind is Kind.TRANSMIT_START))
        if self.part is not None and self.part.wants(item):
            self.fire(ChainTrigger.FORWARD, ChainStep(now, item))

    def _order(self, item: Delivered, now: float) -> None:
        try:
            order = decode_order(item.payload)
        except RemoteProtocolError as exc:
            self._note("ignored", command=item.kind.name, src=item.src, reason=str(exc))
            return
        if order.route:
            trigger = ChainTrigger.RELAY
        else:
            walk = item.kind is Kind.ASCEND_START
            trigger = ChainTrigger.WALK if walk else ChainTrigger.DESCEND
        key = (item.kind, order.route, order.chain)
        if key in self._obeyed:
            self._note("ignored", command=item.kind.name, src=item.src, reason="a duplicate")
            return
        if not self.can(trigger) or (trigger is not ChainTrigger.RELAY and not order.chain):
            reason = f"a {item.kind.name} in state {self.state.name}"
            self._note("ignored", command=item.kind.name, src=item.src, reason=reason)
            return
        self.fire(trigger, ChainStep(now, order=order, kind=item.kind))
        self._obeyed.add(key)

    def _result(self, result: CommandResult, now: float) -> None:
        assert self._command is not None
        self._command.tag = self._command.deadline = None
        if isinstance(result.outcome, Completed):
            self.fire(ChainTrigger.SENT, ChainStep(now))
        else:
            reason = f"{result.outcome.kind.name} failed: {result.outcome.reason}"
            self.fire(ChainTrigger.SEND_FAILED, ChainStep(now, reason=reason))

    def _expire(self, now: float) -> None:
        c = self._command
        if self._motion_deadline is not None and now >= self._motion_deadline:
            self._emit(Halt())
            self.fire(ChainTrigger.MOVED, ChainStep(now, reason="the turn overran"))
        elif c is not None and c.deadline is not None and now >= c.deadline:
            c.tag = c.deadline = None
            reason = f"no result in {self.plan.command_timeout_s} s"
            self.fire(ChainTrigger.SEND_FAILED, ChainStep(now, reason=reason))
        elif self.part is not None:
            deadline = self.part.next_deadline()
            if deadline is not None and now >= deadline:
                self.fire(ChainTrigger.FORWARD, ChainStep(now))
        self._settle(now)

    def _settle(self, now: float) -> None:
        """A part that finished moves the chain on; an order held while relaying is
        obeyed once the relay is over."""
        if self.part is not None and self.part.finished:
            self.fire(ChainTrigger.PART_DONE, ChainStep(now))
        elif self._held is not None and self.state in AT_REST:
            trigger, step = self._held
            self._held = None
            self.fire(trigger, replace(step, now=now))

    def _deadline(self) -> float | None:
        if self._motion_deadline is not None:
            return self._motion_deadline
        if self._command is not None and self._command.deadline is not None:
            return self._command.deadline
        return None if self.part is None else self.part.next_deadline()

    def _lacks(self, trigger: ChainTrigger, inp: ChainStep) -> str | None:
        if trigger in (ChainTrigger.SENT, ChainTrigger.SEND_FAILED) and self._command is None:
            return "a command in flight"
        if trigger is ChainTrigger.PART_DONE and (self.part is None or not self.part.finished):
            return "a finished part"
        return None


_R, _S, _W, _T, _C = ChainRole, SentryState, WalkerState, ChainTrigger, Chain
AT_REST = (_S.STANDING, _S.BEACONING)
SENDING = (_W.REQUESTING, _W.RELEASING, _S.RELAYING)
ChainRow = Row[ChainState, ChainTrigger, Chain, ChainStep]

CHAIN_TRANSITIONS: tuple[ChainRow, ...] = (
    Row(_T.START, (_S.STANDING,), _S.RELAYING, when=_C.orders_first, then=_C._first_order),
    Row(_T.START, (_S.STANDING,), _W.ASCENDING, when=_C.starts_walking, then=_C._walk_first),
    Row(_T.START, (_R.WAITING, _S.STANDING), None),
    Row(_T.WALK, (_R.WAITING, *AT_REST), _W.ASCENDING, then=_C._walk),
    Row(_T.DESCEND, AT_REST, _W.REQUESTING, then=_C._request_ordered),
    Row(_T.WALK, (_S.RELAYING,), None, then=_C._hold),
    Row(_T.DESCEND, (_S.RELAYING,), None, then=_C._hold),
    Row(_T.RELAY, AT_REST, _S.RELAYING, then=_C._relay_start),
    Row(_T.RELAY, (_S.RELAYING,), None, then=_C._queue_relay),
    Row(_T.BEACONS, AT_REST, _S.BEACONING, when=_C.on, then=_C._note_beacons),
    Row(_T.BEACONS, AT_REST, _S.STANDING, then=_C._note_beacons),
    Row(_T.BEACONS, (_S.RELAYING,), None, then=_C._note_beacons),
    Row(_T.FORWARD, (_W.ASCENDING, _W.DESCENDING), None, then=_C._forward),
    Row(_T.PART_DONE, (_W.ASCENDING,), _W.ASCENDING, when=_C.targets_left, then=_C._next_target),
    Row(_T.PART_DONE, (_W.ASCENDING,), _W.REQUESTING, when=_C.descends, then=_C._ask_after_walk),
    Row(_T.PART_DONE, (_W.ASCENDING,), _S.RELAYING, when=_C.has_order, then=_C._order_next),
    Row(_T.PART_DONE, (_W.ASCENDING,), _S.STANDING, then=_C._complete),
    Row(_T.SEND_FAILED, SENDING, None, when=_C.attempts_left, then=_C._resend),
    Row(_T.SENT, (_W.REQUESTING,), _W.REQUESTING, when=_C.more_to_ask, then=_C._ask_next),
    Row(_T.SEND_FAILED, (_W.REQUESTING,), _W.REQUESTING, when=_C.more_to_ask, then=_C._ask_next),
    Row(_T.SENT, (_W.REQUESTING,), _W.ORIENTING, when=_C.onward_known, then=_C._orient),
    Row(_T.SEND_FAILED, (_W.REQUESTING,), _W.ORIENTING, when=_C.onward_known, then=_C._orient),
    Row(_T.SENT, (_W.REQUESTING,), _W.DESCENDING, then=_C._descend),
    Row(_T.SEND_FAILED, (_W.REQUESTING,), _W.DESCENDING, then=_C._descend),
    Row(_T.MOVED, (_W.ORIENTING,), _W.DESCENDING, then=_C._descend),
    Row(_T.PART_DONE, (_W.DESCENDING,), _W.ORIENTING, when=_C.descent_again, then=_C._turn_aside),
    Row(_T.PART_DONE, (_W.DESCENDING,), _W.RELEASING, then=_C._release_first),
    Row(_T.SENT, (_W.RELEASING,), _W.RELEASING, when=_C.more_to_ask, then=_C._release_next),
    Row(_T.SEND_FAILED, (_W.RELEASING,), _W.RELEASING, when=_C.more_to_ask, then=_C._release_next),
    Row(_T.SENT, (_W.RELEASING,), _S.RELAYING, when=_C.has_order, then=_C._order_next),
    Row(_T.SEND_FAILED, (_W.RELEASING,), _S.RELAYING, when=_C.has_order, then=_C._order_next),
    Row(_T.SENT, (_W.RELEASING,), _S.STANDING, then=_C._complete),
    Row(_T.SEND_FAILED, (_W.RELEASING,), _S.STANDING, then=_C._complete),
    Row(_T.SEND_FAILED, (_S.RELAYING,), None, when=_C.hops_left, then=_C._skip_hop),
    Row(_T.SENT, (_S.RELAYING,), _S.RELAYING, when=_C.relays_queued, then=_C._relay_next),
    Row(_T.SENT, (_S.RELAYING,), _S.BEACONING, when=_C.was_beaconing, then=_C._relayed),
    Row(_T.SENT, (_S.RELAYING,), _S.STANDING, then=_C._relayed),
    Row(_T.SEND_FAILED, (_S.RELAYING,), _S.RELAYING, when=_C.relays_queued, then=_C._drop_and_next),
    Row(_T.SEND_FAILED, (_S.RELAYING,), _S.BEACONING, when=_C.was_beaconing, then=_C._abandon),
    Row(_T.SEND_FAILED, (_S.RELAYING,), _S.STANDING, then=_C._abandon),
)  # fmt: skip
"""The chain's table. Rows of one trigger and source are tried in order."""
