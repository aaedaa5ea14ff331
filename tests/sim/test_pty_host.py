"""Emulated modules on ptys, opened by pyserial like devices; and ``radio emulate``.

These run in real time (a pty is a kernel object), but each takes well under a second.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest
import serial
import serial_asyncio

from swarm.actors import vtime
from swarm.errors import LinkError
from swarm.protocol.xbee import (
    AtCommand,
    AtResponse,
    Frame,
    FrameDecoder,
    RxPacket16,
    TxRequest16,
    TxStatus,
    encode_frame,
)
from swarm.sim.emulator import ModuleConfig
from swarm.sim.linkmodel import StaticPositions
from swarm.sim.medium import Medium
from swarm.sim.pty_host import PtyHost, PtyStream
from tests.helpers.frames import FrameHost
from tests.helpers.signals import sigint_default

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs ptys")

VR = encode_frame(AtCommand(1, "VR", b""))


def read_frames(port: serial.Serial, count: int = 1) -> list[Frame]:
    """Blocking: read until ``count`` frames arrived (the port's timeout bounds each read)."""
    decoder = FrameDecoder()
    frames: list[Frame] = []
    while len(frames) < count:
        chunk = port.read(1)
        if not chunk:
            raise AssertionError(f"timed out after {frames}")
        frames += decoder.feed(chunk + port.read(port.in_waiting))
    return frames


def query_vr(path: str) -> list[Frame]:
    with serial.Serial(path, 57600, timeout=2) as port:
        port.write(VR)
        return read_frames(port)


@pytest.mark.asyncio
async def test_pyserial_round_trip() -> None:
    medium = Medium(StaticPositions.line(1, 1.0))
    host = PtyHost(medium, 0)
    assert host.path.startswith("/dev/")
    assert host.url == f"serial://{host.path}?baud=57600&api=1"
    task = asyncio.create_task(host.run())
    try:
        first = await asyncio.to_thread(query_vr, host.path)
        again = await asyncio.to_thread(query_vr, host.path)  # close and reopen
    finally:
        host.unplug()
        await task
    assert first == again == [AtResponse(1, "VR", 0, b"\x10\xec")]


@pytest.mark.asyncio
async def test_pyserial_asyncio_opens_the_device() -> None:
    medium = Medium(StaticPositions.line(1, 1.0))
    host = PtyHost(medium, 0)
    task = asyncio.create_task(host.run())
    try:
        reader, writer = await serial_asyncio.open_serial_connection(url=host.path, baudrate=57600)
        writer.write(VR)
        decoder = FrameDecoder()
        frames: list[Frame] = []
        async with asyncio.timeout(2):
            while not frames:
                frames += decoder.feed(await reader.read(64))
        writer.close()
    finally:
        host.unplug()
        await task
    assert frames == [AtResponse(1, "VR", 0, b"\x10\xec")]


@pytest.mark.asyncio
async def test_unplug_makes_the_open_port_fail_and_stops_the_emulator() -> None:
    medium = Medium(StaticPositions.line(1, 1.0))
    host = PtyHost(medium, 0)
    task = asyncio.create_task(host.run())
    port = serial.Serial(host.path, 57600, timeout=1)
    try:
        port.write(VR)
        await asyncio.to_thread(read_frames, port)
        host.unplug()
        await asyncio.wait_for(task, 2)
        assert host.emulator.unplugged
        assert not medium.attached(0)
        with pytest.raises(serial.SerialException):
            await asyncio.to_thread(port.read, 10)
        with pytest.raises(serial.SerialException):
            port.write(VR)
    finally:
        port.close()


@pytest.mark.asyncio
async def test_two_ptys_exchange_a_unicast() -> None:
    medium = Medium(StaticPositions.line(2, 1.0))
    hosts = [PtyHost(medium, i, ModuleConfig(address=0x2001 + i)) for i in range(2)]
    tasks = [asyncio.create_task(h.run()) for h in hosts]

    def exchange() -> tuple[list[Frame], list[Frame]]:
        with (
            serial.Serial(hosts[0].path, 57600, timeout=2) as a,
            serial.Serial(hosts[1].path, 57600, timeout=2) as b,
        ):
            a.write(encode_frame(TxRequest16(9, 0x2002, 0, b"over the pty")))
            return read_frames(a), read_frames(b)

    try:
        at_a, at_b = await asyncio.to_thread(exchange)
    finally:
        for h in hosts:
            h.unplug()
        await asyncio.gather(*tasks)
    assert at_a == [TxStatus(9, 0)]
    assert at_b == [RxPacket16(0x2001, -40, 0, b"over the pty")]


def test_pty_stream_works_on_the_virtual_time_loop() -> None:
    async def main() -> Frame:
        medium = Medium(StaticPositions.line(1, 1.0))
        host = PtyHost(medium, 0)
        task = asyncio.create_task(host.run())
        side = FrameHost(PtyStream(os.open(host.path, os.O_RDWR | os.O_NOCTTY), host.path))
        try:
            await side.send(AtCommand(1, "VR", b""))
            return await side.next(timeout_s=5)
        finally:
            side.stream.unplug()
            host.unplug()
            await task

    assert vtime.run(main(), io_wait_s=0.05) == AtResponse(1, "VR", 0, b"\x10\xec")


def test_a_closed_pty_stream_raises_link_error() -> None:
    async def main() -> None:
        master, slave = os.openpty()
        stream = PtyStream(master, "/dev/pts/test")
        reader = asyncio.create_task(stream.read())
        await asyncio.sleep(0.01)
        stream.unplug()
        with pytest.raises(LinkError, match="/dev/pts/test"):
            await reader
        with pytest.raises(LinkError):
            await stream.write(b"x")
        await stream.close()  # idempotent
        os.close(slave)

    vtime.run(main())


# --- python -m swarm radio emulate -------------------------------------------------------


@pytest.fixture
def emulate() -> Iterator[subprocess.Popen[str]]:
    emulate = ["radio", "emulate", "--bots", "2", "--spacing-m", "2", "--first-address", "0x2001"]
    process = subprocess.Popen(
        [sys.executable, "-m", "swarm", *emulate],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
        process.communicate(timeout=5)


def test_cli_prints_devices_that_answer_and_exits_cleanly(
    emulate: subprocess.Popen[str],
) -> None:
    assert emulate.stdout is not None
    lines = [emulate.stdout.readline().split() for _ in range(2)]
    (path1, my1, url1), (path2, my2, _) = lines
    assert (my1, my2) == ("MY=0x2001", "MY=0x2002")
    assert url1 == f"serial://{path1}?baud=57600&api=1"
    assert query_vr(path1) == [AtResponse(1, "VR", 0, b"\x10\xec")]
    with (
        serial.Serial(path1, 57600, timeout=2) as a,
        serial.Serial(path2, 57600, timeout=2) as b,
    ):
        a.write(encode_frame(TxRequest16(1, 0x2002, 0, b"hi")))
        assert read_frames(a) == [TxStatus(1, 0)]
        rx = read_frames(b)[0]
        assert isinstance(rx, RxPacket16)
        assert (rx.source, rx.rssi_dbm, rx.data) == (0x2001, -49, b"hi")
    emulate.terminate()
    _, err = emulate.communicate(timeout=5)
    assert emulate.returncode == 0
    assert "Traceback" not in err


def test_cli_ctrl_c_is_a_clean_exit(emulate: subprocess.Popen[str]) -> None:
    assert emulate.stdout is not None
    path = emulate.stdout.readline().split()[0]
    assert query_vr(path)
    emulate.send_signal(signal.SIGINT)
    _, err = emulate.communicate(timeout=5)
    assert emulate.returncode == 0
    assert err == ""
