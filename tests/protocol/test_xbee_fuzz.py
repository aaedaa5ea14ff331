"""Fuzzing the XBee frame decoder, regression vectors, and python-xbee's failures.

What is provable, and so what is checked:

- On any bytes, in any chunks down to single bytes, ``feed`` returns, never raises,
  and holds at most ``max_buffered`` bytes; the frames and counters do not depend
  on the chunking.
- Garbage followed by an intact frame: once the decoder has resynchronised (at the
  latest when ``handle_idle`` drops whatever candidate is still incomplete), the
  frame comes out. In API mode 2 this is unconditional. In mode 1 it holds unless a
  stray start byte in the garbage happens to open a candidate that overlaps the
  frame *and* passes the checksum (about 1 in 256): no framer can tell that
  candidate from a real frame, so such examples are set aside with ``assume``.
"""

from __future__ import annotations

import contextlib
from typing import Any

import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
from xbee import XBee

from swarm.protocol.xbee import (
    MAX_FRAME_DATA_LEN,
    MAX_RF_DATA_LEN,
    AtResponse,
    Frame,
    FrameDecoder,
    RxPacket16,
    TxRequest16,
    TxStatus,
    UnknownFrame,
    encode_frame,
)

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
frames: st.SearchStrategy[Frame] = st.one_of(
    st.builds(
        RxPacket16,
        source=u16,
        rssi_dbm=st.integers(-255, 0),
        options=u8,
        data=st.binary(max_size=MAX_RF_DATA_LEN),
    ),
    st.builds(TxStatus, frame_id=u8, status=u8),
    st.builds(TxRequest16, frame_id=u8, dest=u16, options=u8, data=st.binary(max_size=30)),
    st.builds(
        AtResponse,
        frame_id=u8,
        command=st.sampled_from(["MY", "CH", "ID", "DB"]),
        status=u8,
        value=st.binary(max_size=8),
    ),
    st.builds(
        UnknownFrame, frame_type=st.sampled_from([0x8A, 0x80, 0x83]), data=st.binary(max_size=12)
    ),
)
bogus_lengths = st.one_of(
    st.sampled_from([0, 0x7FFF, 0xFFFF, 0x8000, MAX_FRAME_DATA_LEN + 1, 0x7E7E]),
    st.integers(0, 0xFFFF),
)


@st.composite
def garbage(draw: st.DrawFn, escaped: bool) -> bytes:
    """Stray bytes, stray start bytes, bogus lengths, truncated and corrupted frames."""

    def truncated(frame: Frame, cut: int) -> bytes:
        wire = encode_frame(frame, escaped)
        return wire[: cut % len(wire)]

    def corrupted(frame: Frame, where: int, flip: int) -> bytes:
        wire = bytearray(encode_frame(frame, escaped))
        wire[1 + where % (len(wire) - 1)] ^= flip
        return bytes(wire)

    piece = st.one_of(
        st.binary(max_size=24),
        st.just(b"\x7e"),
        st.just(b"\x7d"),
        bogus_lengths.map(lambda n: b"\x7e" + n.to_bytes(2, "big")),
        st.builds(truncated, frames, st.integers(0, 200)),
        st.builds(corrupted, frames, st.integers(0, 200), st.integers(1, 255)),
    )
    return b"".join(draw(st.lists(piece, max_size=5)))


def chunks(stream: bytes, sizes: list[int]) -> list[bytes]:
    pieces, pos, k = [], 0, 0
    while pos < len(stream):
        size = sizes[k % len(sizes)] if sizes else len(stream)
        pieces.append(stream[pos : pos + size])
        pos += size
        k += 1
    return pieces


def feed_all(decoder: FrameDecoder, stream: bytes, sizes: list[int]) -> list[Frame]:
    out: list[Frame] = []
    for piece in chunks(stream, sizes):
        out += decoder.feed(piece)
        assert decoder.buffered <= decoder.max_buffered
    return out


chunk_sizes = st.one_of(st.just([1]), st.lists(st.integers(1, 64), max_size=6))


def is_subsequence(wanted: list[Frame], got: list[Frame]) -> bool:
    it = iter(got)
    return all(any(w == g for g in it) for w in wanted)


