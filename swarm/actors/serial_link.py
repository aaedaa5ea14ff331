"""Open a port URL as a :class:`~swarm.transport.ByteStream`.

:data:`PORT_SCHEMES` is the one registry of radio port schemes, each a small opener:

- ``serial://PATH?baud=B&api=N`` (or a bare ``/dev/...`` path) opens a serial device, or an
  emulator's pty, with pyserial-asyncio, exclusively (``flock``), at ``baud`` 8N1.
- ``emulated://NAME`` is resolved by a *resolver* the caller passes in (the simulator
  knows its modules; there is no registry of modules): a callable taking the parsed
  :class:`~swarm.transport.PortSpec` and returning a ``ByteStream`` or an awaitable of one.
- ``loop://`` is pyserial's loop-back handler (``serial.serial_for_url``): every byte
  written comes back to the reader, in order. A radio on it hears its own frames, so its
  first AT command is never answered: a wiring check for everything above the port.
- ``spy://PATH?file=LOG`` is pyserial's spy handler around the serial device ``PATH``
  (pyserial-asyncio, as ``serial://``): the traffic both ways is written to ``LOG`` as a
  hex dump (to stderr without ``file``; pyserial's ``raw``, ``color`` and ``all`` keys work).

Guaranteed:

- Every failure is a :class:`~swarm.errors.LinkError` naming the port, with the cause
  chained: a missing device ("no such device"), permission denied, a port already in
  use, a device that is not a serial port, and, once open, a port that vanishes
  (unplugged, the pty's other side closed: the next ``read``/``write`` raises). A bad
  URL (an unknown scheme: the message lists :data:`PORT_SCHEMES`), or ``emulated://``
  without a resolver, is a :class:`~swarm.errors.ConfigError`.
- :class:`SerialStream` keeps the ``ByteStream`` contract: ``read`` returns at least one
  byte or raises ``LinkError``; after ``close`` both raise ``LinkError``.
- Opening is done fresh on every call, so a radio can reconnect by calling
  :meth:`PortOpener.open` again.

:class:`TokenBucket` paces writes to what the line carries (``baud / 10`` bytes/s), on the
loop's clock, so it works in virtual time too.

Not guaranteed: ``write`` returning means the bytes are in the OS buffer, not on the
wire; a pty has no baud rate (the radio's token bucket paces writes instead); a
read cancelled while waiting loses nothing, but bytes read by pyserial after
``close`` are discarded. ``loop://`` holds at most 4096 unread bytes (pyserial's queue): a
write beyond that is a ``LinkError``, not a wait. pyserial keeps a ``spy://`` log file open
until the port object is collected.
"""

from __future__ import annotations

import asyncio
import errno
import inspect
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlencode

import serial
import serial_asyncio

from swarm.errors import ConfigError, LinkError, UsageError
from swarm.transport import ByteStream, PortSpec, parse_port_url

__all__ = [
    "PORT_SCHEMES",
    "LoopStream",
    "PortOpener",
    "PortScheme",
    "Resolver",
    "SerialStream",
    "TokenBucket",
    "open_port",
    "port_opener",
]

Resolver = Callable[[PortSpec], ByteStream | Awaitable[ByteStream]]
"""Turns ``emulated://NAME`` into the host end of that emulated module's cable."""

_READ_CHUNK = 4096
_TOKEN_EPSILON = 1e-6
_REASONS = {
    errno.ENOENT: "no such device",
    errno.ENODEV: "no such device",
    errno.ENXIO: "no such device",
    errno.EACCES: "permission denied (is the user in the 'dialout' group?)",
    errno.EPERM: "permission denied (is the user in the 'dialout' group?)",
    errno.EBUSY: "port is in use by another program",
    errno.EAGAIN: "port is in use by another program",
    errno.ENOTTY: "not a serial port",
    errno.EINVAL: "not a serial port",
}


