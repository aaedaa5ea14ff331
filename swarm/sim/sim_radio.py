"""What the simulator's own radios share: the :class:`~swarm.actors.radio_link.RadioLink`
surface that does not depend on how frames travel.

:class:`SimulatedRadio` is the base of :class:`~swarm.sim.net_radio.NetRadio` (messages on
the in-memory network) and :class:`~swarm.sim.frame_radio.FrameRadio` (frames on the
shared medium). It holds the configuration, the counters, the outcome source, the
receiver, the per-sender beacon tracker and the beacon-counter of the bot's own beacons,
and takes beacon switches in its inbox, in order, as the radio actor does. Subclasses say
how a message travels, how beacons are scheduled and what ``port`` is.

Guaranteed: ``send`` refuses a message from another bot
(:class:`~swarm.errors.LocalProtocolError`, as the radio actor does) before anything else.
Not guaranteed: anything about delivery (that is the subclass's).
"""

from __future__ import annotations

from collections.abc import Callable

from swarm.actors.base import Actor, Overflow, Source
from swarm.actors.radio import BeaconControl
from swarm.actors.radio_config import RadioConfig
from swarm.errors import LocalProtocolError
from swarm.protocol.message import BROADCAST, MAX_SEQ, Kind, Message
from swarm.protocol.xbee_host_rx import BeaconTracker
from swarm.protocol.xbee_host_values import BeaconSender, Outcome, RadioStats

__all__ = ["SimulatedRadio"]


class SimulatedRadio(Actor[BeaconControl]):
    """The common part of a simulated bot's radio; see the module docstring."""

    def __init__(self, config: RadioConfig, *, epoch: int = 0, name: str | None = None) -> None:
        # START/STOP are idempotent toggles: when 16 are pending, the oldest is moot.
        super().__init__(name or f"radio:{config.address}", maxsize=16, policy=Overflow.DROP_OLDEST)
        self._config = config
        self.epoch = epoch
        self._stats = RadioStats()
        self.outcomes: Source[Outcome] = Source(f"{self.name}:outcomes")
        self._receiver: Callable[[Message], None] | None = None
        self._beacons = BeaconTracker()
        self._beacon_seq = 0
        self._up = False

    @property
    def config(self) -> RadioConfig:
        return self._config

    @property
    def stats(self) -> RadioStats:
        return self._stats

    @property
    def connected(self) -> bool:
        return self._up

    def set_receiver(self, receiver: Callable[[Message], None] | None) -> None:
        self._receiver = receiver

    def start_beacons(self, period_s: float | None = None) -> None:
        self.inbox.put_nowait(BeaconControl(True, period_s))

    def stop_beacons(self) -> None:
        self.inbox.put_nowait(BeaconControl(False))

    def beacon_senders(self) -> dict[int, BeaconSender]:
        return self._beacons.senders()

    def frame_errors(self) -> int:
        return 0

    def _refuse_foreign(self, message: Message) -> None:
        if message.src != self._config.address:
            raise LocalProtocolError(
                f"radio {self._config.address} cannot send a message from {message.src}"
            )

    def _next_beacon(self) -> Message:
        """The bot's next beacon (its counter 1, 2, ..., wrapping after ``MAX_SEQ`` to 0)."""
        self._beacon_seq = self._beacon_seq + 1 if self._beacon_seq < MAX_SEQ else 0
        return self._beacon_message(self._beacon_seq)

    def _beacon_message(self, seq: int) -> Message:
        return Message(Kind.BEACON, self._config.address, BROADCAST, seq, self.epoch)

    def _heard_beacon(self, message: Message) -> None:
        self._stats.beacons_received += 1
        self._beacons.track(message)

    def _deliver(self, message: Message) -> None:
        """An application message for the receiver (counted; dropped without one)."""
        if self._receiver is not None:
            self._stats.delivered += 1
            self._receiver(message)
        else:
            self._stats.no_receiver += 1
