"""The ``frames`` radio fidelity: a bot's radio as frames on the shared medium, without bytes.

Theory of operation
-------------------
A :class:`FrameRadio` is a :class:`~swarm.actors.radio_link.RadioLink` (and an actor) for
a bot of a :class:`~swarm.sim.simworld.SimWorld` built at ``frames`` fidelity
(``frames://ROBOT``). It takes the place of three things of the ``bytes`` fidelity,
the radio actor, the serial pipe and the emulated XBee, and keeps what they do to
frames, from the same parameters:

- **Send.** ``send`` queues a message (``send_queue_size``, else ``QUEUE_FULL``); at
  most ``max_in_flight`` TX requests await their status; queued messages go before a
  due beacon, as in :mod:`swarm.protocol.xbee_host_tx`. Each request crosses the host's
  serial line (:class:`~swarm.sim.serial_line.Line`, ``baud / 10`` bytes/s), waits in
  the module's 202-byte input buffer (dropped if it does not fit, so its status never
  comes), and the module sends requests one at a time through the **same**
  :meth:`Medium.send <swarm.sim.medium.Medium.send>` as an emulated module: CSMA-CA,
  airtime, collisions and capture, MAC ACKs and retries, ``RR``. Its TX status crosses
  the module's output line (:class:`~swarm.sim.serial_line.BufferedLine`) back and
  ends the request in one outcome (``Sent``, ``NO_ACK``, ``CCA_FAILURE``;
  ``STATUS_TIMEOUT`` if the request or its status was dropped).
- **Beacons**, by the host core's own :class:`~swarm.protocol.xbee_host_tx.BeaconSchedule`:
  the first at once, then every ``beacon_period_s · (1 ± beacon_jitter)`` (drawn from the
  same per-bot seed as the radio actor's), a tick skipped while the last beacon is
  unwritten, a stop at the next tick, no burst after a stall; TX statuses mean what they
  mean to the core (:func:`~swarm.protocol.xbee_host_tx.status_outcome`).
- **Receive.** The medium hands each accepted copy to :meth:`FrameRadio.hear`, in node
  order, at the end of the frame. The module's duplicate filter (``MM`` 0 and 3) runs,
  the RX packet (9 bytes + the data) queues on the module's output line behind what is
  already there, and a saturated line drops it. When its last byte has arrived, the
  message is decoded (with the bot's key, as the radio actor decodes it), its RSSI goes
  to the sampler and an application message to the receiver.

**One step per transmission.** The radios of one world share a :class:`FrameAir`: every
copy of one transmission whose line was idle arrives at the same instant, so the air
delivers them together, from one loop timer, decoding the shared data once when no key
is set. A transmission costs one channel evaluation for all receivers (the medium's),
one timer and one loop over its receivers.

Guaranteed
----------
- Everything above the :class:`~swarm.actors.radio_link.RadioLink` seam (protocol
  actor, sampler, beacon controller, behaviour) runs unchanged.
- Every message given to ``send`` ends in exactly one outcome, published to
  ``outcomes`` (beacons are counted, not published); ``STOPPED`` for what a stop cuts
  short, ``LINK_DOWN`` when sent while stopped.
- Deterministic on the virtual-time loop: the only randomness is the beacon jitter
  (seeded by the address) and the medium's.
- The medium's counters (:class:`~swarm.sim.medium.MediumStats`) mean what they mean at
  ``bytes`` fidelity; the module's line drops are in :attr:`FrameRadio.module_stats`.

Not guaranteed (deviations from ``bytes``)
------------------------------------------
- No AT set-up: the module starts configured, at once (``MY``, ``CH``, ``ID``, ``PL``,
  ``EE``/``KY`` from the :class:`~swarm.actors.radio_config.RadioConfig`, the rest from
  the world's module configuration). No reconnection: the link never drops.
- The host's writes are paced at ``baud / 10`` without the radio actor's burst
  allowance; AT frames never share the lines.
- A TX status that arrives after its timeout ends the request as ``STATUS_TIMEOUT``
  when it arrives, not at the deadline.
- ``frame_errors()`` is always 0: frames on the medium are never corrupted.
"""

from __future__ import annotations

