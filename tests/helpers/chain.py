"""Small honest parts for the chain, and a lossy radio world for several chains at once.

- :class:`OneLook` is a navigator (or descent) that asks one window of its sender; on the
  answer it finishes ``gave_up`` if the window is empty or its mean is below
  ``threshold_dbm``, else it drives 0.3 m and finishes ``arrived`` when the motion is
  answered. It keeps a deadline while it waits, and gives up when it passes.
  :func:`one_look_ascent` / :func:`one_look_descent` are the :class:`Chain` factories.
- :class:`LossyNet` runs several :class:`Chain` s (one per bot) in virtual time. A
  ``Send`` becomes, after a drawn delay, a ``Delivered`` at its destination (or none: lost;
  sometimes two: duplicated; in order per sender and destination, as the protocol
delivers), and a ``CommandResult`` back to the sender: ``Completed``
  only if it was delivered (and not before), ``Failed`` otherwise or when the ack is lost
  (the two generals: delivered, yet failed). Results are drawn late sometimes, past the
  command timeout. ``Measure`` is answered with random readings, ``Move`` after its
  planned time. Timers are served from each machine's ``next_deadline()``, before any
  input due at the same time. It records what the properties are judged by.
"""

from __future__ import annotations

import enum
import heapq
import random
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field

from swarm.behaviour.chain import Chain, ChainRole, SentryState, WalkerState
from swarm.behaviour.io import (
    Action,
    Finish,
    Halt,
    Input,
    Measure,
    Move,
    Report,
    ReportKind,
    Send,
    Start,
)
from swarm.behaviour.missions import ChainPlan
from swarm.motion.commands import Drive, MotionDone, MotionReport, MotionStatus
from swarm.protocol.events import CommandResult, Completed, Delivered, Failed
from swarm.rssi.readings import Window, WindowResult, WindowStatus

__all__ = [
    "Answering",
    "LossyNet",
    "NetConfig",
    "OneLook",
    "OneLookState",
    "one_look_ascent",
    "one_look_descent",
]

STEP = Drive(0.2, distance_m=0.3)


class OneLookState(enum.Enum):
    IDLE = "idle"
    MEASURING = "measuring"
    MOVING = "moving"
    DONE = "done"


class OneLook:
    """Look once at ``sender``; move and arrive, or give up (see the module docstring)."""

    input_budget = 3

    def __init__(self, sender: int, *, threshold_dbm: float = -60.0, timeout_s: float = 5.0):
        self.name = "one_look"
        self.sender = sender
        self.threshold_dbm = threshold_dbm
        self.timeout_s = timeout_s
        self.state = OneLookState.IDLE
        self.result: Finish | None = None
        self._tag: Hashable = None
        self._deadline: float | None = None
        self._serial = 0

    @property
    def finished(self) -> bool:
        return self.result is not None

    def handle(self, item: Input, *, now: float) -> list[Action]:
        if self.finished:
            return []
        if self.state is OneLookState.IDLE:
            return self._ask(Measure(self._next("window"), self.sender, count=3), now)
        if isinstance(item, WindowResult) and item.tag == self._tag:
            values = item.window.readings
            if not values or sum(values) / len(values) < self.threshold_dbm:
                return self._finish("gave_up")
            self.state = OneLookState.MOVING
            return self._ask(Move(self._next("move"), STEP), now)
        if isinstance(item, MotionDone) and item.tag == self._tag:
            return self._finish("arrived")
        return []

    def handle_timer(self, *, now: float) -> list[Action]:
        if self._deadline is None or now < self._deadline or self.finished:
            return []
        return self._finish("gave_up")

    def next_deadline(self) -> float | None:
        return None if self.finished else self._deadline

    def _next(self, kind: str) -> Hashable:
        self._serial += 1
        return (kind, self._serial)

    def _ask(self, action: Measure | Move, now: float) -> list[Action]:
        if isinstance(action, Measure):
            self.state = OneLookState.MEASURING
        self._tag = action.tag
        self._deadline = now + self.timeout_s
        return [action]

    def _finish(self, outcome: str) -> list[Action]:
        self.state = OneLookState.DONE
        self._tag = self._deadline = None
        self.result = Finish.of(outcome, sender=self.sender)
        return [self.result]


def one_look_ascent(plan: ChainPlan, target: int, seed: int) -> OneLook:
    return OneLook(target)


def one_look_descent(plan: ChainPlan, reference: int, neighbours: tuple[int, ...]) -> OneLook:
    return OneLook(reference)


@dataclass(frozen=True, slots=True)
class NetConfig:
    """How lossy the radio is: probabilities and delays (s)."""

    loss: float = 0.0
    """A Send is not delivered."""
    ack_loss: float = 0.0
    """A delivered Send still ends Failed."""
    duplicate: float = 0.0
    """A delivered Send is delivered twice."""
    late: float = 0.0
    """A result comes after the command timeout."""
    max_delay_s: float = 2.0