class SerialStream:
    """A pyserial-asyncio connection as a :class:`~swarm.transport.ByteStream`."""

    def __init__(self, name: str, reader: asyncio.StreamReader, writer: Any) -> None:
        self._name = name
        self._reader = reader
        self._writer = writer
        self._closed = False

    @property
    def name(self) -> str:
        return self._name

    def __repr__(self) -> str:
        return f"<SerialStream {self._name} {'closed' if self._closed else 'open'}>"

    async def read(self) -> bytes:
        if self._closed:
            raise LinkError(f"serial port {self._name}: closed")
        try:
            data = await self._reader.read(_READ_CHUNK)
        except OSError as exc:  # serial.SerialException is an OSError
            raise LinkError(f"serial port {self._name} vanished (unplugged?): {exc}") from exc
        if not data:
            raise LinkError(f"serial port {self._name}: closed (end of file)")
        return data

    async def write(self, data: bytes) -> None:
        if self._closed:
            raise LinkError(f"serial port {self._name}: closed")
        if self._writer.transport.is_closing():
            raise LinkError(f"serial port {self._name} vanished (unplugged?)")
        try:
            self._writer.write(data)
            await self._writer.drain()
        except OSError as exc:
            raise LinkError(f"serial port {self._name} vanished (unplugged?): {exc}") from exc

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
            await self._writer.wait_closed()
        except OSError:
            pass  # already gone: closing it is all we wanted


class TokenBucket:
    """Serial pacing on the loop clock: ``rate`` bytes/s, bursts of ``burst`` bytes.

    A frame may take the balance negative (it is never split); the next waits until
    the balance is back at zero, so the long-run rate never exceeds ``rate``.
    """

    def __init__(self, rate: float, burst: float, clock: Callable[[], float]) -> None:
        self.rate = rate
        self.burst = burst
        self._clock = clock
        self._tokens = burst
        self._t = clock()

    def _refill(self) -> None:
        now = self._clock()
        self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate)
        self._t = now

    def delay(self) -> float:
        """Seconds until the next frame may start (0 if now)."""
        self._refill()
        if self._tokens >= -_TOKEN_EPSILON:  # rounding must not leave a 1e-17 s sleep
            return 0.0
        return -self._tokens / self.rate

    def spend(self, count: int) -> None:
        self._refill()
        self._tokens -= count


@dataclass(frozen=True, slots=True)
class PortOpener:
    """A parsed port URL and how to resolve it; :meth:`open` makes a fresh stream."""

    spec: PortSpec
    resolver: Resolver | None = None

    @property
    def name(self) -> str:
        return _port_name(self.spec)

    async def open(self) -> ByteStream:
        return await _scheme(self.spec).open(self.spec, self.resolver)


def port_opener(url: str | PortSpec, resolver: Resolver | None = None) -> PortOpener:
    """Parse ``url`` now (:class:`ConfigError` at once for a bad one) and open it later."""
    spec = url if isinstance(url, PortSpec) else parse_port_url(url, PORT_SCHEMES)
    if _scheme(spec).needs_resolver and resolver is None:
        raise ConfigError(
            f"{spec}: emulated ports exist only inside a simulator, which passes a resolver; "
            "from the command line, use the pty path that 'python -m swarm radio emulate' prints"
        )
    return PortOpener(spec, resolver)


def _scheme(spec: PortSpec) -> PortScheme:
    scheme = PORT_SCHEMES.get(spec.scheme)
    if scheme is None:
        known = ", ".join(f"{s}://" for s in PORT_SCHEMES)
        raise ConfigError(f"port {spec}: unknown scheme {spec.scheme!r}; use one of {known}")
    return scheme


def _port_name(spec: PortSpec) -> str:
    return spec.path if spec.scheme == "serial" else f"{spec.scheme}://{spec.path}"


async def open_port(url: str | PortSpec, resolver: Resolver | None = None) -> ByteStream:
    """Open ``url`` once: ``port_opener(url, resolver).open()``."""
    return await port_opener(url, resolver).open()


