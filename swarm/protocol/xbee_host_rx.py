"""An XBee host's receive side: RX packets to messages, and per-sender beacon counters.

Theory of operation
-------------------
:func:`decode_rx` turns the data of an :class:`~swarm.protocol.xbee_frames.RxPacket16`
into a :class:`~swarm.protocol.Message` with :func:`swarm.protocol.decode` (with the
swarm key if one is set). The host then passes a beacon to its :class:`BeaconTracker`
and reports every message with the frame's RSSI.

A :class:`BeaconTracker` keeps, per sender, the epoch and counter of its last beacon.
A beacon from a new sender, or with a new epoch, starts the sender afresh; a higher
counter adds the gap to ``lost``; a counter that is not higher is ``out_of_order``.

Guaranteed
----------
- :func:`decode_rx` never raises for what came off the air: undecodable data is
  counted in the radio's stats (``decode_errors``, ``forged``, ``replayed``), and a
  message whose 16-bit source is not ``mac_for(msg.src)`` in ``source_mismatch``;
  either way the result is None. Every call counts one ``rx_packets``.

Not guaranteed
--------------
- ``lost`` counts gaps in a sender's counter, so beacons lost after its last one
  heard are not counted; a duplicate is counted as ``out_of_order``.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarm.errors import AuthenticationError, ProtocolError, ReplayError
from swarm.protocol.codec import SwarmKey, decode
from swarm.protocol.message import Message
from swarm.protocol.xbee_frames import RxPacket16
from swarm.protocol.xbee_host_values import BeaconSender, HostSettings, RadioStats

__all__ = ["BeaconTracker", "decode_rx", "decode_rx_data"]


def decode_rx(
    frame: RxPacket16, key: SwarmKey | None, settings: HostSettings, stats: RadioStats
) -> Message | None:
    """The message ``frame`` carries; None (counted in ``stats``) if there is none."""
    return decode_rx_data(frame.data, frame.source, key, settings, stats)


def decode_rx_data(
    data: bytes, source: int, key: SwarmKey | None, settings: HostSettings, stats: RadioStats
) -> Message | None:
    """:func:`decode_rx` of an RX packet's ``data`` from 16-bit ``source``."""
    stats.rx_packets += 1
    try:
        message = decode(data, key)
    except ReplayError:
        stats.replayed += 1
        return None
    except AuthenticationError:
        stats.forged += 1
        return None
    except ProtocolError:
        stats.decode_errors += 1
        return None
    if source != settings.mac_for(message.src):
        stats.source_mismatch += 1
        return None
    return message


@dataclass(slots=True)
class _BeaconTrack:
    epoch: int
    last_seq: int
    received: int = 1
    lost: int = 0
    out_of_order: int = 0


class BeaconTracker:
    """Per-sender beacon counters; see the module docstring."""

    def __init__(self) -> None:
        self._tracks: dict[int, _BeaconTrack] = {}

    def senders(self) -> dict[int, BeaconSender]:
        """Per sender heard: its epoch, last counter, beacons received and lost."""
        return {
            s: BeaconSender(s, t.epoch, t.last_seq, t.received, t.lost, t.out_of_order)
            for s, t in self._tracks.items()
        }

    def track(self, message: Message) -> None:
        """Count one beacon ``message``."""
        track = self._tracks.get(message.src)
        if track is None or track.epoch != message.epoch:
            self._tracks[message.src] = _BeaconTrack(message.epoch, message.seq)
            return
        track.received += 1
        if message.seq > track.last_seq:
            track.lost += message.seq - track.last_seq - 1
            track.last_seq = message.seq
        else:
            track.out_of_order += 1