def may_swallow(stream: bytes, start: int, end: int) -> bool:
    """Mode 1: could a start byte in ``stream[start:end]`` open a candidate that runs
    past ``end`` and still passes the checksum?"""
    for p in range(start, end):
        if stream[p] != 0x7E or p + 3 > len(stream):
            continue
        length = int.from_bytes(stream[p + 1 : p + 3], "big")
        stop = p + 4 + length
        if (
            0 < length <= MAX_FRAME_DATA_LEN
            and end < stop <= len(stream)
            and sum(stream[p + 3 : stop]) & 0xFF == 0xFF
        ):
            return True
    return False


# --- properties -----------------------------------------------------------------


@settings(deadline=None)
@given(stream=st.binary(max_size=600), escaped=st.booleans(), sizes=chunk_sizes)
def test_random_bytes_never_raise_and_stay_bounded(
    stream: bytes, escaped: bool, sizes: list[int]
) -> None:
    decoder = FrameDecoder(escaped)
    out = feed_all(decoder, stream, sizes)
    assert decoder.frames == len(out)
    out += decoder.handle_idle()
    assert decoder.buffered == 0
    assert decoder.dropped_bytes <= len(stream)


@settings(deadline=None)
@given(data=st.data(), escaped=st.booleans(), sizes=chunk_sizes)
def test_frames_and_counters_do_not_depend_on_chunking(
    data: st.DataObject, escaped: bool, sizes: list[int]
) -> None:
    parts = data.draw(
        st.lists(st.one_of(garbage(escaped), frames.map(lambda f: encode_frame(f, escaped))))
    )
    stream = b"".join(parts)
    whole = FrameDecoder(escaped)
    expected = whole.feed(stream)
    split = FrameDecoder(escaped)
    assert feed_all(split, stream, sizes) == expected
    assert split.stats == whole.stats
    assert split.buffered == whole.buffered
    assert split.handle_idle() == whole.handle_idle()
    assert split.stats == whole.stats


def model_bodies(stream: bytes, escaped: bool) -> list[bytes]:
    """The specification, one byte at a time: the frame data of every candidate that
    passes its length and checksum checks. A failed candidate, or one still
    incomplete at the end, is dropped and the scan resumes after its start byte."""
    out = []
    i = stream.find(0x7E)
    while i >= 0:
        got = model_read(stream, i + 1, escaped)
        if got is None:
            i = stream.find(0x7E, i + 1)
        else:
            out.append(got[0])
            i = stream.find(0x7E, got[1])
    return out


def model_read(stream: bytes, j: int, escaped: bool) -> tuple[bytes, int] | None:
    values: list[int] = []
    need = 2
    while len(values) < need:
        if j >= len(stream) or (escaped and stream[j] == 0x7E):
            return None
        if escaped and stream[j] == 0x7D:
            if j + 1 >= len(stream) or stream[j + 1] not in (0x5E, 0x5D, 0x31, 0x33):
                return None
            values.append(stream[j + 1] ^ 0x20)
            j += 2
        else:
            values.append(stream[j])
            j += 1
        if len(values) == 2:
            length = (values[0] << 8) | values[1]
            if not 0 < length <= MAX_FRAME_DATA_LEN:
                return None
            need = 3 + length
    if sum(values[2:]) & 0xFF != 0xFF:
        return None
    return bytes(values[2:-1]), j


def well_formed(body: bytes) -> bool:
    return bool(FrameDecoder().feed(encode_frame(UnknownFrame(body[0], body[1:]))))


@settings(deadline=None)
@given(data=st.data(), escaped=st.booleans(), sizes=chunk_sizes)
def test_decoder_agrees_with_a_byte_at_a_time_model(
    data: st.DataObject, escaped: bool, sizes: list[int]
) -> None:
    parts = data.draw(
        st.lists(st.one_of(garbage(escaped), frames.map(lambda f: encode_frame(f, escaped))))
    )
    stream = b"".join(parts)
    decoder = FrameDecoder(escaped)
    out = feed_all(decoder, stream, sizes) + decoder.handle_idle()
    bodies = model_bodies(stream, escaped)
    assert [encode_frame(f)[3:-1] for f in out] == [b for b in bodies if well_formed(b)]
    assert decoder.frames + decoder.malformed == len(bodies)


