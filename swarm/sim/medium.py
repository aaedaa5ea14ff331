"""The shared 2.4 GHz air between emulated XBee Series 1 modules: MAC, collisions, faults.

Theory of operation
-------------------
Every emulated module (:class:`swarm.sim.emulator.XBeeEmulator`, or anything that is a
:class:`Radio`) attaches to one :class:`Medium` under a *node* index; node ``i`` is
entry ``i`` of the :class:`~swarm.sim.linkmodel.PositionSource` arrays. A module hands a
TX request to :meth:`Medium.send`, which runs the 802.15.4 MAC as the firmware does and
returns the TX status code:

1. **CSMA-CA** (unslotted): back off a random number of 320 µs periods in
   ``0 .. 2**BE - 1`` (BE starts at the module's ``RN``, 0 by default, so the first try
   has no backoff), then a 128 µs clear-channel assessment. The channel is busy if any
   transmission on the same ``CH`` reaches this node at or above its threshold
   (``CA``, −44 dBm by default). Busy: BE grows (up to 5) and it tries again; after
   5 busy assessments the send fails with status 2 (CCA failure). Clear: 192 µs
   turnaround, then the frame goes on the air.
2. **Air**: the link model is evaluated once for the whole attempt, to every node at
   once. The frame occupies the channel for ``0.544 + 0.032·B`` ms (docs/hardware.md §3, best case:
   17 bytes of PHY/MAC overhead plus B payload bytes at 250 kbit/s).
3. **Reception**, decided at the end of the frame, per node in node order. A node hears
   the frame if it listens on the same ``CH``, the model delivered it with an RSSI at
   or above the sensitivity (−92 dBm), the node was not transmitting itself during the
   frame (half duplex), and no overlapping transmission on that channel reached it above
   the sensitivity unless the frame was at least ``capture_db`` (6 dB) stronger than it.
   It then *accepts* the frame if the PAN matches (or the sender set the PAN-broadcast
   option), the destination is its ``MY`` or 0xFFFF, and its encryption settings match
   the sender's (both off, or both on with the same ``KY``). Faults (below) apply to
   accepted copies only. Each accepted copy is handed to :meth:`Radio.hear`.
4. **ACK and retries**: a unicast without the disable-ACK option (0x01), from a module
   in an ACK mac mode (``MM`` 0 or 2), is acknowledged by every accepting node: the
   sender then waits 192 µs + 352 µs (turnaround and the ACK) and reports 0. Without an
   ACK it waits 864 µs and retries, up to 3 times (4 attempts), each with its own CSMA.
   ``RR`` > 0 adds that many further rounds of 4 attempts, each after 200 ms plus up to
   48 ms of random delay. All exhausted: status 1 (no ACK). Broadcasts and unACKed
   unicasts are sent once and report 0 (or 2).

Faults (:class:`Fault`, :meth:`Medium.add_fault`) are rules matched per accepted copy by
sending and receiving node (``None`` matches any: per link, per module or everywhere),
applied with a probability and at most ``count`` times: ``LOSE`` (the receiver never
hears the frame, so it sends no ACK and a unicast is retried), ``LOSE_ACK`` (the frame
arrives but its ACK is lost, so the sender retries and the receiver hears it again),
``DUPLICATE`` (extra copies reach the module, bypassing its duplicate filter) and
``DELAY`` (the copy reaches the module that much later; the ACK is not delayed, so
later frames can overtake it). A rule with probability 1 and a count loses exactly the
frames a test chooses.

Guaranteed
----------
- Determinism: every random draw (backoffs, ``RR`` jitter, fault probabilities) comes
  from one ``random.Random(seed)`` the medium owns, and every event runs on the loop's
  clock, so with the virtual-time loop and a deterministic link model the same run
  gives the same receptions at the same times.
- A module never hears its own transmission; a module detached from the medium neither
  sends nor hears (delayed copies to it are discarded).
- Counters (:class:`MediumStats`) account for every evaluated copy.

Simplifications (not modelled)
------------------------------
- ACK frames take no airtime from other senders, never collide and are lost only by a
  ``LOSE_ACK`` fault; an ACK is assumed to reach the sender whenever the frame reached
  the receiver (reciprocal link).
- Interference is judged pairwise (the strongest single interferer against the capture
  margin), not by summing powers; the frame's fate is decided once, at its end, with
  the powers computed at the start of each transmission. Transmissions on other
  channels never interfere (the real adjacent-channel rejection is 23 dB).
- CCA is an instantaneous check at the end of the 128 µs window; the Digi-mode MAC
  header (``MM`` 0/3) does not lengthen the frame; no beacon/coordinator modes, no
  64-bit addressing (``MY`` 0xFFFE/0xFFFF never receives a unicast), no sleep.
"""

