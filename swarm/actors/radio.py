"""The radio actor: the I/O shell around an XBee host core, the only owner of one XBee module.

Theory of operation
-------------------
A :class:`RadioActor` owns an :class:`~swarm.protocol.xbee_host.XBeeHost`, the sans-I/O
core that holds the link state, the AT set-up, frame ids, TX status and beacons, and
the port the core describes, opened through an :class:`Opener`
(:class:`~swarm.actors.serial_link.PortOpener`: ``serial://`` or ``emulated://``). The
actor only does I/O, as the core's :class:`~swarm.protocol.xbee_host.LinkState` says:

- OPENING: open the port and run one *session* on it: a reader task (bytes into the
  core), a writer task (the core's frames, paced by a :class:`TokenBucket` on the
  loop's clock at ``baud / 10`` bytes/s, batched while the budget allows) and a
  control task (:meth:`Actor.serve <swarm.actors.base.Actor.serve>` on the inbox of
  :class:`BeaconControl` items), until a stop, a stream failure
  (:class:`~swarm.errors.LinkError`) or a failed set-up (FAILING) ends it;
- WAITING: wait (the core's back-off) until the core moves on;
- FAILED: raise the core's failure out of :meth:`RadioActor.run`.

One loop timer is kept armed at the core's :meth:`~swarm.protocol.xbee_host.XBeeHost.next_deadline`.
After every input the actor drains the core's events: each send outcome resolves
:meth:`RadioActor.transmit`'s future and goes to :attr:`RadioActor.outcomes` (every
subscribed inbox); each received message's RSSI goes to the sampler as an
:class:`~swarm.actors.sampler.RssiObservation` (sender ``msg.src``, the loop time, the
configured channel) and each application message to the receiver
(:meth:`ProtocolActor.deliver <swarm.actors.protocol.ProtocolActor.deliver>`); an AT
answer resolves :meth:`RadioActor.at`; a link change wakes the run loop, and the first
UP marks the actor started for its supervisor.

What the layers above use is :class:`~swarm.actors.radio_link.RadioLink`; what the
core guarantees (every message sent ends in one outcome, what each outcome means, how
a lost link is retried with ``backoff_s(n)`` and when it gives up) is stated in
:mod:`swarm.protocol.xbee_host`. **Nothing waits for a reconnection**: while the link
is down ``send`` reports ``LINK_DOWN`` at once (the protocol's retransmissions cover
commands). A port that cannot be opened or configured the first time raises
``LinkError`` out of :meth:`RadioActor.run` at once.

Not guaranteed
--------------
- Received messages are dropped (counted in ``no_receiver``) while no receiver is set.
- A stop ends the session at once: frames in flight and AT calls fail ``STOPPED`` /
  "radio stopped" even if the module would have answered.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from swarm.actors.base import Actor, Overflow, Source, sole_error
from swarm.actors.radio_config import RadioConfig
from swarm.actors.radio_link import RadioLink, RssiSink
from swarm.actors.sampler import RssiObservation
from swarm.actors.serial_link import TokenBucket
from swarm.errors import ConfigError, LinkError, LocalProtocolError
from swarm.protocol.codec import SwarmKey
from swarm.protocol.message import Kind, Message
from swarm.protocol.xbee_host import (
    AtAnswered,
    AtFailed,
    LinkChanged,
    LinkState,
    Received,
    SendEnded,
    XBeeHost,
)
from swarm.protocol.xbee_host_values import (
    BeaconSender,
    FailReason,
    LinkStats,
    Outcome,
    RadioStats,
    SendFailed,
    Sent,
)
from swarm.transport import ByteStream, PortSpec

__all__ = [
    "BeaconControl",
    "BeaconSender",
    "FailReason",
    "LinkState",
    "LinkStats",
    "Opener",
    "Outcome",
    "RadioActor",
    "RadioLink",
    "RadioStats",
    "RssiSink",
    "SendFailed",
    "Sent",
    "TokenBucket",
]

log = logging.getLogger(__name__)

_MAX_FRAME_BYTES = 131
_SESSION_STATES = frozenset({LinkState.CONFIGURING, LinkState.UP})
_WAITING = frozenset({LinkState.WAITING})


class Opener(Protocol):
    """Opens the radio's port afresh (see :class:`swarm.actors.serial_link.PortOpener`)."""

    @property
    def spec(self) -> PortSpec: ...

    @property
    def name(self) -> str: ...

    async def open(self) -> ByteStream: ...


