"""A radio over the in-memory message network: a bot's ``net://`` radio.

:class:`NetRadio` is a :class:`~swarm.actors.radio_link.RadioLink` (and an actor) whose
air is a :class:`~swarm.sim.message_net.MessageNet`: messages go through the network's
loss, duplication, delay and reordering, with no bytes, frames, airtime or signal
strength. It lets a bot built by :mod:`swarm.bot` run the protocol against those
impairments alone (the soak, protocol tests).

Guaranteed:

- ``send`` never blocks; every message sent ends in one outcome, published to
  ``outcomes``: :class:`Sent` when the network took it (the network has no MAC
  acknowledgement, so this says nothing of delivery), :class:`SendFailed` with
  ``LINK_DOWN`` once the radio has stopped or the network is closed.
- Between ``start_beacons`` and ``stop_beacons`` a ``Kind.BEACON`` broadcast goes out
  every ``beacon_period_s`` on average (jittered by ``± beacon_jitter`` from a generator
  seeded by the address), its counter growing by one per beacon; received beacons are
  counted per sender (``beacon_senders``); other messages go to the receiver.

Not guaranteed: any RSSI. The network carries no signal strength, so the radio gives
its sampler nothing, and a window request to a ``net://`` bot times out.
"""

from __future__ import annotations

import asyncio
import random

from swarm.actors.radio_config import RadioConfig
from swarm.errors import LinkError, MailboxClosed, UsageError
from swarm.protocol.message import Kind, Message
from swarm.protocol.xbee_host_values import (
    FailReason,
    Outcome,
    SendFailed,
    Sent,
)
from swarm.sim.message_net import MessagePort
from swarm.sim.sim_radio import SimulatedRadio

__all__ = ["NetRadio"]


class NetRadio(SimulatedRadio):
    """A :class:`~swarm.actors.radio_link.RadioLink` on a message network port."""

    def __init__(
        self, config: RadioConfig, port: MessagePort, *, epoch: int = 0, name: str | None = None
    ) -> None:
        super().__init__(config, epoch=epoch, name=name)
        if port.address != config.address:
            raise UsageError(f"net port {port.address} given to the radio of bot {config.address}")
        self._port = port
        self._beaconing = False
        self._rng = random.Random(f"beacons:{config.address}")

    # ------------------------------------------------------------- RadioLink

    @property
    def port(self) -> str:
        return f"net://{self._config.address}"

    @property
    def firmware_version(self) -> int | None:
        return None

    @property
    def beaconing(self) -> bool:
        return self._beaconing

    def send(self, message: Message) -> None:
        self._refuse_foreign(message)
        self._transmit(message, beacon=False)

    # -------------------------------------------------------------- lifecycle

    async def on_start(self) -> None:
        self._port.set_receiver(self._arrive)
        self._up = True

    async def on_stop(self) -> None:
        self._up = False
        self._port.set_receiver(None)

    async def serve(self) -> None:
        loop = asyncio.get_running_loop()
        period = self._config.beacon_period_s
        jitter = self._config.beacon_jitter
        due: float | None = None
        while True:
            try:
                item = await self.inbox.get(deadline=due if self._beaconing else None)
            except TimeoutError:
                self._beacon()
                assert due is not None
                due += period * (1.0 + jitter * (2.0 * self._rng.random() - 1.0))
                if due < loop.time() - period:  # fell far behind: do not burst to catch up
                    due = loop.time()
                continue
            except MailboxClosed:
                return
            was = self._beaconing
            self._beaconing = item.on
            if item.on:
                period = item.period_s or self._config.beacon_period_s
            if self._beaconing and not was:
                due = loop.time()

    # -------------------------------------------------------------- internals

    def _beacon(self) -> None:
        self._stats.beacons_sent += 1
        self._transmit(self._next_beacon(), beacon=True)

    def _transmit(self, message: Message, *, beacon: bool) -> None:
        now = asyncio.get_running_loop().time()
        link = self._stats.link(message.dst)
        outcome: Outcome
        if not self._up:
            outcome = SendFailed(message, FailReason.LINK_DOWN, now)
        else:
            try:
                self._port.send(message)
            except LinkError as exc:
                outcome = SendFailed(message, FailReason.LINK_DOWN, now, str(exc))
            else:
                link.written += 1
                outcome = Sent(message, 0, now)
        link.record(outcome)
        if not beacon:
            self.outcomes.publish_nowait(outcome)

    def _arrive(self, message: Message) -> None:
        self._stats.rx_packets += 1
        if message.kind is Kind.BEACON:
            self._heard_beacon(message)
        else:
            self._deliver(message)
