"""The radio's port-scheme registry: pyserial's ``loop://`` and ``spy://`` beside ``serial://``
and ``emulated://``, one grammar, one list of schemes in every error."""

from __future__ import annotations

import asyncio
import contextlib
import os
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from swarm.actors.radio import RadioActor
from swarm.actors.radio_config import RadioConfig
from swarm.actors.serial_link import PORT_SCHEMES, LoopStream, open_port, port_opener
from swarm.bot import RADIO_SCHEMES, BotSpec, build_bot
from swarm.errors import ConfigError, LinkError
from swarm.protocol.xbee import AtCommand, FrameDecoder, encode_frame
from swarm.transport import ByteStream, parse_port_url


@pytest.fixture
def pty() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    try:
        yield master, os.ttyname(slave)
    finally:
        for fd in (master, slave):
            with contextlib.suppress(OSError):
                os.close(fd)


async def _read_until(stream: ByteStream, count: int) -> bytes:
    got = b""
    while len(got) < count:
        got += await asyncio.wait_for(stream.read(), 2.0)
    return got


async def _read_master(master: int, count: int) -> bytes:
    got = b""
    for _ in range(400):
        with contextlib.suppress(BlockingIOError):
            got += os.read(master, 4096)
        if len(got) >= count:
            break
        await asyncio.sleep(0.005)
    return got


@pytest.mark.asyncio
async def test_loop_gives_back_every_byte_written_in_order() -> None:
    stream = await open_port("loop://")
    assert isinstance(stream, LoopStream)
    assert isinstance(stream, ByteStream)
    assert stream.name == "loop://"
    every_byte = bytes(range(256))
    await stream.write(every_byte[:100])
    await stream.write(every_byte[100:])
    assert await _read_until(stream, 256) == every_byte
    await stream.close()
    with pytest.raises(LinkError, match="closed"):
        await stream.read()
    with pytest.raises(LinkError, match="closed"):
        await stream.write(b"x")


@pytest.mark.asyncio
async def test_a_reader_waiting_on_loop_wakes_for_a_write_and_for_close() -> None:
    stream = await open_port("loop://?baud=115200")
    reader = asyncio.ensure_future(stream.read())
    await asyncio.sleep(0)
    assert not reader.done()
    await stream.write(b"\x7e")
    assert await asyncio.wait_for(reader, 2.0) == b"\x7e"
    waiting = asyncio.ensure_future(stream.read())
    await asyncio.sleep(0)
    await stream.close()
    with pytest.raises(LinkError, match="closed"):
        await asyncio.wait_for(waiting, 2.0)


@pytest.mark.asyncio
async def test_loop_carries_xbee_frames_back_to_their_sender() -> None:
    stream = await open_port("loop://")
    frames = [AtCommand(1, "AP", b""), AtCommand(2, "CH", b"\x0c")]
    wire = b"".join(encode_frame(frame) for frame in frames)
    await stream.write(wire)
    assert FrameDecoder().feed(await _read_until(stream, len(wire))) == frames
    await stream.close()


@pytest.mark.asyncio
async def test_a_full_loop_is_a_link_error_not_a_hang() -> None:
    stream = await open_port("loop://")
    await stream.write(b"\x00" * 4096)
    with pytest.raises(LinkError, match="buffer full"):
        await stream.write(b"\x00")
    await stream.close()


@pytest.mark.asyncio
async def test_a_radio_on_loop_hears_only_itself_and_fails_its_first_at_by_timeout() -> None:
    radio = RadioActor(RadioConfig(address=1, at_timeout_s=0.2), port_opener("loop://"))
    with pytest.raises(LinkError, match=r"loop://: AT \w\w got no response within 0.2 s"):
        await asyncio.wait_for(radio.run(), 20.0)


@pytest.mark.asyncio
async def test_spy_wraps_a_serial_port_and_logs_both_ways(
    pty: tuple[int, str], tmp_path: Path
) -> None:
    master, path = pty
    log = tmp_path / "spy.txt"
    stream = await open_port(f"spy://{path}?file={log}&baud=115200")
    try:
        assert stream.name == f"spy://{path}"
        await stream.write(b"HELLO")
        assert await _read_master(master, 5) == b"HELLO"
        os.write(master, b"WORLD")
        assert await _read_until(stream, 5) == b"WORLD"
    finally:
        await stream.close()
    lines = log.read_text().splitlines()
    assert any(" TX " in line and "48 45 4C 4C 4F" in line for line in lines)
    assert any(" RX " in line and "57 4F 52 4C 44" in line for line in lines)


@pytest.mark.asyncio
async def test_spy_on_a_missing_device_is_a_link_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(LinkError, match="cannot open serial port spy:///dev/ttyNOPE-swarm"):
        await open_port(f"spy:///dev/ttyNOPE-swarm?file={tmp_path / 'log'}")


def test_the_grammar_keeps_each_schemes_own_keys() -> None:
    spec = parse_port_url("spy:///dev/ttyUSB0?file=/tmp/x.log&raw&baud=9600&api=2")
    assert (spec.scheme, spec.path, spec.baud, spec.api_mode) == ("spy", "/dev/ttyUSB0", 9600, 2)
    assert spec.options == (("file", "/tmp/x.log"), ("raw", ""))
    assert parse_port_url("serial:///dev/ttyUSB0?baud=57600&api=1").options == ()
    assert parse_port_url("loop://").path == ""


@pytest.mark.parametrize(
    ("url", "match"),
    [
        (
            "tcp://host:1",
            "unknown scheme 'tcp'; use one of serial://, emulated://, loop://, spy://",
        ),
        ("loop:///dev/ttyUSB0", "loop:// names no device"),
        ("spy://", "names no device"),
        ("serial:///dev/ttyUSB0?file=x", "unknown key 'file'; the keys are baud, api$"),
        ("spy:///dev/ttyUSB0?fil=x", "the keys are baud, api, file, color, raw, all"),
        ("loop://?baud=3", "baud must be one of"),
    ],
)
def test_bad_urls_are_config_errors(url: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        port_opener(url)


def test_every_port_scheme_builds_a_bot_radio() -> None:
    assert set(PORT_SCHEMES) <= set(RADIO_SCHEMES)
    bot = build_bot(BotSpec(address=1, radio_url="loop://"))
    assert bot.radio_actor.name == "bot1:radio"
    with pytest.raises(ConfigError, match="loop://, spy://"):
        build_bot(BotSpec(address=1, radio_url="tcp://x"))