@settings(deadline=None)
@given(data=st.data(), escaped=st.booleans(), sizes=chunk_sizes)
def test_every_intact_frame_after_garbage_is_recovered(
    data: st.DataObject, escaped: bool, sizes: list[int]
) -> None:
    batch = data.draw(st.lists(frames, min_size=1, max_size=4))
    junk = [data.draw(garbage(escaped)) for _ in batch]
    stream = b""
    for gap, frame in zip(junk, batch, strict=True):
        start = len(stream)
        stream += gap
        if not escaped and may_swallow(stream + encode_frame(frame), start, len(stream)):
            event("mode 1: a stray candidate passes the checksum")
            assume(False)
        stream += encode_frame(frame, escaped)
    decoder = FrameDecoder(escaped)
    out = feed_all(decoder, stream, sizes) + decoder.handle_idle()
    event(f"errors: {min(decoder.errors, 5)}")
    assert is_subsequence(batch, out)


@settings(deadline=None)
@given(data=st.data(), escaped=st.booleans(), sizes=chunk_sizes)
def test_garbage_without_start_bytes_costs_exactly_one_error_per_run(
    data: st.DataObject, escaped: bool, sizes: list[int]
) -> None:
    batch = data.draw(st.lists(frames, max_size=4))
    gaps = data.draw(
        st.lists(
            st.binary(max_size=20).map(lambda b: b.replace(b"\x7e", b"")),
            min_size=len(batch) + 1,
            max_size=len(batch) + 1,
        )
    )
    stream = gaps[0] + b"".join(
        encode_frame(f, escaped) + gap for f, gap in zip(batch, gaps[1:], strict=True)
    )
    decoder = FrameDecoder(escaped)
    assert feed_all(decoder, stream, sizes) == batch  # nothing is held back either
    assert decoder.garbage == decoder.errors == sum(1 for gap in gaps if gap)
    assert decoder.dropped_bytes == sum(map(len, gaps))


@settings(deadline=None)
@given(data=st.data(), sizes=chunk_sizes)
def test_mode_1_accounts_for_every_byte_and_decoded_frames_re_encode(
    data: st.DataObject, sizes: list[int]
) -> None:
    parts = data.draw(
        st.lists(st.one_of(garbage(False), frames.map(encode_frame), st.binary(max_size=30)))
    )
    stream = b"".join(parts)
    decoder = FrameDecoder()
    out = feed_all(decoder, stream, sizes)
    decoded_bytes = sum(len(encode_frame(f)) for f in out)
    assert decoded_bytes + decoder.dropped_bytes + decoder.buffered == len(stream)


# --- regression vectors for known python-xbee / digi-xbee failures ---------------

GOOD = RxPacket16(source=0x2011, rssi_dbm=-46, options=0, data=b"\x11\x13\x7d\x7e beacon")
NEXT = TxStatus(frame_id=1, status=0)


def decode(stream: bytes, escaped: bool) -> tuple[list[Frame], FrameDecoder]:
    decoder = FrameDecoder(escaped)
    return decoder.feed(stream), decoder


@pytest.mark.parametrize("escaped", [False, True])
def test_empty_frame_then_escaped_frame(escaped: bool) -> None:
    out, decoder = decode(b"\x7e\x00\x00\xff" + encode_frame(GOOD, escaped), escaped)
    assert out == [GOOD]
    assert decoder.bad_length == 1