from __future__ import annotations

import asyncio
import enum
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swarm.errors import UsageError
from swarm.protocol.xbee import (
    BROADCAST_ADDRESS,
    RX_OPTION_ADDRESS_BROADCAST,
    RX_OPTION_PAN_BROADCAST,
    TX_OPTION_DISABLE_ACK,
    TX_OPTION_PAN_BROADCAST,
    TxStatusCode,
)
from swarm.sim.linkmodel import (
    FloatArray,
    LinkModel,
    LogDistanceModel,
    PositionSource,
)

__all__ = [
    "ACK_AIRTIME_S",
    "ACK_WAIT_S",
    "CCA_S",
    "TURNAROUND_S",
    "TX_POWER_DBM",
    "UNIT_BACKOFF_S",
    "Fault",
    "FaultKind",
    "Heard",
    "MacMode",
    "Medium",
    "MediumConfig",
    "MediumStats",
    "Radio",
    "RadioSettings",
    "frame_airtime_s",
]

BYTE_S = 32e-6
"""One byte at 250 kbit/s."""
UNIT_BACKOFF_S = 320e-6
CCA_S = 128e-6
TURNAROUND_S = 192e-6
ACK_AIRTIME_S = 352e-6
ACK_WAIT_S = 864e-6
_FRAME_OVERHEAD_BYTES = 17
_PRUNE_AFTER_S = 0.05

TX_POWER_DBM = (-10.0, -6.0, -4.0, -2.0, 0.0)
"""Transmit power of an XBee (not PRO) for ``PL`` 0..4."""


def frame_airtime_s(payload_bytes: int) -> float:
    """Time on air of one data frame: 0.544 ms + 0.032 ms per payload byte."""
    return (_FRAME_OVERHEAD_BYTES + payload_bytes) * BYTE_S


class MacMode(enum.IntEnum):
    """``MM``: Digi mode (with duplicate filtering) or plain 802.15.4, with or without ACKs."""

    DIGI = 0
    STANDARD_NO_ACK = 1
    STANDARD_ACK = 2
    DIGI_NO_ACK = 3

    @property
    def acks(self) -> bool:
        return self in (MacMode.DIGI, MacMode.STANDARD_ACK)

    @property
    def filters_duplicates(self) -> bool:
        return self in (MacMode.DIGI, MacMode.DIGI_NO_ACK)


@dataclass(frozen=True, slots=True)
class RadioSettings:
    """What the medium needs to know of a module's configuration."""

    address: int
    channel: int
    pan_id: int
    tx_power_dbm: float = 0.0
    cca_threshold_dbm: float = -44.0
    mac_mode: MacMode = MacMode.DIGI
    retries: int = 0
    backoff_exponent: int = 0
    encryption_key: bytes | None = None


@dataclass(frozen=True, slots=True)
class Heard:
    """One copy of a frame a module accepted, as the medium hands it over."""

    source: int
    """The sender's ``MY``."""
    rssi_dbm: int
    options: int
    """RX options byte: 0x02 address broadcast, 0x04 PAN broadcast."""
    data: bytes
    src_node: int
    mac_seq: int
    """The sender's MAC sequence number (the same for every retry of one send)."""
    duplicate: bool = False
    """A copy made by a ``DUPLICATE`` fault; it bypasses duplicate filtering."""


class Radio(Protocol):
    """A module as the medium sees it."""

    @property
    def node(self) -> int: ...

    @property
    def radio_settings(self) -> RadioSettings: ...

    def hear(self, heard: Heard) -> None: ...


class FaultKind(enum.Enum):
    LOSE = "lose"
    LOSE_ACK = "lose_ack"
    DUPLICATE = "duplicate"
    DELAY = "delay"