class LoopStream:
    """pyserial's ``loop://`` port as a :class:`~swarm.transport.ByteStream`.

    The port is its own only writer, so a write wakes the reader directly: no polling.
    """

    def __init__(self, port: Any) -> None:
        self._port = port
        self._ready = asyncio.Event()
        self._closed = False

    @property
    def name(self) -> str:
        return "loop://"

    def __repr__(self) -> str:
        return f"<LoopStream {'closed' if self._closed else 'open'}>"

    async def read(self) -> bytes:
        while True:
            if self._closed:
                raise LinkError("port loop://: closed")
            waiting = int(self._port.in_waiting)
            if waiting:
                data: bytes = self._port.read(waiting)
                return data
            self._ready.clear()
            await self._ready.wait()

    async def write(self, data: bytes) -> None:
        if self._closed:
            raise LinkError("port loop://: closed")
        if self._port.in_waiting + len(data) > self._port.buffer_size:
            raise LinkError(f"port loop://: {self._port.buffer_size} bytes unread, buffer full")
        self._port.write(data)
        self._ready.set()

    async def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._port.close()
            self._ready.set()


async def _open_emulated(spec: PortSpec, resolver: Resolver | None) -> ByteStream:
    if resolver is None:
        raise UsageError(f"{spec}: no resolver for emulated ports")
    try:
        result = resolver(spec)
        stream = await result if inspect.isawaitable(result) else result
    except LookupError as exc:
        raise LinkError(f"emulated port {spec.path!r}: no such module") from exc
    if not isinstance(stream, ByteStream):
        raise UsageError(f"resolver for {spec} returned {stream!r}, not a ByteStream")
    return stream


async def _open_serial(spec: PortSpec, resolver: Resolver | None = None) -> ByteStream:
    return await _open_pyserial_asyncio(spec.path, spec)


async def _open_spy(spec: PortSpec, resolver: Resolver | None = None) -> ByteStream:
    query = urlencode(spec.options)
    return await _open_pyserial_asyncio(f"spy://{spec.path}?{query}", spec)


async def _open_pyserial_asyncio(url: str, spec: PortSpec) -> ByteStream:
    loop = asyncio.get_running_loop()
    name = _port_name(spec)
    try:
        reader, writer = await serial_asyncio.open_serial_connection(
            loop=loop, url=url, baudrate=spec.baud, exclusive=True
        )
    except (OSError, ValueError) as exc:
        raise LinkError(f"cannot open serial port {name}: {_reason(exc)}") from exc
    return SerialStream(name, reader, writer)


async def _open_loop(spec: PortSpec, resolver: Resolver | None = None) -> ByteStream:
    try:
        port = serial.serial_for_url("loop://", baudrate=spec.baud, timeout=0)
    except (OSError, ValueError) as exc:
        raise LinkError(f"cannot open loop://: {exc}") from exc
    return LoopStream(port)


Opener = Callable[[PortSpec, Resolver | None], Awaitable[ByteStream]]
"""Opens a parsed port URL, afresh, as a byte stream."""


@dataclass(frozen=True, slots=True)
class PortScheme:
    """One radio port scheme: how it opens, and its URL grammar."""

    open: Opener
    keys: tuple[str, ...] = ()
    """Query keys of its own (beyond ``baud`` and ``api``), in :attr:`PortSpec.options`."""
    takes_path: bool = True
    needs_resolver: bool = False


PORT_SCHEMES: dict[str, PortScheme] = {
    "serial": PortScheme(_open_serial),
    "emulated": PortScheme(_open_emulated, needs_resolver=True),
    "loop": PortScheme(_open_loop, takes_path=False),
    "spy": PortScheme(_open_spy, keys=("file", "color", "raw", "all")),
}
"""Radio port URL schemes, each with its opener; see the module docstring."""


def _reason(exc: BaseException) -> str:
    code = getattr(exc, "errno", None)
    if code is None and isinstance(exc, serial.SerialException) and exc.args:
        first = exc.args[0]
        code = first if isinstance(first, int) else None
    text = str(exc)
    if isinstance(code, int) and code in _REASONS:
        return f"{_REASONS[code]} ({text})"
    if "Inappropriate ioctl" in text:
        return f"not a serial port ({text})"
    return text