@pytest.mark.parametrize("escaped", [False, True])
@pytest.mark.parametrize("cut", [1, 2, 3, 5, -1])
def test_truncated_frame_then_valid_frame(escaped: bool, cut: int) -> None:
    wire = encode_frame(RxPacket16(0x2001, -60, 0, b"no start byte here"), escaped)
    stream = wire[:cut] + encode_frame(GOOD, escaped)
    # Mode 2 resyncs at GOOD's start byte. In mode 1 the truncated candidate may
    # hold GOOD back until enough bytes refute it: more traffic, or an idle line.
    traffic = encode_frame(NEXT, escaped) * 30
    assert decode(stream + traffic, escaped)[0] == [GOOD] + [NEXT] * 30
    decoder = FrameDecoder(escaped)
    assert decoder.feed(stream) + decoder.handle_idle() == [GOOD]
    assert decoder.errors >= 1
    if escaped:
        assert decode(stream, escaped)[0] == [GOOD]


@pytest.mark.parametrize("escaped", [False, True])
@pytest.mark.parametrize("length", [0x7FFF, 0xFFFF, 0x8000, MAX_FRAME_DATA_LEN + 1])
def test_huge_length_is_refused_at_once(escaped: bool, length: int) -> None:
    out, decoder = decode(
        b"\x7e" + length.to_bytes(2, "big") + encode_frame(GOOD, escaped), escaped
    )
    assert out == [GOOD]  # no waiting for 32 KB
    assert decoder.bad_length == 1
    assert decoder.buffered == 0


def _with_checksum(checksum: int) -> RxPacket16:
    """An RxPacket16 whose checksum byte is ``checksum``."""
    base = RxPacket16(0x2001, -50, 0, b"pad")
    current = encode_frame(base)[-1]
    fix = (current - checksum) % 256  # adding ``fix`` to the data sum lowers the checksum
    return RxPacket16(0x2001, -50, 0, b"pad" + bytes([fix]))


@pytest.mark.parametrize("checksum", [0x7E, 0x7D, 0x11, 0x13])
@pytest.mark.parametrize("escaped", [False, True])
def test_checksum_equal_to_a_special_byte(checksum: int, escaped: bool) -> None:
    frame = _with_checksum(checksum)
    assert encode_frame(frame)[-1] == checksum
    wire = encode_frame(frame, escaped)
    if escaped:
        assert wire[-2:] == bytes([0x7D, checksum ^ 0x20])  # the escaped checksum
    decoder = FrameDecoder(escaped)
    out = []
    for k in range(len(wire)):
        out += decoder.feed(wire[k : k + 1])
    out += decoder.feed(encode_frame(NEXT, escaped))
    assert out == [frame, NEXT]
    assert decoder.errors == 0


@pytest.mark.parametrize("escaped", [False, True])
@pytest.mark.parametrize("size", [0x11, 0x13, 0x7D, 0x7E])
def test_escaped_length_byte(escaped: bool, size: int) -> None:
    frame = UnknownFrame(0x80, bytes(size - 1))
    out, decoder = decode(encode_frame(frame, escaped) + encode_frame(NEXT, escaped), escaped)
    assert out == [frame, NEXT]
    assert decoder.errors == 0


@pytest.mark.parametrize("escaped", [False, True])
def test_valid_checksum_but_too_short_for_its_type(escaped: bool) -> None:
    short = encode_frame(UnknownFrame(0x89, b""), escaped)  # a TX status with no fields
    assert short == b"\x7e\x00\x01\x89\x76"
    out, decoder = decode(short + encode_frame(GOOD, escaped), escaped)
    assert out == [GOOD]
    assert decoder.malformed == 1


@pytest.mark.parametrize(
    ("bad", "counter"),
    [
        (b"\x7e\x00\x03\x7d\x01\x01\x01", "bad_escape"),  # 7D then a byte never escaped
        (b"\x7e\x00\x03\x89\x01\x7d", "bad_escape"),  # 7D just before the next start byte
        (b"\x7e\x00\x03\x89\x01", "truncated"),  # a start byte before the frame is done
    ],
)
def test_mode_2_bad_escapes_and_truncation_resync_at_the_next_start_byte(
    bad: bytes, counter: str
) -> None:
    out, decoder = decode(bad + encode_frame(GOOD, True), True)
    assert out == [GOOD]
    assert getattr(decoder, counter) == 1


