"""The hardware motor port: a Zumy's motors over LCM, as its ``zumy_lcm_node`` expects.

:class:`LcmMotorPort` implements :class:`swarm.motors.MotorPort`. It publishes
``fearing.base_cmd`` (a header with a per-port sequence number and the send time, the two
duties as float32) on ``<bot>/base_cmd`` and reads the battery from ``fearing.carrier_state``
on ``<bot>/carrier_state`` (docs/hardware.md §2.2). The LCM URL picks the transport:
``udpm://239.255.76.67:7667?ttl=1`` on a robot's network, ``memq://`` inside one process.

:meth:`LcmMotorPort.open` opens the LCM instance and, when an asyncio loop is running,
hooks it into the loop through the instance's file descriptor, so a ``carrier_state``
is taken as soon as it arrives. :meth:`LcmMotorPort.handle_pending` does the same by hand
(tests, or a caller without a loop).

Guaranteed: the contract of :mod:`swarm.motors` (tests/sim/test_motor_port.py runs it over
``memq://``); a transport that cannot be opened or fails to send is a
:class:`~swarm.errors.LinkError` naming the URL; a ``carrier_state`` that does not decode is
ignored (counted in :attr:`LcmMotorPort.bad_messages`). Not guaranteed: that the robot got a
command (UDP multicast has no acknowledgement; the motor actor re-sends its command every
refresh period for that reason), nor that the voltage is fresh.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

import lcm

from swarm.errors import LinkError, UsageError
from swarm.lcm_io import encode_duties, handle_pending
from swarm.lcmtypes.fearing import carrier_state
from swarm.motors import STOP, MotorCommand

__all__ = ["LcmMotorPort"]


class LcmMotorPort:
    """A :class:`swarm.motors.MotorPort` over LCM for robot ``bot``; see the module docstring."""

    def __init__(
        self, lc: lcm.LCM, bot: str, *, url: str = "", clock: Callable[[], float] = time.time
    ) -> None:
        if not bot:
            raise UsageError("an LCM motor port needs the robot's name")
        self._lc = lc
        self._bot = bot
        self._url = url or "lcm"
        self._clock = clock
        self._seq = 0
        self._last: MotorCommand | None = None
        self._stamp: tuple[int, float] | None = None
        self._closed = False
        self._voltage: float | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.bad_messages = 0
        """``carrier_state`` messages that did not decode."""
        self._subscription = lc.subscribe(f"{bot}/carrier_state", self._on_state)

    @classmethod
    def open(cls, url: str, bot: str) -> LcmMotorPort:
        """Open ``url`` and, under a running loop, serve it from the loop."""
        try:
            lc = lcm.LCM(url)
        except (OSError, RuntimeError) as exc:
            raise LinkError(f"{url}: cannot open LCM: {exc}") from exc
        port = cls(lc, bot, url=url)
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return port
        loop.add_reader(lc.fileno(), port.handle_pending)
        port._loop = loop
        return port

    @property
    def channel(self) -> str:
        """Where the commands go: ``<bot>/base_cmd``."""
        return f"{self._bot}/base_cmd"

    @property
    def last_command(self) -> MotorCommand | None:
        return self._last

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def last_stamp(self) -> tuple[int, float] | None:
        """``(header.seq, header.time)`` of the last command published (a log that
        records it can be matched with the robot's own log of what it heard)."""
        return self._stamp

    async def set_pwm(self, left: float, right: float) -> None:
        if self._closed:
            raise UsageError(f"motor port of robot {self._bot!r} is closed")
        self._send(MotorCommand(left, right))

    async def stop(self) -> None:
        if not self._closed:
            self._send(STOP)

    def battery_voltage(self) -> float | None:
        return self._voltage

    async def close(self) -> None:
        if self._closed:
            return
        try:
            self._send(STOP)
        finally:
            self._closed = True
            if self._loop is not None:
                self._loop.remove_reader(self._lc.fileno())
                self._loop = None
            self._lc.unsubscribe(self._subscription)

    def handle_pending(self) -> None:
        """Take every message LCM has ready, without waiting."""
        handle_pending(self._lc)

    def _send(self, command: MotorCommand) -> None:
        wire = command.on_the_wire()
        now_s = self._clock()
        try:
            self._lc.publish(self.channel, encode_duties(command, self._seq, now_s))
        except OSError as exc:
            raise LinkError(f"{self._url}: cannot publish {self.channel}: {exc}") from exc
        self._stamp = (self._seq, now_s)
        self._seq = (self._seq + 1) % 2**31
        self._last = wire

    def _on_state(self, channel: str, data: bytes) -> None:
        decoder: Any = carrier_state
        try:
            self._voltage = float(decoder.decode(data).battery_voltage)
        except ValueError:
            self.bad_messages += 1