WALKING = frozenset(WalkerState)
RESTING = frozenset({ChainRole.WAITING, *SentryState})


@dataclass(slots=True)
class _Sent:
    bot: int
    send: Send
    at_s: float
    result_at_s: float


@dataclass(order=True, slots=True)
class _Event:
    at_s: float
    serial: int
    bot: int = field(compare=False)
    item: Input = field(compare=False)


class LossyNet:
    """Chains of ``plan`` for every bot, over a lossy radio; see the module docstring."""

    def __init__(
        self, plan: ChainPlan, rng: random.Random, config: NetConfig, *, seed: int = 0
    ) -> None:
        self.plan = plan
        self.rng = rng
        self.config = config
        self.now = 0.0
        self.bots = {
            b: Chain(plan, b, seed=seed, ascent=one_look_ascent, descent=one_look_descent)
            for b in plan.roster
        }
        self._queue: list[_Event] = []
        self._fifo: dict[tuple[int, int], float] = {}
        """When the last delivery on each (src, dst) link is due: deliveries keep order."""
        self._serial = 0
        self.moving: dict[int, Hashable] = {}
        """Each bot's Move that is not answered yet."""
        self.most_moving = 0
        self.sends: dict[tuple[int, Hashable], _Sent] = {}
        """The Sends whose result is not delivered yet."""
        self.sent_log: list[_Sent] = []
        self.late_results_acted_on: list[_Sent] = []
        self.moves_at_rest: list[tuple[int, str]] = []
        self.reports: list[tuple[int, Report]] = []
        self.delivered: list[tuple[int, Delivered]] = []
        self.halts = 0
        self.steps = 0

    def run(self, *, until_s: float, max_steps: int = 20_000) -> None:
        for b, chain in self.bots.items():
            self._perform(b, chain.state, chain.handle(Start(), now=0.0))
        while self.steps < max_steps:
            self.steps += 1
            timer = self._next_timer()
            event_at = self._queue[0].at_s if self._queue else None
            if timer is None and event_at is None:
                return
            if timer is not None and (event_at is None or timer[0] <= event_at):
                at_s, b = timer
                if at_s > until_s:
                    return
                self.now = max(self.now, at_s)
                chain = self.bots[b]
                before = chain.state
                self._perform(b, before, chain.handle_timer(now=self.now))
            else:
                assert event_at is not None
                if event_at > until_s:
                    return
                self._deliver(heapq.heappop(self._queue))

    @property
    def done(self) -> bool:
        return all(chain.state in SentryState for chain in self.bots.values()) and (
            self.bots[self.plan.last].complete
        )

    def _next_timer(self) -> tuple[float, int] | None:
        due = [(d, b) for b, c in self.bots.items() if (d := c.next_deadline()) is not None]
        return min(due) if due else None

    def _deliver(self, event: _Event) -> None:
        self.now = max(self.now, event.at_s)
        chain = self.bots[event.bot]
        item = event.item
        if isinstance(item, MotionDone) and self.moving.get(event.bot) == item.tag:
            del self.moving[event.bot]
        late = None
        if isinstance(item, CommandResult):
            sent = self.sends.pop((event.bot, item.tag))
            if sent.result_at_s > sent.at_s + self.plan.command_timeout_s:
                late = sent
        before = chain.state
        out = chain.handle(item, now=self.now)
        if late is not None and out:
            self.late_results_acted_on.append(late)
        if isinstance(item, Delivered):
            self.delivered.append((event.bot, item))
        self._perform(event.bot, before, out)

    def _perform(self, bot: int, before: enum.Enum, actions: Sequence[Action]) -> None:
        """Perform ``actions``; a Move is judged by the state the chain was in when its
        part asked for it (the last STATE report before it, else ``before``)."""
        state = before
        for a in actions:
            if isinstance(a, Report):
                self.reports.append((bot, a))
                if a.kind is ReportKind.STATE and a.get("machine") == "chain":
                    state = _by_name(str(a.get("state")))
            elif isinstance(a, Move):
                self._move(bot, a, state)
            elif isinstance(a, Measure):
                self._measure(bot, a)
            elif isinstance(a, Send):
                self._send(bot, a)
            elif isinstance(a, Halt):
                self.halts += 1

    def _move(self, bot: int, move: Move, state: enum.Enum) -> None:
        if state not in WALKING:
            self.moves_at_rest.append((bot, state.name))
        self.moving[bot] = move.tag
        self.most_moving = max(self.most_moving, len(self.moving))
        planned = move.motion.planned_s
        end = self.now + planned
        report = MotionReport(1, move.motion, MotionStatus.DONE, self.now, end, end, 1.0)
        self._at(self.now + planned, bot, MotionDone(move.tag, report))

    def _measure(self, bot: int, m: Measure) -> None:
        wanted = m.count or 3
        count = self.rng.randint(0, wanted)
        values = tuple(self.rng.randint(-90, -30) for _ in range(count))
        at_s = self.now + self.rng.uniform(0.1, min(m.timeout_s, 2.0))
        status = WindowStatus.COMPLETE if count == wanted else WindowStatus.TIMEOUT
        times = tuple(at_s - 0.01 * i for i in reversed(range(count)))
        window = Window(m.sender, m.count, status, values, times, self.now)
        self._at(at_s, bot, WindowResult(m.tag, window))

    def _send(self, bot: int, send: Send) -> None:
        c, rng = self.config, self.rng
        delivered = rng.random() >= c.loss
        link = (bot, send.dst)
        delivered_at = max(self.now + rng.uniform(0.01, c.max_delay_s), self._fifo.get(link, 0.0))
        if delivered:
            item = Delivered(bot, send.kind, send.payload, self._serial)
            self._at(delivered_at, send.dst, item)
            if rng.random() < c.duplicate:
                delivered_at += rng.uniform(0.0, c.max_delay_s)
                self._at(delivered_at, send.dst, item)
            self._fifo[link] = delivered_at
        timeout = self.plan.command_timeout_s
        if rng.random() < c.late:
            result_at = self.now + timeout + rng.uniform(0.01, timeout)
        else:
            result_at = self.now + rng.uniform(0.01, timeout * 0.9)
        result_at = max(result_at, delivered_at + 0.001) if delivered else result_at
        outcome: Completed | Failed
        if delivered and rng.random() >= c.ack_loss:
            outcome = Completed(send.dst, send.kind, self._serial)
        else:
            outcome = Failed(send.dst, send.kind, self._serial, "lost")
        sent = _Sent(bot, send, self.now, result_at)
        self.sends[(bot, send.tag)] = sent
        self.sent_log.append(sent)
        self._at(result_at, bot, CommandResult(send.tag, outcome))

    def _at(self, at_s: float, bot: int, item: Input) -> None:
        self._serial += 1
        heapq.heappush(self._queue, _Event(at_s, self._serial, bot, item))