@pytest.mark.parametrize("escaped", [False, True])
def test_a_bad_escape_after_a_pending_header_is_seen_in_any_chunking(escaped: bool) -> None:
    # Regression: the decoder skips rescanning while a pending frame is surely too
    # short; a bad escape arriving meanwhile must still be counted at once.
    stream = b"\x7e\x00\x10\x81\x7d\x01"
    whole = FrameDecoder(escaped)
    whole.feed(stream)
    split = FrameDecoder(escaped)
    for k in range(len(stream)):
        split.feed(stream[k : k + 1])
    assert split.stats == whole.stats
    assert split.buffered == whole.buffered
    assert whole.bad_escape == (1 if escaped else 0)


def test_stray_start_byte_with_plausible_length_cannot_swallow_the_next_frame() -> None:
    # The candidate at the stray 7E claims 20 bytes, which reach into GOOD; its
    # checksum fails, and the rescan from the byte after it finds GOOD.
    stream = b"\x7e\x00\x14" + encode_frame(GOOD) + encode_frame(NEXT) + bytes(20)
    out, decoder = decode(stream, False)
    assert out == [GOOD, NEXT]
    assert decoder.bad_checksum == 1


def test_a_frame_holding_a_complete_frame_in_its_data_is_one_frame() -> None:
    inner = encode_frame(NEXT)
    outer = RxPacket16(0x2001, -50, 0, inner)
    assert decode(encode_frame(outer), False)[0] == [outer]


# --- python-xbee mis-handles these (shown safely, on a bounded scripted port) -------


class _PortDrained(Exception):
    """The scripted port has no more bytes: a real port would block here forever."""


class _ScriptedPort:
    """The little of pyserial that python-xbee's reader uses, over fixed bytes."""

    def __init__(self, data: bytes) -> None:
        self._data = data
        self._pos = 0

    def inWaiting(self) -> int:  # pyserial's name
        if self._pos >= len(self._data):
            raise _PortDrained
        return len(self._data) - self._pos

    def read(self, size: int = 1) -> bytes:
        if self._pos >= len(self._data):
            raise _PortDrained
        self._pos += 1
        return self._data[self._pos - 1 : self._pos]


def python_xbee_reads(stream: bytes, escaped: bool) -> list[dict[str, Any]]:
    """Every frame python-xbee's ``wait_read_frame`` returns before the port drains."""
    reader = XBee(_ScriptedPort(stream), escaped=escaped)
    out = []
    with contextlib.suppress(_PortDrained):
        for _ in range(len(stream) + 1):  # each call consumes at least one byte
            out.append(reader.wait_read_frame())
    return out


def test_python_xbee_loses_the_frame_after_a_truncated_one() -> None:
    lost = RxPacket16(0x2002, -50, 0, b"ijkl")
    stream = encode_frame(RxPacket16(0x2001, -46, 0, b"abcdefgh"))[:-3]
    stream += encode_frame(lost) + encode_frame(NEXT)
    assert [f["id"] for f in python_xbee_reads(stream, False)] == ["tx_status"]
    assert decode(stream, False)[0] == [lost, NEXT]


def test_python_xbee_waits_for_32_kb_after_length_7fff() -> None:
    stream = b"\x7e\x7f\xff" + encode_frame(GOOD) + encode_frame(NEXT)
    assert python_xbee_reads(stream, False) == []  # and it would keep waiting
    assert decode(stream, False)[0] == [GOOD, NEXT]


def test_python_xbee_drops_out_of_api_mode_2_after_an_empty_frame() -> None:
    # After an empty frame its reader starts over with APIFrame() and forgets
    # escaped=True, so the next frame, which holds escapes, is lost.
    stream = b"\x7e\x00\x00\xff" + encode_frame(GOOD, True) + encode_frame(NEXT, True)
    assert [f["id"] for f in python_xbee_reads(stream, True)] == ["tx_status"]
    assert decode(stream, True)[0] == [GOOD, NEXT]


def test_python_xbee_raises_on_a_checksummed_frame_too_short_for_its_type() -> None:
    stream = b"\x7e\x00\x01\x89\x76" + encode_frame(NEXT)
    with pytest.raises(ValueError, match="shorter than expected"):
        python_xbee_reads(stream, False)
    assert decode(stream, False)[0] == [NEXT]