@dataclass(frozen=True, slots=True)
class Fault:
    """A fault rule; ``src``/``dst`` are node indices, ``None`` matches any node."""

    kind: FaultKind
    src: int | None = None
    dst: int | None = None
    probability: float = 1.0
    count: int | None = None
    """Apply at most this many times, then retire; ``None``: forever."""
    delay_s: float = 0.0
    """For ``DELAY``."""
    copies: int = 1
    """For ``DUPLICATE``: extra copies."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise UsageError(f"Fault.probability must be within 0..1, got {self.probability}")
        if self.count is not None and self.count < 1:
            raise UsageError("Fault.count must be >= 1 or None")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0) or self.copies < 1:
            raise UsageError("Fault needs delay_s >= 0 and copies >= 1")

    def matches(self, src: int, dst: int) -> bool:
        return (self.src is None or self.src == src) and (self.dst is None or self.dst == dst)


@dataclass(frozen=True, slots=True)
class MediumConfig:
    sensitivity_dbm: float = -92.0
    capture_db: float = 6.0
    max_csma_backoffs: int = 4
    max_backoff_exponent: int = 5
    mac_retries: int = 3
    rr_interval_s: float = 0.200
    rr_jitter_s: float = 0.048


@dataclass(frozen=True, slots=True)
class MediumStats:
    """Counters. Per copy and receiving node, each evaluated copy lands in exactly one of
    ``other_channel``, ``below_sensitivity``, ``half_duplex``, ``collided``, ``filtered``,
    ``fault_lost`` or ``accepted``."""

    sends: int
    transmissions: int
    cca_busy: int
    cca_failures: int
    other_channel: int
    below_sensitivity: int
    half_duplex: int
    collided: int
    filtered: int
    fault_lost: int
    accepted: int
    acks_lost: int
    duplicated: int
    delayed: int
    delivered: int
    """Copies handed to :meth:`Radio.hear` (duplicates included)."""


@dataclass(slots=True)
class _Air:
    """One frame on the air; per-node values as lists (read one node at a time)."""

    sender: int
    channel: int
    start_s: float
    end_s: float
    power_dbm: list[float]
    rssi_dbm: list[int]
    delivered: list[bool]


@dataclass(frozen=True, slots=True)
class _Frame:
    dest: int
    options: int
    data: bytes
    seq: int
    want_ack: bool


_COUNTERS = MediumStats.__slots__


class Medium:
    """The shared channel; see the module docstring."""

    def __init__(
        self,
        positions: PositionSource,
        link: LinkModel | None = None,
        *,
        seed: int = 0,
        config: MediumConfig | None = None,
        before_transmit: Callable[[float], None] | None = None,
    ) -> None:
        """``before_transmit(now_s)`` runs before positions are read (e.g. advance a world)."""
        self._positions = positions
        self._link: LinkModel = link if link is not None else LogDistanceModel()
        self._config = config or MediumConfig()
        self._before = before_transmit
        self._rng = random.Random(seed)
        self._radios: dict[int, Radio] = {}
        self._order: list[tuple[int, Radio]] = []  # the attached radios, in node order
        self._seq: dict[int, int] = {}
        self._air: list[_Air] = []
        self._faults: dict[int, Fault] = {}
        self._hits: dict[int, int] = {}
        self._next_fault = 1
        self._n: dict[str, int] = dict.fromkeys(_COUNTERS, 0)

    @property
    def config(self) -> MediumConfig:
        return self._config

    @property
    def rng(self) -> random.Random:
        """The medium's only source of randomness."""
        return self._rng

    @property
    def stats(self) -> MediumStats:
        return MediumStats(**self._n)

    # --- membership -------------------------------------------------------------

    def attach(self, radio: Radio) -> None:
        node = radio.node
        count = len(self._positions.positions())
        if not 0 <= node < count:
            raise UsageError(f"node {node} outside the position source's 0..{count - 1}")
        if self._radios.get(node, radio) is not radio:
            raise UsageError(f"node {node} already has a module attached")
        self._radios[node] = radio
        self._order = sorted(self._radios.items())

    def detach(self, radio: Radio) -> None:
        if self._radios.get(radio.node) is radio:
            del self._radios[radio.node]
            self._order = sorted(self._radios.items())

    def attached(self, node: int) -> bool:
        return node in self._radios

    # --- faults -----------------------------------------------------------------

    def add_fault(self, fault: Fault) -> int:
        """Install ``fault``; returns a handle for :meth:`remove_fault` and :meth:`fault_hits`."""
        handle = self._next_fault
        self._next_fault += 1
        self._faults[handle] = fault
        self._hits[handle] = 0
        return handle

    def remove_fault(self, handle: int) -> None:
        self._faults.pop(handle, None)

    def clear_faults(self) -> None:
        self._faults.clear()

    def fault_hits(self, handle: int) -> int:
        """How many copies the fault has applied to so far."""
        return self._hits.get(handle, 0)

    # --- MAC --------------------------------------------------------------------

    async def send(self, radio: Radio, dest: int, options: int, data: bytes) -> TxStatusCode:
        """Send one TX request from ``radio``: CSMA, air, ACK and retries; the TX status."""
        if self._radios.get(radio.node) is not radio:
            raise UsageError(f"node {radio.node} is not attached to this medium")
        cfg = self._config
        s = radio.radio_settings
        self._n["sends"] += 1
        seq = self._seq[radio.node] = (self._seq.get(radio.node, -1) + 1) & 0xFF
        broadcast = dest == BROADCAST_ADDRESS
        want_ack = not broadcast and not options & TX_OPTION_DISABLE_ACK and s.mac_mode.acks
        frame = _Frame(dest, options, bytes(data), seq, want_ack)
        rounds = 1 + (s.retries if want_ack else 0)
        attempts = 1 + cfg.mac_retries if want_ack else 1
        for r in range(rounds):
            if r:
                await asyncio.sleep(cfg.rr_interval_s + self._rng.uniform(0.0, cfg.rr_jitter_s))
            for _ in range(attempts):
                if not await self._csma(radio):
                    return TxStatusCode.CCA_FAILURE
                acked = await self._transmit(radio, frame)
                if not want_ack:
                    return TxStatusCode.SUCCESS
                if acked:
                    await asyncio.sleep(TURNAROUND_S + ACK_AIRTIME_S)
                    return TxStatusCode.SUCCESS
                await asyncio.sleep(ACK_WAIT_S)
        return TxStatusCode.NO_ACK

    async def _csma(self, radio: Radio) -> bool:
        cfg = self._config
        be = radio.radio_settings.backoff_exponent
        for _ in range(cfg.max_csma_backoffs + 1):
            periods = self._rng.randrange(1 << be) if be else 0
            await asyncio.sleep(periods * UNIT_BACKOFF_S + CCA_S)
            if self._clear(radio):
                await asyncio.sleep(TURNAROUND_S)
                return True
            self._n["cca_busy"] += 1
            be = min(be + 1, cfg.max_backoff_exponent)
        self._n["cca_failures"] += 1
        return False

    def _clear(self, radio: Radio) -> bool:
        now = asyncio.get_running_loop().time()
        s = radio.radio_settings
        node = radio.node
        for air in self._air:
            if air.sender == node or air.channel != s.channel:
                continue
            if air.start_s <= now < air.end_s and air.power_dbm[node] >= s.cca_threshold_dbm:
                return False
        return True

    async def _transmit(self, radio: Radio, frame: _Frame) -> bool:
        """One attempt on the air; True if some addressed node accepted it and ACKed."""
        now = asyncio.get_running_loop().time()
        if self._before is not None:
            self._before(now)
        s = radio.radio_settings
        src = self._positions
        rec = self._link.receive(
            now, radio.node, src.positions(), src.headings(), src.moving(),
            s.channel, s.tx_power_dbm,
        )  # fmt: skip
        air = _Air(
            radio.node,
            s.channel,
            now,
            now + frame_airtime_s(len(frame.data)),
            _power_list(rec.power_dbm),
            np.asarray(rec.rssi_dbm, dtype=np.int64).tolist(),
            np.asarray(rec.delivered, dtype=np.bool_).tolist(),
        )
        self._air.append(air)
        self._n["transmissions"] += 1
        await asyncio.sleep(air.end_s - now)
        try:
            return self._conclude(air, s, frame)
        finally:
            self._prune(air.end_s)

    def _prune(self, now: float) -> None:
        self._air = [a for a in self._air if a.end_s >= now - _PRUNE_AFTER_S]

    def _conclude(self, air: _Air, s: RadioSettings, frame: _Frame) -> bool:
        overlapping = [
            g
            for g in self._air
            if g is not air
            and g.channel == air.channel
            and g.start_s < air.end_s
            and g.end_s > air.start_s
        ]
        rx_options = (RX_OPTION_ADDRESS_BROADCAST if frame.dest == BROADCAST_ADDRESS else 0) | (
            RX_OPTION_PAN_BROADCAST if frame.options & TX_OPTION_PAN_BROADCAST else 0
        )
        acked = False
        heard_by = self._physically_heard(air, overlapping)
        for node, radio in self._order:
            if not heard_by[node]:
                continue
            rs = radio.radio_settings
            if not _accepts(rs, s, frame):
                self._n["filtered"] += 1
                continue
            lose, lose_ack, extra, delay_s = self._faults_for(air.sender, node)
            if lose:
                self._n["fault_lost"] += 1
                continue
            self._n["accepted"] += 1
            if frame.want_ack:
                if lose_ack:
                    self._n["acks_lost"] += 1
                else:
                    acked = True
            heard = Heard(
                s.address, air.rssi_dbm[node], rx_options, frame.data, air.sender, frame.seq
            )
            self._deliver(radio, heard, delay_s)
            if extra:
                self._n["duplicated"] += extra
                duplicate = _as_duplicate(heard)
                for _ in range(extra):
                    self._deliver(radio, duplicate, delay_s)
        return acked

    def _physically_heard(self, air: _Air, overlapping: list[_Air]) -> list[bool]:
        """Per node: an attached module on the channel that physically heard the frame.

        Counts every other attached node in exactly one of ``other_channel``,
        ``below_sensitivity``, ``half_duplex`` and ``collided``, or none if it heard.
        """
        sens = self._config.sensitivity_dbm
        capture = self._config.capture_db
        talking = {g.sender for g in overlapping}
        delivered, rssi, mine = air.delivered, air.rssi_dbm, air.power_dbm
        heard = [False] * len(delivered)
        n = self._n
        for node, radio in self._order:
            if node == air.sender:
                continue
            if radio.radio_settings.channel != air.channel:
                n["other_channel"] += 1
            elif not delivered[node] or rssi[node] < sens:
                n["below_sensitivity"] += 1
            elif node in talking:
                n["half_duplex"] += 1
            elif any(
                g.power_dbm[node] >= sens and mine[node] - g.power_dbm[node] < capture
                for g in overlapping
            ):
                n["collided"] += 1
            else:
                heard[node] = True
        return heard

    def _faults_for(self, src: int, dst: int) -> tuple[bool, bool, int, float]:
        if not self._faults:
            return _NO_FAULT
        lose = lose_ack = False
        extra = 0
        delay_s = 0.0
        for handle, fault in list(self._faults.items()):
            if not fault.matches(src, dst):
                continue
            if fault.probability < 1.0 and self._rng.random() >= fault.probability:
                continue
            self._hits[handle] += 1
            if fault.count is not None and self._hits[handle] >= fault.count:
                del self._faults[handle]
            if fault.kind is FaultKind.LOSE:
                return True, False, 0, 0.0
            if fault.kind is FaultKind.LOSE_ACK:
                lose_ack = True
            elif fault.kind is FaultKind.DUPLICATE:
                extra += fault.copies
            else:
                delay_s += fault.delay_s
        return lose, lose_ack, extra, delay_s

    def _deliver(self, radio: Radio, heard: Heard, delay_s: float) -> None:
        if delay_s <= 0:
            self._n["delivered"] += 1
            radio.hear(heard)
            return
        self._n["delayed"] += 1
        asyncio.get_running_loop().call_later(delay_s, self._deliver_late, radio, heard)

    def _deliver_late(self, radio: Radio, heard: Heard) -> None:
        if self._radios.get(radio.node) is radio:
            self._n["delivered"] += 1
            radio.hear(heard)


_NO_FAULT = (False, False, 0, 0.0)


def _power_list(power_dbm: FloatArray) -> list[float]:
    """Received powers as a list, with NaN (the transmitter) as -inf and ±inf as the
    largest finite values, like ``np.nan_to_num(power, nan=-inf)``."""
    out: list[float] = np.asarray(power_dbm, dtype=np.float64).tolist()
    for i, value in enumerate(out):
        if value != value:
            out[i] = -math.inf
        elif value in (math.inf, -math.inf):
            out[i] = math.copysign(_MAX_FLOAT, value)
    return out


_MAX_FLOAT = float(np.finfo(np.float64).max)


def _as_duplicate(heard: Heard) -> Heard:
    return Heard(
        heard.source, heard.rssi_dbm, heard.options, heard.data, heard.src_node, heard.mac_seq, True
    )


def _accepts(rx: RadioSettings, tx: RadioSettings, frame: _Frame) -> bool:
    if rx.pan_id != tx.pan_id and not frame.options & TX_OPTION_PAN_BROADCAST:
        return False
    if frame.dest != BROADCAST_ADDRESS and (frame.dest != rx.address or rx.address >= 0xFFFE):
        return False
    return rx.encryption_key == tx.encryption_key