def _by_name(name: str) -> enum.Enum:
    for states in (ChainRole, SentryState, WalkerState):
        if name in states.__members__:
            return states[name]
    raise AssertionError(f"no chain state {name}")


class Answering:
    """One chain driven by hand: every action it takes is answered at once, in order.

    A ``Send`` ends ``Completed`` unless ``fail(send)`` says so (then ``Failed``; None: no
    result at all, so only the timer answers it); a ``Measure`` gets three readings of
    ``level_dbm``; a ``Move`` is done after its planned time. ``log`` keeps every action.
    """

    def __init__(self, chain: Chain, *, level_dbm: int = -40) -> None:
        self.chain = chain
        self.level_dbm = level_dbm
        self.now = 0.0
        self.log: list[Action] = []
        self.fail: Callable[[Send], bool | None] = lambda send: False
        self._pending: list[Input] = []

    def give(self, item: Input) -> list[Action]:
        """Give ``item``, then answer everything that follows; the actions taken."""
        mark = len(self.log)
        self._take(self.chain.handle(item, now=self.now))
        while self._pending:
            self.now += 0.1
            self._take(self.chain.handle(self._pending.pop(0), now=self.now))
        return self.log[mark:]

    def timer(self) -> list[Action]:
        """Let time reach the chain's deadline, then answer what follows."""
        deadline = self.chain.next_deadline()
        assert deadline is not None, "no deadline"
        self.now = max(self.now, deadline)
        mark = len(self.log)
        self._take(self.chain.handle_timer(now=self.now))
        while self._pending:
            self.now += 0.1
            self._take(self.chain.handle(self._pending.pop(0), now=self.now))
        return self.log[mark:]

    def _take(self, actions: Sequence[Action]) -> None:
        self.log += actions
        for a in actions:
            if isinstance(a, Send):
                failed = self.fail(a)
                if failed is None:
                    continue
                outcome: Completed | Failed = (
                    Failed(a.dst, a.kind, 1, "lost") if failed else Completed(a.dst, a.kind, 1)
                )
                self._pending.append(CommandResult(a.tag, outcome))
            elif isinstance(a, Measure):
                values = (self.level_dbm,) * 3
                window = Window(a.sender, a.count, WindowStatus.COMPLETE, values, (0.0,) * 3, 0.0)
                self._pending.append(WindowResult(a.tag, window))
            elif isinstance(a, Move):
                planned = a.motion.planned_s
                report = MotionReport(1, a.motion, MotionStatus.DONE, 0.0, planned, planned, 1.0)
                self._pending.append(MotionDone(a.tag, report))