import asyncio
import dataclasses
import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from swarm.actors.base import MailboxClosed
from swarm.actors.radio import BeaconControl
from swarm.actors.radio_config import RadioConfig
from swarm.actors.radio_link import RssiSink
from swarm.actors.sampler import RssiObservation
from swarm.errors import LocalProtocolError
from swarm.protocol.codec import SwarmKey, encode
from swarm.protocol.message import Kind, Message
from swarm.protocol.xbee_frames import TxRequest16, encode_frame
from swarm.protocol.xbee_host_rx import decode_rx_data
from swarm.protocol.xbee_host_tx import BeaconSchedule, status_outcome
from swarm.protocol.xbee_host_values import (
    FailReason,
    Outcome,
    SendFailed,
)
from swarm.sim.emulator import SERIAL_BUFFER_BYTES, ModuleConfig
from swarm.sim.medium import Heard, MacMode, Medium, RadioSettings
from swarm.sim.serial_line import BufferedLine, Line
from swarm.sim.sim_radio import SimulatedRadio

__all__ = ["FrameAir", "FrameModuleStats", "FrameRadio", "configured_module"]

RX_FRAME_BYTES = 9
"""Unescaped bytes of an RX-16 frame around its data (and of a TX-16 request)."""
TX_STATUS_BYTES = 7


def configured_module(base: ModuleConfig, config: RadioConfig) -> ModuleConfig:
    """The module ``base`` after a radio actor's set-up for ``config``."""
    changes: dict[str, object] = {
        "address": config.my_address,
        "channel": config.channel,
        "pan_id": config.pan_id,
    }
    if config.api_mode is not None:
        changes["api_mode"] = config.api_mode
    if config.power_level is not None:
        changes["power_level"] = config.power_level
    if config.aes_key is not None:
        changes["encryption"] = 1
        changes["key"] = config.aes_key
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


class FrameAir:
    """What the frame radios of one world share: the medium and one delivery per instant."""

    def __init__(self, medium: Medium) -> None:
        self.medium = medium
        self._due: dict[float, list[tuple[Callable[[Heard, float], None], Heard]]] = {}
        self._last_data: bytes | None = None
        self._last_message: Message | None = None

    def deliver_at(self, when: float, arrive: Callable[[Heard, float], None], heard: Heard) -> None:
        """Call ``arrive(heard, when)`` at loop time ``when``, with every other arrival then."""
        batch = self._due.get(when)
        if batch is None:
            batch = self._due[when] = []
            asyncio.get_running_loop().call_at(when, self._fire, when)
        batch.append((arrive, heard))

    def _fire(self, when: float) -> None:
        for arrive, heard in self._due.pop(when):
            arrive(heard, when)

    def decoded(self, data: bytes) -> Message | None:
        """The message of an unauthenticated copy decoded just before, if ``data`` is its."""
        return self._last_message if data is self._last_data else None

    def remember(self, data: bytes, message: Message) -> None:
        self._last_data, self._last_message = data, message


@dataclass(slots=True)
class FrameModuleStats:
    """What the modelled module did to frames (the emulator's counters of the same name)."""

    tx_requests: int = 0
    tx_dropped: int = 0
    rx_packets: int = 0
    duplicates_filtered: int = 0
    serial_out_dropped: int = 0


@dataclass(slots=True)
class _Request:
    message: Message
    beacon: bool
    deadline: float = 0.0


@dataclass(frozen=True, slots=True)
class _TxRequest:
    arrive_s: float
    frame_id: int
    dest: int
    data: bytes
    cost: int