@dataclass(frozen=True, slots=True)
class BeaconControl:
    """Inbox item of a radio: beacons on (every ``period_s``, None: the configured period)
    or off."""

    on: bool
    period_s: float | None = None


class RadioActor(Actor[BeaconControl]):
    """One XBee module behind one port; see the module docstring."""

    def __init__(
        self,
        config: RadioConfig,
        opener: Opener,
        *,
        sampler: RssiSink | None = None,
        key: SwarmKey | None = None,
        epoch: int = 0,
        name: str | None = None,
        rng: random.Random | None = None,
    ) -> None:
        # START/STOP are idempotent toggles: when 16 are pending, the oldest is moot.
        super().__init__(name or f"radio:{config.address}", maxsize=16, policy=Overflow.DROP_OLDEST)
        spec = opener.spec
        if config.api_mode is not None and config.api_mode != spec.api_mode:
            raise ConfigError(
                f"{spec}: the port URL says api={spec.api_mode} but RadioConfig.api_mode="
                f"{config.api_mode}; make them agree"
            )
        self.config = config
        self.opener = opener
        self.sampler = sampler
        self.key = key
        self.epoch = epoch
        # Beacon jitter only; seeded per bot so a simulated run is reproducible.
        rng = rng if rng is not None else random.Random(f"beacons:{config.address}")
        self._host = XBeeHost(
            config,
            port=opener.name,
            api_mode=spec.api_mode,
            escaped=spec.escaped,
            draw=rng.random,
            key=key,
            epoch=epoch,
            idle_s=max(0.01, 2 * _MAX_FRAME_BYTES * 10 / spec.baud),
        )
        self._budget = config.budget_bytes_per_s(spec.baud)
        self._channel = config.channel
        self._receiver: Callable[[Message], None] | None = None
        self.outcomes: Source[Outcome] = Source(f"{self.name}:outcomes")
        """The outcome of every sent message (not beacons); published without waiting."""
        self._sends: dict[int, asyncio.Future[Outcome]] = {}
        self._down_since: float | None = None
        """Loop time the link went down at, while it is down after having been up."""
        self._at_calls: dict[int, asyncio.Future[bytes]] = {}
        self._wake = asyncio.Event()  # the writer's: the core has a frame
        self._wakeup = asyncio.Event()  # the run loop's: the link moved, or a stop
        self._stop_requested = asyncio.Event()
        self._timer: asyncio.TimerHandle | None = None
        self._timer_at: float | None = None
        self._schedule_seen = -1  # the core's schedule_version the timer and writer reflect
        self._crash: Exception | None = None  # raised by the timer callback
        self._handlers: dict[type[Any], Callable[[Any], None]] = {
            SendEnded: self._on_send_ended,
            AtAnswered: self._on_at_answered,
            AtFailed: self._on_at_failed,
            LinkChanged: self._on_link_changed,
        }

    # ------------------------------------------------------------ public API

    @property
    def port(self) -> str:
        return self.opener.name

    @property
    def stats(self) -> RadioStats:
        return self._host.stats

    @property
    def state(self) -> LinkState:
        return self._host.state

    @property
    def connected(self) -> bool:
        """True while the link is configured (UP)."""
        return self._host.connected

    @property
    def firmware_version(self) -> int | None:
        return self._host.firmware_version

    @property
    def beaconing(self) -> bool:
        return self._host.beaconing

    def set_receiver(self, receiver: Callable[[Message], None] | None) -> None:
        """Link side: where received application messages go (None drops them)."""
        self._receiver = receiver

    def send(self, message: Message) -> None:
        """Link side: queue ``message``. Never blocks; its outcome is published."""
        self._refuse_foreign(message)
        now = asyncio.get_running_loop().time()
        self._host.send(message, now)
        self._after_input(now)

    async def transmit(self, message: Message) -> Outcome:
        """Queue ``message`` and wait for its outcome."""
        self._refuse_foreign(message)
        loop = asyncio.get_running_loop()
        now = loop.time()
        future: asyncio.Future[Outcome] = loop.create_future()
        self._sends[self._host.send(message, now)] = future
        self._after_input(now)
        return await future

    def start_beacons(self, period_s: float | None = None) -> None:
        """Ask for beacons every ``period_s`` (None: the configured ``beacon_period_s``);
        served in order with :meth:`stop_beacons`."""
        self.inbox.put_nowait(BeaconControl(True, period_s))

    def stop_beacons(self) -> None:
        self.inbox.put_nowait(BeaconControl(False))

    def beacon_senders(self) -> dict[int, BeaconSender]:
        """Per sender heard: its epoch, last counter, beacons received and lost."""
        return self._host.beacon_senders()

    def frame_errors(self) -> int:
        """Frame-decoder errors (checksum, length, ...) over every session so far."""
        return self._host.frame_errors

    async def at(
        self, command: str, parameter: bytes = b"", *, timeout_s: float | None = None
    ) -> bytes:
        """Run one AT command on the module; return its value.

        Raises :class:`LinkError` naming the command and the port if no answer comes
        within ``timeout_s`` (default ``at_timeout_s``), and naming the command, the
        value and the status if the module refuses it.
        """
        loop = asyncio.get_running_loop()
        timeout = self.config.at_timeout_s if timeout_s is None else timeout_s
        ticket = self._host.at(command, parameter, timeout, loop.time())
        future: asyncio.Future[bytes] = loop.create_future()
        self._at_calls[ticket] = future
        self._after_input(loop.time())
        try:
            return await future
        except asyncio.CancelledError:
            self._host.cancel_at(ticket)
            self._after_input(loop.time())
            raise
        finally:
            self._at_calls.pop(ticket, None)

    # -------------------------------------------------------------- lifecycle

    async def handle(self, item: BeaconControl) -> None:
        now = asyncio.get_running_loop().time()
        if item.on:
            self._host.start_beacons(now, item.period_s)
        else:
            self._host.stop_beacons(now)
        self._after_input(now)

    def stop(self) -> None:
        self._stop_requested.set()
        self._wakeup.set()
        self.inbox.close()

    async def run(self) -> None:
        """Do what the link state asks until stopped; see the module docstring."""
        host = self._host
        loop = asyncio.get_running_loop()
        self._crash = None
        host.start(loop.time())
        try:
            while not self._stop_requested.is_set():
                state = host.state
                if state is LinkState.OPENING:
                    await self._connect()
                elif state is LinkState.WAITING:
                    await self._wait_while(_WAITING)
                else:
                    assert state is LinkState.FAILED, state
                    assert host.failure is not None
                    raise host.failure
        finally:
            now = loop.time()
            host.stop(now)
            self._after_input(now)
            self._mark_started(False)
            await self.on_stop()

    # -------------------------------------------------------------- sessions

    async def _connect(self) -> None:
        """Open the port and serve one session on it, unless the opening fails."""
        loop = asyncio.get_running_loop()
        try:
            stream = await self.opener.open()
        except LinkError as exc:
            self._host.connection_failed(exc, loop.time())
            self._after_input(loop.time())
            return
        try:
            if not self._stop_requested.is_set():
                await self._session(stream)
        finally:
            with contextlib.suppress(LinkError):
                await stream.close()

    async def _session(self, stream: ByteStream) -> None:
        host = self._host
        loop = asyncio.get_running_loop()
        bucket = TokenBucket(self._budget, self.config.serial_burst_bytes, loop.time)
        host.connection_made(loop.time())
        self._after_input(loop.time())
        error: LinkError | None = None
        try:
            async with asyncio.TaskGroup() as tg:
                tasks = [
                    tg.create_task(self._read_loop(stream), name=f"{self.name}:read"),
                    tg.create_task(self._write_loop(stream, bucket), name=f"{self.name}:write"),
                    tg.create_task(self._control(), name=f"{self.name}:control"),
                ]
                try:
                    await self._wait_while(_SESSION_STATES)
                finally:
                    for task in tasks:
                        task.cancel()
        except BaseExceptionGroup as group:
            error = sole_error(group, LinkError, ignore=())
            if error is None:
                raise
        now = loop.time()
        if error is None and host.state is LinkState.FAILING:
            error = host.failure
        if error is None:
            host.stop(now)
        else:
            host.connection_failed(error, now)
        self._after_input(now)

    async def _wait_while(self, states: frozenset[LinkState]) -> None:
        """Until the link leaves ``states`` or a stop is asked for."""
        while True:
            if self._crash is not None:
                raise self._crash
            if self._host.state not in states or self._stop_requested.is_set():
                return
            self._wakeup.clear()
            await self._wakeup.wait()

    # ----------------------------------------------------------------- tasks

    async def _control(self) -> None:
        await self.serve()
        self._stop_requested.set()  # the inbox was closed
        self._wakeup.set()

    async def _read_loop(self, stream: ByteStream) -> None:
        host = self._host
        loop = asyncio.get_running_loop()
        while True:
            data = await stream.read()
            now = loop.time()
            host.receive_data(data, now)
            self._after_input(now)

    async def _write_loop(self, stream: ByteStream, bucket: TokenBucket) -> None:
        host = self._host
        loop = asyncio.get_running_loop()
        batch: list[bytes] = []
        while True:
            delay = bucket.delay()
            if delay > 0:
                await self._flush(stream, batch)
                await asyncio.sleep(delay)  # then go on: the balance is back at zero
            now = loop.time()
            frame = host.next_frame(now)
            self._after_input(now)
            if frame is None:
                if batch:
                    await self._flush(stream, batch)
                    continue
                self._wake.clear()
                await self._wake.wait()
                continue
            bucket.spend(len(frame))
            batch.append(frame)

    async def _flush(self, stream: ByteStream, batch: list[bytes]) -> None:
        if batch:
            data = b"".join(batch)
            self.stats.frames_written += len(batch)
            self.stats.bytes_written += len(data)
            batch.clear()
            await stream.write(data)

    # ----------------------------------------------------- the core's outputs

    def _after_input(self, now: float) -> None:
        """Drain the core's events, re-arm the timer, wake the writer if it has a frame."""
        host = self._host
        for event in host.next_events():
            if type(event) is not Received:
                self._handlers[type(event)](event)
                continue
            message = event.message  # the hot path, inline: RSSI to the sampler, then deliver
            if self.sampler is not None:
                self.sampler.offer(RssiObservation(message.src, event.rssi_dbm, now, self._channel))
            if message.kind is Kind.BEACON:
                continue
            if self._receiver is not None:
                host.stats.delivered += 1
                self._receiver(message)
            else:
                host.stats.no_receiver += 1
        version = host.schedule_version
        if version == self._schedule_seen:
            return
        self._schedule_seen = version
        deadline = host.next_deadline()
        if deadline != self._timer_at:
            self._arm(deadline)
        if host.wants_to_write:
            self._wake.set()

    def _arm(self, deadline: float | None) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer_at = deadline
        if deadline is None:
            self._timer = None
        else:
            self._timer = asyncio.get_running_loop().call_at(deadline, self._on_timer)

    def _on_timer(self) -> None:
        deadline = self._timer_at
        assert deadline is not None
        self._timer = self._timer_at = None
        now = asyncio.get_running_loop().time()
        try:
            # The loop runs a timer up to its clock resolution early: the deadline is due.
            self._host.handle_timer(max(now, deadline))
            self._after_input(now)
        except Exception as exc:  # a bug: end the run with it, not in the loop's log
            self._crash = exc
            self._wakeup.set()

    def _on_send_ended(self, event: SendEnded) -> None:
        future = self._sends.pop(event.ticket, None)
        if future is not None and not future.done():
            future.set_result(event.outcome)
        self.outcomes.publish_nowait(event.outcome)

    def _on_at_answered(self, event: AtAnswered) -> None:
        future = self._at_calls.get(event.ticket)
        if future is not None and not future.done():
            future.set_result(event.value)

    def _on_at_failed(self, event: AtFailed) -> None:
        future = self._at_calls.get(event.ticket)
        if future is not None and not future.done():
            future.set_exception(event.error)

    def _on_link_changed(self, event: LinkChanged) -> None:
        now = asyncio.get_running_loop().time()
        if event.state is LinkState.UP:
            self._mark_started()
            if self._down_since is not None:
                log.warning("%s: link up again after %.3f s", self.name, now - self._down_since)
                self._down_since = None
        elif event.state is LinkState.WAITING:
            if self._down_since is None:
                self._down_since = now
            delay = (self._host.retry_at or 0.0) - now
            log.warning("%s: %s; reconnecting in %g s", self.name, event.error, delay)
        self._wakeup.set()

    def _refuse_foreign(self, message: Message) -> None:
        # The core refuses it too; here it is refused before the loop's clock is read.
        if message.src != self.config.address:
            raise LocalProtocolError(
                f"radio {self.config.address} cannot send a message from {message.src}"
            )


if TYPE_CHECKING:

    def _implements_radio_link(radio: RadioActor) -> RadioLink:
        return radio  # mypy checks that RadioActor has the whole surface
