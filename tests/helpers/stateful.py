"""The protocol over a lossy link, as a Hypothesis state machine: 2 to 4 pure endpoints.

The link is an explicit list of messages in flight (:class:`swarm.testing.VirtualSwarm`).
Rules submit commands, deliver any in-flight message (so messages are reordered),
drop one, duplicate one, let time pass, crash and restart a bot with a greater epoch,
and show bots stray ACKs and STOP_ACKs. Loss is chosen by the rules, never by a
random generator, so Hypothesis shrinks a failure to the shortest sequence of steps.

After every step the oracle (:class:`swarm.testing.InvariantChecker`) must have
recorded no violation: atomicity, ordering, at most once, Completed implies
delivered, intended recipient only (a stray ACK or STOP_ACK changes nothing; the
harness snapshots the endpoint around every such delivery), the retry budget. Each
endpoint's ``delivered``, ``completed`` and ``failed`` counters must equal the events
it emitted.

The teardown heals the link and runs to quiescence; then every surviving command
must have ended (liveness), and a fresh crossing pair and (with 3 or more bots) a
fresh circle must all complete (no deadlock).

``tests/protocol/test_stateful.py`` runs :class:`SwarmMachine` on the real endpoint;
``tests/protocol/test_teeth.py`` runs :func:`make_machine` on known-broken ones.
"""

from __future__ import annotations

import os
from typing import ClassVar

import pytest
from hypothesis import event
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from swarm.errors import LocalProtocolError
from swarm.protocol import BROADCAST, COMMAND_KINDS, Completed, CycleConfig, Endpoint, Kind
from swarm.protocol.cycle import InitiatorState, ResponderState
from swarm.protocol.events import Delivered, Failed
from swarm.protocol.message import Message
from swarm.testing import (
    EndpointFactory,
    InvariantChecker,
    Step,
    VirtualSwarm,
    ack_matches,
    snapshot,
    stop_ack_matches,
)

RETRY_S = 1.0
ACK_S = 0.75
# Around, below and above both intervals; all exact in binary floating point.
TIME_STEPS = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0)
MAX_IN_FLIGHT = 24
MAX_RESTARTS = 3  # per run: enough for every restart path, and runs stay deep
KINDS = sorted(COMMAND_KINDS)
PEER, SELF = -1, -2
MISUSES: list[tuple[int, Kind, bytes | None]] = [
    (PEER, Kind.ARRIVAL, None),  # payload one byte over the limit
    (BROADCAST, Kind.ARRIVAL, b""),
    (SELF, Kind.ARRIVAL, b""),
    (PEER, Kind.ACK, b""),
    (PEER, Kind.STOP_ACK, b""),
    (PEER, Kind.BEACON, b""),
]

# The oracle also checks that no command goes on the air more than max_attempts times,
# counted across yields. (This found an initiator that yielded after its last
# transmission and then sent once more; swarm/protocol now fails such a command.)
CHECK_RETRY_BUDGET = True

_COUNT_LABELS = {
    "retransmissions": "retransmission",
    "duplicates_suppressed": "duplicate suppressed",
    "stale_ignored": "stale command ignored",
    "busy_ignored": "busy ignored",
    "yields": "yield",
    "stale_acks": "stale ACK ignored",
}

STATEFUL_EXAMPLES = {"ci": 600, "dev": 10}.get(os.environ.get("HYPOTHESIS_PROFILE", ""), 100)
"""Examples of the protocol's stateful test: 600 under the ``ci`` profile (whose other
properties get 200), the profile's own otherwise."""