class FrameRadio(SimulatedRadio):
    """A bot's radio at ``frames`` fidelity; see the module docstring."""

    def __init__(
        self,
        config: RadioConfig,
        air: FrameAir,
        node: int,
        module: ModuleConfig,
        *,
        sampler: RssiSink | None = None,
        key: SwarmKey | None = None,
        epoch: int = 0,
        name: str | None = None,
        label: str = "",
    ) -> None:
        super().__init__(config, epoch=epoch, name=name)
        self._air = air
        self._medium = air.medium
        self._node = node
        self._module = configured_module(module, config)
        self._settings: RadioSettings = self._module.radio_settings
        self._escaped = self._module.api_mode == 2
        self._filters_duplicates = MacMode(self._module.mac_mode).filters_duplicates
        self.sampler = sampler
        self.key = key
        self._label = label or str(node)
        rate = config.budget_bytes_per_s(self._module.baud)
        self._line_in = Line(rate)
        self._line_out = BufferedLine(rate, SERIAL_BUFFER_BYTES)
        self.module_stats = FrameModuleStats()
        self._rng = random.Random(f"beacons:{config.address}")
        # host side
        self._queue: deque[_Request] = deque()
        self._in_flight: dict[int, _Request] = {}
        self._next_id = 1
        self._schedule = BeaconSchedule(config, self._stats, self._rng.random)
        self._beacon_timer: asyncio.TimerHandle | None = None
        # module side
        self._pending: deque[_TxRequest] = deque()
        self._pending_ready = asyncio.Event()
        self._di: deque[_TxRequest] = deque()
        self._di_bytes = 0
        self._last_seq: dict[int, int] = {}
        self._loop: asyncio.AbstractEventLoop | None = None

    # ------------------------------------------------------------- the medium's Radio

    @property
    def node(self) -> int:
        return self._node

    @property
    def radio_settings(self) -> RadioSettings:
        return self._settings

    def hear(self, heard: Heard) -> None:
        """A copy from the air (called by the medium at the frame's end)."""
        if self._filters_duplicates and not heard.duplicate:
            if self._last_seq.get(heard.src_node) == heard.mac_seq:
                self.module_stats.duplicates_filtered += 1
                return
            self._last_seq[heard.src_node] = heard.mac_seq
        self.module_stats.rx_packets += 1
        loop = self._loop
        assert loop is not None  # attached to the medium only while running
        done = self._line_out.offer(loop.time(), RX_FRAME_BYTES + len(heard.data))
        if done is None:
            self.module_stats.serial_out_dropped += 1
            return
        self._air.deliver_at(done, self._arrive, heard)

    # ------------------------------------------------------------- RadioLink

    @property
    def port(self) -> str:
        return f"frames://{self._label}"

    @property
    def firmware_version(self) -> int | None:
        return self._module.firmware_version if self._up else None

    @property
    def beaconing(self) -> bool:
        return self._schedule.wanted

    def send(self, message: Message) -> None:
        self._refuse_foreign(message)
        now = asyncio.get_running_loop().time()
        request = _Request(message, beacon=False)
        if not self._up:
            self._finish(request, SendFailed(message, FailReason.LINK_DOWN, now))
        elif len(self._queue) >= self._config.send_queue_size:
            self._finish(request, SendFailed(message, FailReason.QUEUE_FULL, now))
        else:
            self._queue.append(request)
            self._write(now)

    # ------------------------------------------------------------- lifecycle

    async def on_start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._medium.attach(self)
        self._up = True

    async def on_stop(self) -> None:
        self._up = False
        self._medium.detach(self)
        if self._beacon_timer is not None:
            self._beacon_timer.cancel()
            self._beacon_timer = None
        self._schedule.end()
        now = asyncio.get_running_loop().time()
        ended = list(self._in_flight.values()) + list(self._queue)
        self._in_flight.clear()
        self._queue.clear()
        self._pending.clear()
        self._di.clear()
        self._di_bytes = 0
        for request in ended:
            self._finish(request, SendFailed(request.message, FailReason.STOPPED, now))

    async def serve(self) -> None:
        async with asyncio.TaskGroup() as group:
            module = group.create_task(self._module_radio(), name=f"{self.name}:module")
            try:
                while True:
                    try:
                        control = await self.inbox.get()
                    except MailboxClosed:
                        return
                    self._beacon_control(control)
            finally:
                module.cancel()

    # ------------------------------------------------------------- host side

    def _write(self, now: float) -> None:
        """Write queued messages, then a due beacon, while fewer than ``max_in_flight`` wait."""
        while len(self._in_flight) < self._config.max_in_flight:
            if self._queue:
                request = self._queue.popleft()
            elif (seq := self._schedule.take()) is not None:
                request = _Request(self._beacon_message(seq), beacon=True)
            else:
                return
            self._write_one(request, now)

    def _write_one(self, request: _Request, now: float) -> None:
        message = request.message
        dest = self._config.mac_for(message.dst)
        try:
            data = encode(message, self.key)
            frame_id = self._allocate_id()
        except LocalProtocolError as exc:
            self._finish(request, SendFailed(message, FailReason.ENCODE_ERROR, now, str(exc)))
            return
        cost = RX_FRAME_BYTES + len(data)
        wire = cost
        if self._escaped:
            wire = len(encode_frame(TxRequest16(frame_id, dest, 0, data), escaped=True))
        request.deadline = now + self._config.tx_status_timeout_s
        self._in_flight[frame_id] = request
        self._stats.link(message.dst).written += 1
        self._stats.frames_written += 1
        self._stats.bytes_written += wire
        if request.beacon:
            self._stats.beacons_sent += 1
        arrive = self._line_in.offer(now, wire)
        self._pending.append(_TxRequest(arrive, frame_id, dest, data, cost))
        self._pending_ready.set()

    def _allocate_id(self) -> int:
        for _ in range(255):
            frame_id = self._next_id
            self._next_id = frame_id % 255 + 1
            if frame_id not in self._in_flight:
                return frame_id
        raise LocalProtocolError("all 255 XBee frame ids are in use")

    def _on_status(self, frame_id: int, status: int) -> None:
        now = asyncio.get_running_loop().time()
        request = self._in_flight.pop(frame_id, None)
        if request is None:
            self._stats.unmatched_status += 1
            return
        outcome: Outcome
        if now > request.deadline:
            outcome = SendFailed(request.message, FailReason.STATUS_TIMEOUT, now)
        else:
            outcome = status_outcome(request.message, frame_id, status, now)
        self._finish(request, outcome)
        self._write(now)

    def _expire(self, frame_id: int, request: _Request) -> None:
        """The request's status will never come (dropped on a line): it times out."""
        if self._in_flight.get(frame_id) is not request:
            return
        del self._in_flight[frame_id]
        now = asyncio.get_running_loop().time()
        self._finish(request, SendFailed(request.message, FailReason.STATUS_TIMEOUT, now))
        self._write(now)

    def _finish(self, request: _Request, outcome: Outcome) -> None:
        self._stats.link(request.message.dst).record(outcome)
        if not request.beacon:
            self.outcomes.publish_nowait(outcome)

    def _arrive(self, heard: Heard, now: float) -> None:
        """An RX packet's last byte reached the host: decode, RSSI to the sampler, deliver."""
        if not self._up:
            return
        stats = self._stats
        stats.frames_received += 1
        message = None if self.key is not None else self._air.decoded(heard.data)
        if message is None:
            message = decode_rx_data(heard.data, heard.source, self.key, self._config, stats)
            if message is None:
                return
            if self.key is None:
                self._air.remember(heard.data, message)
        else:
            stats.rx_packets += 1
            if heard.source != self._config.mac_for(message.src):
                stats.source_mismatch += 1
                return
        if self.sampler is not None:
            rssi = max(-255, min(0, heard.rssi_dbm))
            self.sampler.offer(RssiObservation(message.src, rssi, now, self._config.channel))
        if message.kind is Kind.BEACON:
            self._heard_beacon(message)
        else:
            self._deliver(message)

    # ------------------------------------------------------------- beacons

    def _beacon_control(self, control: BeaconControl) -> None:
        """A beacon switch, as the host core takes it (:class:`BeaconSchedule`)."""
        schedule = self._schedule
        if not control.on:
            schedule.wanted = False  # takes effect at the next tick
            return
        schedule.set_period(control.period_s)
        schedule.wanted = True
        if schedule.deadline is None:
            schedule.begin(asyncio.get_running_loop().time())
            self._after_tick()

    def _beacon_tick(self) -> None:
        self._beacon_timer = None
        if not self._up:
            self._schedule.end()
            return
        self._schedule.tick(asyncio.get_running_loop().time())
        self._after_tick()

    def _after_tick(self) -> None:
        """Write a beacon that fell due, and arm the timer for the schedule's next tick."""
        loop = asyncio.get_running_loop()
        if self._schedule.due:
            self._write(loop.time())
        deadline = self._schedule.deadline
        if deadline is not None:
            self._beacon_timer = loop.call_at(deadline, self._beacon_tick)

    # ------------------------------------------------------------- module side

    async def _module_radio(self) -> None:
        """The module's radio: TX requests one at a time, through the medium."""
        loop = asyncio.get_running_loop()
        pending = self._pending
        while True:
            if not pending and not self._di:
                self._pending_ready.clear()
                await self._pending_ready.wait()
                continue
            now = loop.time()
            if not self._di and pending[0].arrive_s > now:
                await asyncio.sleep(pending[0].arrive_s - now)
                continue
            self._admit(now)
            if not self._di:
                continue
            request = self._di.popleft()
            self._di_bytes -= request.cost
            status = await self._medium.send(self, request.dest, 0, request.data)
            self._emit_status(request.frame_id, status)

    def _admit(self, now: float) -> None:
        """TX requests that have arrived enter the input buffer, in order, if they fit."""
        pending = self._pending
        while pending and pending[0].arrive_s <= now:
            request = pending.popleft()
            self.module_stats.tx_requests += 1
            if self._di_bytes + request.cost > SERIAL_BUFFER_BYTES:
                self.module_stats.tx_dropped += 1
                self._expire_later(request.frame_id)
                continue
            self._di.append(request)
            self._di_bytes += request.cost

    def _emit_status(self, frame_id: int, status: int) -> None:
        now = asyncio.get_running_loop().time()
        done = self._line_out.offer(now, TX_STATUS_BYTES)
        if done is None:
            self.module_stats.serial_out_dropped += 1
            self._expire_later(frame_id)
            return
        asyncio.get_running_loop().call_at(done, self._on_status, frame_id, status)

    def _expire_later(self, frame_id: int) -> None:
        request = self._in_flight.get(frame_id)
        if request is not None:
            asyncio.get_running_loop().call_at(request.deadline, self._expire, frame_id, request)
