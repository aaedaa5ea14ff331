"""The behaviour actor: the shell that runs one pure behaviour on a bot's actors.

A :class:`BehaviourActor` is the :class:`~swarm.actors.shell.CoreActor` of a
:class:`~swarm.behaviour.io.Behaviour`. It has one inbox, which hears everything the
behaviour needs: the protocol's events (the bot's builder subscribes it), and the
answers to the behaviour's own requests, which name it as their ``reply_to``. It performs
each action of :mod:`swarm.behaviour.io`:

- :class:`~swarm.behaviour.io.Measure`: a :class:`~swarm.actors.sampler.WindowRequest` to
  the sampler, timed from the behaviour's ``now``;
- :class:`~swarm.behaviour.io.Move`: a leased :class:`~swarm.actors.motor.Move` to the
  motor actor, whose lease it renews every ``renew_s`` for as long as the motion is in
  progress and the behaviour runs; :class:`~swarm.behaviour.io.Halt`: a halt;
- :class:`~swarm.behaviour.io.Send`: a :class:`~swarm.actors.protocol.Submission` to the
  protocol actor;
- :class:`~swarm.behaviour.io.Beacons`: this bot's radio's beacon switch;
- :class:`~swarm.behaviour.io.Report` and :class:`~swarm.behaviour.io.Finish`: a
  :class:`BehaviourReport` to :attr:`BehaviourActor.reports`.

Guaranteed:

- The lease renewals live in the actor's own task group: when the behaviour crashes, is
  cancelled or stops, they stop, and the motor actor stops the robot within the lease
  (:data:`~swarm.actors.motor.DEFAULT_LEASE_S`). A restarted actor resumes with the same
  core but renews no lease taken before the crash, so the core then hears the motion's
  end (``LEASE_EXPIRED``).
- After :class:`~swarm.behaviour.io.Finish` the actor ends: it stops the robot, closes its
  inbox (so no source waits on it) and returns.

Not guaranteed: that a request reaches its actor when that actor's inbox is full and
stays full (the behaviour waits, as back-pressure, rather than lose a request).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Hashable
from dataclasses import dataclass

from swarm.actors.base import Inlet, Source
from swarm.actors.beacon_control import Beacons as BeaconSwitch
from swarm.actors.motor import DEFAULT_LEASE_S, Halt, MotorRequest, Move, Renew
from swarm.actors.protocol import Submission
from swarm.actors.sampler import WindowRequest
from swarm.actors.shell import CoreActor
from swarm.behaviour import io
from swarm.errors import MailboxClosed, MailboxFull, UsageError
from swarm.motion.commands import MotionDone

__all__ = ["BehaviourActor", "BehaviourReport"]


@dataclass(frozen=True, slots=True)
class BehaviourReport:
    """A :class:`~swarm.behaviour.io.Report` or :class:`~swarm.behaviour.io.Finish` of
    bot ``bot``'s behaviour ``behaviour`` at ``time_s``, in state ``state``."""

    time_s: float
    bot: int
    behaviour: str
    state: str
    item: io.Report | io.Finish


class BehaviourActor(CoreActor[io.Input, io.Action]):
    """Runs one behaviour; see the module docstring."""

    def __init__(
        self,
        core: io.Behaviour,
        *,
        bot: int,
        sampler: Inlet[WindowRequest],
        protocol: Inlet[Submission],
        radio: BeaconSwitch,
        motor: Inlet[MotorRequest] | None = None,
        lease_s: float = DEFAULT_LEASE_S,
        renew_s: float | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name or f"behaviour:{bot}", core, maxsize=1024)
        self.behaviour = core
        self.bot = bot
        self._sampler = sampler
        self._protocol = protocol
        self._radio = radio
        self._motor = motor
        self._lease_s = lease_s
        self._renew_s = renew_s if renew_s is not None else lease_s / 3
        if not 0 < self._renew_s < lease_s:
            raise UsageError(f"renew every {self._renew_s} s: must be within 0..{lease_s} s")
        self.reports: Source[BehaviourReport] = Source(f"{self.name}:reports")
        """Every report and the final result of the behaviour."""
        self.result: io.Finish | None = None
        self._leased: set[Hashable] = set()
        self._started_core = False

    @property
    def finished(self) -> bool:
        return self.result is not None

    async def serve(self) -> None:
        self._leased.clear()  # a restart must not renew what was leased before the crash
        async with asyncio.TaskGroup() as tg:
            renewals = tg.create_task(self._renew_leases(), name=f"{self.name}:leases")
            try:
                if not self._started_core:
                    self._started_core = True
                    await self.handle(io.Start())
                if not self.finished:
                    await super().serve()
            finally:
                renewals.cancel()

    async def handle(self, item: io.Input) -> None:
        if isinstance(item, MotionDone):
            self._leased.discard(item.tag)
        await super().handle(item)

    async def perform(self, action: io.Action, now: float) -> None:
        if isinstance(action, io.Measure):
            await self._sampler.put(
                WindowRequest(
                    action.sender,
                    action.count,
                    action.duration_s,
                    timeout_s=action.timeout_s,
                    include_moving=action.include_moving,
                    requested_at_s=now,
                    tag=action.tag,
                    reply_to=self.inbox,
                )
            )
        elif isinstance(action, io.Move):
            await self._motors().put(Move(action.motion, self._lease_s, action.tag, self.inbox))
            self._leased.add(action.tag)
        elif isinstance(action, io.Halt):
            await self._motors().put(Halt())
        elif isinstance(action, io.Send):
            await self._protocol.put(
                Submission(
                    action.dst, action.kind, action.payload, reply_to=self.inbox, tag=action.tag
                )
            )
        elif isinstance(action, io.Beacons):
            if action.on:
                self._radio.start_beacons(action.period_s)
            else:
                self._radio.stop_beacons()
        else:
            await self._publish(action, now)

    async def _publish(self, item: io.Report | io.Finish, now: float) -> None:
        state = self.behaviour.state
        report = BehaviourReport(now, self.bot, self.behaviour.name, str(state.name), item)
        await self.reports.publish(report)
        if isinstance(item, io.Finish):
            self.result = item
            if self._motor is not None:
                with contextlib.suppress(MailboxClosed):
                    await self._motor.put(Halt())
            self.inbox.close()

    def _motors(self) -> Inlet[MotorRequest]:
        if self._motor is None:
            raise UsageError(f"bot {self.bot} has no motors, but its behaviour asked to move")
        return self._motor

    async def _renew_leases(self) -> None:
        while True:
            await asyncio.sleep(self._renew_s)
            if self._motor is None:
                continue
            for tag in list(self._leased):
                with contextlib.suppress(MailboxClosed, MailboxFull):
                    self._motor.put_nowait(Renew(tag))