class SwarmMachine(RuleBasedStateMachine):
    """The protocol over a lossy link; see the module docstring."""

    endpoint_factory: ClassVar[EndpointFactory] = Endpoint
    check_budget: ClassVar[bool] = CHECK_RETRY_BUDGET

    def __init__(self) -> None:
        super().__init__()
        self.swarm: VirtualSwarm | None = None
        # True only after the invariants passed; a failed step skips the teardown checks
        # so that they cannot hide the first failure.
        self.healthy = False

    # --------------------------------------------------------------- helpers

    @property
    def sw(self) -> VirtualSwarm:
        assert self.swarm is not None
        return self.swarm

    @property
    def addresses(self) -> list[int]:
        return list(self.sw.endpoints)

    def _bot(self, index: int) -> Endpoint:
        addresses = self.addresses
        return self.sw.endpoints[addresses[index % len(addresses)]]

    def _label(self, step: Step, msg: Message | None = None) -> None:
        for name in step.counts:
            if name in _COUNT_LABELS:
                event(_COUNT_LABELS[name])
        for ev in step.events:
            if isinstance(ev, Failed):
                event("failure after budget")
            elif isinstance(ev, Completed):
                event("completed")
            elif isinstance(ev, Delivered):
                event("delivered")
                serving = self.sw.endpoints[step.address].serving
                if serving is not None and len(self.sw.checker.deliveries.get(serving, [])) > 1:
                    event("delivered again to a restarted responder")
        if msg is not None and msg.kind is Kind.ACK:
            resent_stop = any(m.kind is Kind.STOP_ACK for m in step.sent)
            if resent_stop and not any(isinstance(ev, Completed) for ev in step.events):
                event("late ACK -> STOP_ACK resend")

    # ------------------------------------------------------------------ rules

    @initialize(
        addresses=st.lists(st.integers(0, 9), min_size=2, max_size=4, unique=True),
        epoch=st.integers(0, 3),
        spare_attempts=st.integers(1, 3),
        max_acks=st.integers(2, 3),
    )
    def start(self, addresses: list[int], epoch: int, spare_attempts: int, max_acks: int) -> None:
        self.healthy = False
        # Small budgets, so that failures happen within a few steps, but enough for the
        # teardown: on a healed link a fresh circle of n bots whose retry timers are in
        # phase needs n + 1 transmissions for its last command (each bot ahead of it in
        # the chain of busy responders costs one retry interval, a yield one attempt).
        config = CycleConfig(
            retry_interval_s=RETRY_S,
            max_attempts=len(addresses) + spare_attempts,
            ack_interval_s=ACK_S,
            max_acks=max_acks,
        )
        self.swarm = VirtualSwarm(
            addresses,
            epoch=epoch,
            config=config,
            factory=type(self).endpoint_factory,
            checker=InvariantChecker(check_budget=self.check_budget),
        )
        event(f"{len(addresses)} bots")

    @rule(
        src=st.integers(0, 3),
        offset=st.integers(0, 2),
        kind=st.sampled_from(KINDS),
        payload=st.binary(max_size=3),
        misuse=st.none() | st.integers(0, len(MISUSES) - 1),
    )
    def submit(self, src: int, offset: int, kind: Kind, payload: bytes, misuse: int | None) -> None:
        """Submit a command; with ``misuse``, first try a submission that must be refused."""
        self.healthy = False
        addresses = self.addresses
        i = src % len(addresses)
        j = (i + 1 + offset % (len(addresses) - 1)) % len(addresses)
        if misuse is not None:
            self._misuse(self.sw.endpoints[addresses[i]], addresses[j], misuse)
        before = len(self.sw.in_flight)
        self.sw.submit(addresses[i], addresses[j], kind, payload)
        if len(self.sw.in_flight) == before:
            event("submitted while busy (queued)")

    def _misuse(self, ep: Endpoint, peer: int, how: int) -> None:
        """Misuse is refused with LocalProtocolError and changes nothing."""
        dst, kind, payload = MISUSES[how]
        dst = {PEER: peer, SELF: ep.address}.get(dst, dst)
        if payload is None:
            payload = bytes(ep.config.max_payload_bytes + 1)
        before, in_flight = snapshot(ep), list(self.sw.in_flight)
        with pytest.raises(LocalProtocolError):
            self.sw.submit(ep.address, dst, kind, payload)
        assert snapshot(ep) == before
        assert self.sw.in_flight == in_flight
        event("misuse refused")

    @precondition(lambda self: self.sw.in_flight)
    @rule(
        index=st.integers(0, 255),
        then=st.integers(0, 6),
        newest_first=st.booleans(),
        overheard_by=st.none() | st.integers(0, 3),
    )
    def deliver(self, index: int, then: int, newest_first: bool, overheard_by: int | None) -> None:
        """Deliver any message (reordering), then ``then`` more, oldest or newest first.

        With ``overheard_by``, a bot that is not the addressee hears the message first;
        if it is an ACK or STOP_ACK, that must change nothing there.
        """
        self.healthy = False
        i = index % len(self.sw.in_flight)
        msg = self.sw.in_flight[i]
        if overheard_by is not None:
            others = [a for a in self.addresses if a != msg.dst]
            step = self.sw.deliver_to(msg, others[overheard_by % len(others)])
            if step.stray:
                event("overheard control message changed nothing")
        self._deliver(i)
        for _ in range(then):
            if not self.sw.in_flight:
                break
            self._deliver(len(self.sw.in_flight) - 1 if newest_first else 0)

    def _deliver(self, index: int) -> None:
        msg = self.sw.in_flight[index]
        step = self.sw.deliver(index)
        if step.stray:
            event(f"stray {msg.kind.name} changed nothing")
        self._label(step, msg)

    @precondition(lambda self: self.sw.in_flight)
    @rule(index=st.integers(0, 255))
    def drop(self, index: int) -> None:
        self.healthy = False
        msg = self.sw.drop(index % len(self.sw.in_flight))
        event(f"dropped {'command' if msg.kind.is_command else msg.kind.name}")

    @precondition(lambda self: 0 < len(self.sw.in_flight) < MAX_IN_FLIGHT)
    @rule(index=st.integers(0, 255))
    def duplicate(self, index: int) -> None:
        self.healthy = False
        self.sw.duplicate(index % len(self.sw.in_flight))

    @rule(dt=st.sampled_from((None, *TIME_STEPS)))
    def advance(self, dt: float | None) -> None:
        """Let time pass by ``dt`` (None: to the next deadline) and fire due timers."""
        self.healthy = False
        steps = self.sw.fire_next() if dt is None else self.sw.advance(dt)
        for step in steps:
            self._label(step)

    @precondition(lambda self: self.sw.restarts < MAX_RESTARTS)
    @rule(who=st.integers(0, 3), bump=st.integers(1, 3))
    def restart(self, who: int, bump: int) -> None:
        """Crash a bot and start a fresh endpoint with a greater epoch."""
        self.healthy = False
        old = self._bot(who)
        event("restart")
        if old.busy or old.queued:
            event("restart with a cycle or queue in progress")
        self.sw.restart(old.address, old.epoch + bump)

    @rule(
        who=st.integers(0, 3),
        kind=st.sampled_from([Kind.ACK, Kind.STOP_ACK]),
        peer=st.integers(0, 3),
        d_epoch=st.sampled_from([0, -1, 1]),
        d_seq=st.sampled_from([0, -1, 1]),
    )
    def near_miss(self, who: int, kind: Kind, peer: int, d_epoch: int, d_seq: int) -> None:
        """An ACK or STOP_ACK addressed to a bot, just off its current cycle: no effect."""
        self.healthy = False
        ep = self._bot(who)
        others = [a for a in self.addresses if a != ep.address]
        src, epoch, seq = others[peer % len(others)], ep.epoch, max(1, ep._next_seq - 1)
        if kind is Kind.ACK and ep.initiator.current is not None:
            src, seq = ep.initiator.current.command.dst, ep.initiator.current.command.seq
        elif kind is Kind.STOP_ACK and ep.serving is not None:
            src, epoch, seq = ep.serving
        if peer % 2 and len(others) > 1:  # the right numbers from the wrong peer
            src = others[(others.index(src) + 1) % len(others)]
        msg = Message(kind, src, ep.address, max(1, seq + d_seq), max(0, epoch + d_epoch))
        if ack_matches(ep, msg) or stop_ack_matches(ep, msg):
            return  # that would be the real one, not a near miss
        step = self.sw.deliver_to(msg, ep.address)
        assert step.stray
        event(f"near-miss {kind.name} changed nothing")
        self._label(step, msg)

    # -------------------------------------------------------------- invariants

    @invariant()
    def guarantees_hold(self) -> None:
        if self.swarm is None:
            return
        checker = self.sw.checker
        for ep in self.sw.endpoints.values():
            checker.check_endpoint(ep)
        assert not checker.violations, "\n".join(checker.violations)
        self._check_counters()
        self.healthy = True

    def _check_counters(self) -> None:
        """``stats.delivered``, ``completed`` and ``failed`` count the events emitted."""
        checker = self.sw.checker
        for ep in self.sw.endpoints.values():
            me = (ep.address, ep.epoch)
            ended = [o for key, o in checker.outcomes.items() if key[:2] == me]
            counted = (ep.stats.delivered, ep.stats.completed, ep.stats.failed)
            emitted = (
                sum(where.count(me) for where in checker.deliveries.values()),
                sum(isinstance(o, Completed) for o in ended),
                sum(isinstance(o, Failed) for o in ended),
            )
            assert counted == emitted, f"bot {ep.address}: counters {counted}, events {emitted}"

    # ---------------------------------------------------------------- teardown

    def teardown(self) -> None:
        if self.swarm is None or not self.healthy:
            return
        sw, checker = self.sw, self.sw.checker
        assert sw.settle(), "[liveness] the healed link did not reach quiescence"
        assert not checker.violations, "\n".join(checker.violations)
        unfinished = checker.unfinished()
        assert not unfinished, f"[liveness] never ended on a healed link: {unfinished}"
        for ep in sw.endpoints.values():
            assert ep.initiator.state is InitiatorState.IDLE
            assert ep.responder.state is ResponderState.IDLE
            assert ep.queued == 0
        addresses = self.addresses
        a, b = addresses[0], addresses[1]
        self._require_completed(
            "crossing",
            [(a, b, Kind.ASCEND_START, b"x"), (b, a, Kind.DESCEND_START, b"y")],
        )
        if len(addresses) >= 3:
            n = len(addresses)
            circle = [
                (addresses[i], addresses[(i + 1) % n], Kind.SET_PREDECESSOR, bytes([i]))
                for i in range(n)
            ]
            self._require_completed("circle", circle)

    def _require_completed(self, what: str, commands: list[tuple[int, int, Kind, bytes]]) -> None:
        sw, checker = self.sw, self.sw.checker
        keys = [sw.submit(src, dst, kind, payload) for src, dst, kind, payload in commands]
        assert sw.settle(), f"[no deadlock] the {what} did not reach quiescence"
        assert not checker.violations, "\n".join(checker.violations)
        outcomes = {key: checker.outcomes.get(key) for key in keys}
        assert all(isinstance(o, Completed) for o in outcomes.values()), (
            f"[no deadlock] a fresh {what} on a healed link did not complete: {outcomes}"
        )
        event(f"teardown: fresh {what} completed")


def make_machine(
    factory: EndpointFactory, *, name: str | None = None, check_budget: bool = CHECK_RETRY_BUDGET
) -> type[SwarmMachine]:
    """The same machine, driving endpoints built by ``factory``."""
    attrs = {"endpoint_factory": staticmethod(factory), "check_budget": check_budget}
    return type(
        name or f"SwarmMachine_{getattr(factory, '__name__', 'custom')}", (SwarmMachine,), attrs
    )
