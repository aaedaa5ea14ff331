"""Helpers shared by the tests, the soak tool and the simulator (like ``trio.testing``).

:class:`InvariantChecker` is the oracle for the protocol guarantees of
:mod:`swarm.protocol.endpoint`. Feed it what happened (submissions, deliveries,
completions, failures, and the endpoints themselves after every step); it records
a human-readable line in :attr:`InvariantChecker.violations` for every broken
guarantee. It never raises, so a soak can count violations and a test can assert
there are none.

What it checks:

- atomicity: no endpoint is initiating and responding at once;
- every delivery matches a submission (same initiator, epoch, seq, kind, payload);
- ordering and at-most-once: per responder incarnation and initiator, delivered
  (epoch, seq) pairs strictly increase (so no submission is delivered twice to one
  incarnation, and none out of submission order);
- ``Completed`` implies the command was delivered to some incarnation of its
  responder, and each submission ends at most once (``Completed`` or ``Failed``).

It does not check liveness: that needs a healed link and a run to quiescence,
which the caller drives (see :meth:`InvariantChecker.unfinished`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from swarm.protocol.cycle import InitiatorState, ResponderState
from swarm.protocol.endpoint import Endpoint
from swarm.protocol.events import Completed, Delivered, Event, Failed
from swarm.protocol.message import Kind

__all__ = ["InvariantChecker", "SubmissionKey"]

SubmissionKey = tuple[int, int, int]
"""(initiator address, initiator epoch, seq): names one submitted command."""


@dataclass(frozen=True, slots=True)
class _Submission:
    dst: int
    kind: Kind
    payload: bytes
    time: float


@dataclass
class InvariantChecker:
    """Oracle for guarantees 1 to 4; see the module docstring."""

    violations: list[str] = field(default_factory=list)
    submissions: dict[SubmissionKey, _Submission] = field(default_factory=dict)
    outcomes: dict[SubmissionKey, Completed | Failed] = field(default_factory=dict)
    outcome_times: dict[SubmissionKey, float] = field(default_factory=dict)
    deliveries: dict[SubmissionKey, list[tuple[int, int]]] = field(default_factory=dict)
    _last: dict[tuple[int, int, int], tuple[int, int]] = field(default_factory=dict)

    def submitted(
        self, ep: Endpoint, seq: int, dst: int, kind: Kind, payload: bytes, now: float
    ) -> None:
        self.submissions[(ep.address, ep.epoch, seq)] = _Submission(dst, kind, payload, now)

    def observe(self, ep: Endpoint, event: Event, now: float) -> None:
        """Record one event just drained from ``ep`` (drain after every input call)."""
        if isinstance(event, Delivered):
            self._delivered(ep, event)
        else:
            self._ended(ep, event, now)

    def drain(self, ep: Endpoint, now: float) -> list[Event]:
        """Drain every pending event of ``ep`` into the checker; return them."""
        events: list[Event] = []
        while (event := ep.next_event()) is not None:
            self.observe(ep, event, now)
            events.append(event)
        return events

    def check_endpoint(self, ep: Endpoint) -> None:
        if (
            ep.initiator.state is not InitiatorState.IDLE
            and ep.responder.state is not ResponderState.IDLE
        ):
            self.violations.append(f"atomicity: bot {ep.address} initiating and responding at once")

    def unfinished(self) -> list[SubmissionKey]:
        """Submissions that have neither completed nor failed yet."""
        return [key for key in self.submissions if key not in self.outcomes]

    def _delivered(self, ep: Endpoint, event: Delivered) -> None:
        serving = ep.serving
        if serving is None or serving[0] != event.src or serving[2] != event.seq:
            self.violations.append(f"bot {ep.address} delivered {event} outside a cycle")
            return
        key = (event.src, serving[1], event.seq)
        sub = self.submissions.get(key)
        if sub is None or (sub.dst, sub.kind, sub.payload) != (
            ep.address,
            event.kind,
            event.payload,
        ):
            self.violations.append(f"bot {ep.address} delivered {event} that nobody submitted")
            return
        stream = (ep.address, ep.epoch, event.src)
        previous = self._last.get(stream)
        if previous is not None and (key[1], key[2]) <= previous:
            self.violations.append(
                f"order/at-most-once: bot {ep.address} (epoch {ep.epoch}) delivered "
                f"{key} after {(event.src, *previous)}"
            )
        self._last[stream] = (key[1], key[2])
        self.deliveries.setdefault(key, []).append((ep.address, ep.epoch))

    def _ended(self, ep: Endpoint, event: Completed | Failed, now: float) -> None:
        key = (ep.address, ep.epoch, event.seq)
        sub = self.submissions.get(key)
        if sub is None or (sub.dst, sub.kind) != (event.dst, event.kind):
            self.violations.append(f"bot {ep.address} reported {event} for no submission")
            return
        if key in self.outcomes:
            self.violations.append(f"bot {ep.address} ended {key} twice: {event}")
            return
        if isinstance(event, Completed) and not self.deliveries.get(key):
            self.violations.append(f"bot {ep.address} completed {key} that was never delivered")
        self.outcomes[key] = event
        self.outcome_times[key] = now
