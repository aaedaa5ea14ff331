"""The radio's vocabulary: its settings and the beacon-rate arithmetic.

The AT commands the settings become (:func:`at_settings`) and the values a radio
reports (send outcomes and counters) are defined next to the sans-I/O core that uses
them, in :mod:`swarm.protocol.xbee_host_at` and :mod:`swarm.protocol.xbee_host_values`,
and re-exported here. :class:`RadioConfig` is the
:class:`~swarm.protocol.xbee_host_values.HostSettings` of a radio's core.

Addressing
----------
The protocol's addresses are bot ids (:class:`swarm.protocol.Message` ``src``/``dst``).
The XBee 16-bit source address is ``MY = mac_base + address``. The default
``mac_base = 0`` makes ``MY`` the bot id itself, so the 16-bit source of every received
frame must equal the ``src`` inside it (the radio checks this). ``mac_base = 0x2000``
gives the authors' ``MY = 0x20NN`` for bot NN (docs/hardware.md §4.1). ``MY`` must
stay within 0..0xFFFD (0xFFFE switches 16-bit addressing off, 0xFFFF is broadcast).

Beacon budget
-------------
Every frame a bot hears crosses its serial line, so the receiving side is the
bottleneck. At ``baud`` the line carries ``baud / 10`` bytes/s (8N1): 5760 at 57600.
A received beacon is an RX frame of ``4`` (start, length, checksum) ``+ 5`` (type,
source, RSSI, options) ``+ 14`` (the message header) = 23 bytes, or 39 with a
:class:`~swarm.protocol.SwarmKey` (16 more bytes of counter and tag). So N other
senders beaconing at f Hz need ``N · f · 23 ≤ 5760 · headroom`` (about 250 frames/s at
headroom 1, 200 at the default 0.8; 118 with a key). The default period 0.05 s (20 Hz)
fills a 30-reading window in 1.5 s and fits ``N ≤ 10`` other senders unauthenticated or
``N ≤ 5`` authenticated; 0.02 s (50 Hz) fits only ``N ≤ 4`` unauthenticated: use
:func:`min_beacon_period_s` to pick a period for a given swarm (:func:`swarm_beacon_period_s`
is the default period, lengthened as the swarm needs: 0.075 s for 16 bots, 0.31 s for 64,
1.27 s for 256). The serial line is not
the only limit: the air is shared, and on the emulated medium 8 senders at 20 Hz lose
about 18 % of their beacons to collisions (``bench/radio.py``).

Guaranteed: a :class:`RadioConfig` that constructs has values the XBee Series 1 accepts
(anything else raises :class:`~swarm.errors.UsageError`). Not guaranteed: that a given
module's firmware implements every optional command (``PL``, ``EE``, ``KY``); the
radio reports a refused one as a :class:`~swarm.errors.LinkError` at start.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarm.actors.base import exponential_backoff_s
from swarm.errors import UsageError
from swarm.protocol.codec import HEADER_BYTES, TRAILER_BYTES
from swarm.protocol.xbee_host_at import AtSetting, at_settings
from swarm.protocol.xbee_host_values import (
    BeaconSender,
    FailReason,
    LinkStats,
    Outcome,
    RadioStats,
    SendFailed,
    Sent,
)

__all__ = [
    "DEFAULT_BEACON_PERIOD_S",
    "RX_FRAME_OVERHEAD_BYTES",
    "AtSetting",
    "BeaconSender",
    "FailReason",
    "LinkStats",
    "Outcome",
    "RadioConfig",
    "RadioStats",
    "SendFailed",
    "Sent",
    "at_settings",
    "beacon_rx_bytes",
    "max_beacon_senders",
    "min_beacon_period_s",
    "serial_bytes_per_s",
    "swarm_beacon_period_s",
]

DEFAULT_BEACON_PERIOD_S = 0.05
RX_FRAME_OVERHEAD_BYTES = 4 + 5
"""Start byte, length and checksum, plus the RX-16 fields (type, source, RSSI, options)."""

_MIN_CHANNEL, _MAX_CHANNEL = 0x0B, 0x1A
_MAX_MY = 0xFFFD


def serial_bytes_per_s(baud: int) -> float:
    """What an 8N1 serial line carries per second: 10 bit times per byte."""
    return baud / 10.0


def beacon_rx_bytes(authenticated: bool = False) -> int:
    """Serial bytes one received beacon (an empty-payload message) takes."""
    return RX_FRAME_OVERHEAD_BYTES + HEADER_BYTES + (TRAILER_BYTES if authenticated else 0)


def max_beacon_senders(
    beacon_period_s: float,
    *,
    baud: int = 57600,
    authenticated: bool = False,
    headroom: float = 0.8,
) -> int:
    """How many other senders at ``beacon_period_s`` one receiver's line can carry."""
    per_sender = beacon_rx_bytes(authenticated) / beacon_period_s
    return int(serial_bytes_per_s(baud) * headroom // per_sender)


def min_beacon_period_s(
    other_senders: int,
    *,
    baud: int = 57600,
    authenticated: bool = False,
    headroom: float = 0.8,
) -> float:
    """The shortest beacon period that keeps ``other_senders`` within the serial budget."""
    if other_senders < 0:
        raise UsageError(f"other_senders must be >= 0, got {other_senders}")
    budget = serial_bytes_per_s(baud) * headroom
    return other_senders * beacon_rx_bytes(authenticated) / budget


def swarm_beacon_period_s(bots: int, *, baud: int = 57600, authenticated: bool = False) -> float:
    """The beacon period for a swarm of ``bots``: the default, or longer if every other bot
    beaconing at it would overrun one receiver's serial budget (:func:`min_beacon_period_s`)."""
    if bots < 1:
        raise UsageError(f"a swarm has at least one bot, got {bots}")
    shortest = min_beacon_period_s(bots - 1, baud=baud, authenticated=authenticated)
    return max(DEFAULT_BEACON_PERIOD_S, shortest)


@dataclass(frozen=True, slots=True)
class RadioConfig:
    """A bot's radio settings. Times in seconds, rates in bytes per second."""

    address: int
    """The bot id (protocol address); the module's ``MY`` is ``mac_base + address``."""
    channel: int = 0x0E
    pan_id: int = 0x9999
    api_mode: int | None = None
    """1 or 2; None takes the port URL's ``api``. The radio sets ``AP`` if it differs."""
    power_level: int | None = None
    """``PL`` 0..4 (-10 to 0 dBm on Series 1); None leaves the module's setting."""
    aes_key: bytes | None = None
    """16 bytes: sets ``EE=1`` and ``KY``. None leaves ``EE`` as it is."""
    mac_base: int = 0
    beacon_period_s: float = DEFAULT_BEACON_PERIOD_S
    beacon_jitter: float = 0.1
    """Each beacon interval is ``beacon_period_s · (1 ± beacon_jitter)``, uniformly."""
    at_timeout_s: float = 1.0
    tx_status_timeout_s: float = 2.0
    """A frame whose TX status has not come back by then is reported failed."""
    max_in_flight: int = 8
    """Frames written and awaiting their TX status; more wait in the send queue."""
    send_queue_size: int = 64
    serial_budget_bytes_per_s: float | None = None
    """None: ``baud / 10`` of the port. A pty has no baud; tests may raise it."""
    serial_burst_bytes: int = 128
    reconnect_initial_s: float = 0.1
    reconnect_max_s: float = 5.0
    reconnect_factor: float = 2.0
    max_reconnect_attempts: int | None = None
    """Consecutive failed reconnections before the radio gives up; None: never."""
    verify_settings: bool = True
    write_to_flash: bool = False
    """Send ``WR`` after configuring (wears the module's flash; off by default)."""

    def __post_init__(self) -> None:
        _range("address", self.address, 0, _MAX_MY)
        _range("mac_base", self.mac_base, 0, _MAX_MY)
        if self.mac_base + self.address > _MAX_MY:
            raise UsageError(
                f"MY = mac_base + address = {self.mac_base + self.address:#x} exceeds {_MAX_MY:#x}"
            )
        _range("channel", self.channel, _MIN_CHANNEL, _MAX_CHANNEL)
        _range("pan_id", self.pan_id, 0, 0xFFFF)
        if self.api_mode is not None and self.api_mode not in (1, 2):
            raise UsageError(f"api_mode must be 1 or 2, got {self.api_mode!r}")
        if self.power_level is not None:
            _range("power_level", self.power_level, 0, 4)
        if self.aes_key is not None and (
            not isinstance(self.aes_key, bytes) or len(self.aes_key) != 16
        ):
            raise UsageError("aes_key must be exactly 16 bytes")
        for name in ("beacon_period_s", "at_timeout_s", "tx_status_timeout_s"):
            _positive(name, getattr(self, name))
        if not 0.0 <= self.beacon_jitter <= 0.5:
            raise UsageError(f"beacon_jitter must be within 0..0.5, got {self.beacon_jitter!r}")
        _range("max_in_flight", self.max_in_flight, 1, 128)
        _range("send_queue_size", self.send_queue_size, 1, 1 << 20)
        if self.serial_budget_bytes_per_s is not None:
            _positive("serial_budget_bytes_per_s", self.serial_budget_bytes_per_s)
        _range("serial_burst_bytes", self.serial_burst_bytes, 1, 1 << 20)
        if not 0 <= self.reconnect_initial_s <= self.reconnect_max_s:
            raise UsageError("need 0 <= reconnect_initial_s <= reconnect_max_s")
        if self.reconnect_factor < 1:
            raise UsageError("reconnect_factor must be >= 1")
        if self.max_reconnect_attempts is not None and self.max_reconnect_attempts < 0:
            raise UsageError("max_reconnect_attempts must be >= 0 or None")

    @property
    def my_address(self) -> int:
        """The module's 16-bit ``MY``."""
        return self.mac_base + self.address

    def mac_for(self, bot: int) -> int:
        """The 16-bit XBee address of bot ``bot`` (0xFFFF stays broadcast)."""
        return 0xFFFF if bot == 0xFFFF else self.mac_base + bot

    def backoff_s(self, failures: int) -> float:
        """The wait before reconnection attempt ``failures`` (1 = the first)."""
        return exponential_backoff_s(
            failures, self.reconnect_initial_s, self.reconnect_factor, self.reconnect_max_s
        )

    def budget_bytes_per_s(self, baud: int) -> float:
        if self.serial_budget_bytes_per_s is not None:
            return self.serial_budget_bytes_per_s
        return serial_bytes_per_s(baud)


def _range(name: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise UsageError(f"{name} must be an integer within {low:#x}..{high:#x}, got {value!r}")


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise UsageError(f"{name} must be > 0, got {value!r}")
