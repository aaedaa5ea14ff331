"""An emulated XBee on a pseudo-terminal, so real serial code opens it like a device.

:class:`PtyHost` creates a pty with :func:`os.openpty`, puts the slave side in raw mode
(:func:`tty.setraw`: no echo, no line editing, no CR/LF translation) and serves an
:class:`swarm.sim.emulator.XBeeEmulator` on the master side. :attr:`PtyHost.path` is
the slave device (``/dev/pts/N``) that pyserial or pyserial-asyncio opens, e.g.
``serial:///dev/pts/N?baud=57600&api=1``.

:class:`PtyStream` is the master side as a :class:`swarm.transport.ByteStream`: it
uses ``loop.add_reader`` / ``loop.add_writer`` on the non-blocking master fd, so it
works on any selector loop, the virtual-time loop included.

Guaranteed:

- The host may open, close and reopen the slave device any number of times: the
  host keeps its own slave fd open, so the master never sees end-of-file while the
  emulator runs. (Bytes the emulator writes while no one has the device open wait in
  the kernel's buffer, and the emulator's writes stall once it is full.)
- :meth:`PtyHost.unplug` closes the master (and its own slave fd): the host's open
  serial port then fails (pyserial raises ``SerialException``), the emulator's
  stream raises :class:`~swarm.errors.LinkError` naming the device, and the emulator
  stops. Any other ``OSError`` on the master is wrapped in ``LinkError`` too.

Not guaranteed: the baud rate the host sets on the slave has no effect (a pty has no
line speed); the emulator paces bytes at its own ``BD`` setting. On the virtual-time
loop the host's bytes are seen only when the loop polls (see :mod:`swarm.actors.vtime`).
Linux and macOS only (``os.openpty``).
"""

from __future__ import annotations

import asyncio
import os
import tty

from swarm.errors import LinkError
from swarm.sim.emulator import SERIAL_BUFFER_BYTES, ModuleConfig, XBeeEmulator
from swarm.sim.medium import Medium

__all__ = ["PtyHost", "PtyStream"]

_READ_BYTES = 4096


class PtyStream:
    """The master side of a pty as a ByteStream; ``name`` is the slave's device path."""

    def __init__(self, master_fd: int, name: str) -> None:
        os.set_blocking(master_fd, False)
        self._fd: int | None = master_fd
        self._name = name
        self._waiters: set[asyncio.Future[None]] = set()

    @property
    def name(self) -> str:
        return self._name

    @property
    def closed(self) -> bool:
        return self._fd is None

    def _live_fd(self) -> int:
        if self._fd is None:
            raise LinkError(f"port {self._name}: unplugged (pty master closed)")
        return self._fd

    async def _wait(self, writable: bool) -> None:
        fd = self._live_fd()
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()

        def ready() -> None:
            if not fut.done():
                fut.set_result(None)

        add, remove = (loop.add_writer, loop.remove_writer) if writable else (
            loop.add_reader, loop.remove_reader
        )  # fmt: skip
        add(fd, ready)
        self._waiters.add(fut)
        try:
            await fut
        finally:
            self._waiters.discard(fut)
            if self._fd == fd:
                remove(fd)

    async def read(self) -> bytes:
        while True:
            fd = self._live_fd()
            try:
                data = os.read(fd, _READ_BYTES)
            except BlockingIOError:
                await self._wait(writable=False)
                continue
            except OSError as exc:
                raise LinkError(f"port {self._name}: {exc}") from exc
            if not data:
                raise LinkError(f"port {self._name}: end of file")
            return data

    async def write(self, data: bytes) -> None:
        view = memoryview(bytes(data))
        while view:
            fd = self._live_fd()
            try:
                sent = os.write(fd, view)
            except BlockingIOError:
                await self._wait(writable=True)
                continue
            except OSError as exc:
                raise LinkError(f"port {self._name}: {exc}") from exc
            view = view[sent:]

    async def close(self) -> None:
        self.unplug()

    def unplug(self) -> None:
        """Close the master fd (idempotent); pending reads and writes raise LinkError."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        for fut in list(self._waiters):
            loop = fut.get_loop()
            loop.remove_reader(fd)
            loop.remove_writer(fd)
            if not fut.done():
                fut.set_exception(LinkError(f"port {self._name}: unplugged (pty master closed)"))
        os.close(fd)


class PtyHost:
    """An emulated module served on a new pty; see the module docstring.

    Create it, hand :attr:`path` to the host, and run :meth:`run` in a task group.
    """

    def __init__(
        self,
        medium: Medium,
        node: int,
        config: ModuleConfig | None = None,
        *,
        serial_buffer_bytes: int = SERIAL_BUFFER_BYTES,
    ) -> None:
        master, slave = os.openpty()
        try:
            tty.setraw(slave)
            self._path = os.ttyname(slave)
        except OSError as exc:
            os.close(master)
            os.close(slave)
            raise LinkError(f"cannot set up a pty: {exc}") from exc
        self._slave: int | None = slave
        self._stream = PtyStream(master, self._path)
        self._emulator = XBeeEmulator(
            self._stream, medium, node, config, serial_buffer_bytes=serial_buffer_bytes
        )

    @property
    def path(self) -> str:
        """The slave device path, e.g. ``/dev/pts/7``."""
        return self._path

    @property
    def url(self) -> str:
        """A port URL for the radio, at the module's initial baud rate and API mode."""
        cfg = self._emulator.config
        return f"serial://{self._path}?baud={cfg.baud}&api={cfg.api_mode}"

    @property
    def emulator(self) -> XBeeEmulator:
        return self._emulator

    @property
    def unplugged(self) -> bool:
        """True once :meth:`unplug` (or :meth:`close`) has closed the master."""
        return self._stream.closed

    async def run(self) -> None:
        """Run the emulator until unplugged (or cancelled); then release the pty."""
        try:
            await self._emulator.run()
        finally:
            self.close()

    def unplug(self) -> None:
        """Pull the module out: close the master so the host's serial port errors."""
        self._stream.unplug()
        self._close_slave()

    def close(self) -> None:
        """Release both fds (idempotent)."""
        self.unplug()

    def _close_slave(self) -> None:
        fd, self._slave = self._slave, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> PtyHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
