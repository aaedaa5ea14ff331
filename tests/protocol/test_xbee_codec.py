"""The XBee API frame codec on its own: values, encoding, decoding, counters."""

from __future__ import annotations

import ast
import inspect

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.errors import FrameError, LocalProtocolError
from swarm.protocol import xbee
from swarm.protocol.xbee import (
    MAX_FRAME_DATA_LEN,
    MAX_RF_DATA_LEN,
    AtCommand,
    AtResponse,
    AtStatusCode,
    Frame,
    FrameDecoder,
    FrameType,
    RxPacket16,
    TxRequest16,
    TxStatus,
    TxStatusCode,
    UnknownFrame,
    encode_frame,
)

KNOWN_TYPES = {int(t) for t in FrameType}

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
rf_data = st.binary(max_size=MAX_RF_DATA_LEN)
command = st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E), min_size=2, max_size=2)

frames: st.SearchStrategy[Frame] = st.one_of(
    st.builds(TxRequest16, frame_id=u8, dest=u16, options=u8, data=rf_data),
    st.builds(RxPacket16, source=u16, rssi_dbm=st.integers(-255, 0), options=u8, data=rf_data),
    st.builds(TxStatus, frame_id=u8, status=u8),
    st.builds(AtCommand, frame_id=u8, command=command, parameter=st.binary(max_size=20)),
    st.builds(AtResponse, frame_id=u8, command=command, status=u8, value=st.binary(max_size=20)),
    st.builds(
        UnknownFrame,
        frame_type=u8.filter(lambda t: t not in KNOWN_TYPES),
        data=st.binary(max_size=MAX_FRAME_DATA_LEN - 1),
    ),
)


def chunked(stream: bytes, sizes: list[int]) -> list[bytes]:
    """Split ``stream`` into pieces of the given sizes, cycled; the rest in one piece."""
    pieces, pos, k = [], 0, 0
    while pos < len(stream):
        size = sizes[k % len(sizes)] if sizes else len(stream)
        pieces.append(stream[pos : pos + size])
        pos += size
        k += 1
    return pieces


def decode_all(stream: bytes, escaped: bool, sizes: list[int]) -> tuple[list[Frame], FrameDecoder]:
    decoder = FrameDecoder(escaped)
    out: list[Frame] = []
    for piece in chunked(stream, sizes):
        out += decoder.feed(piece)
    return out, decoder


# --- known vectors --------------------------------------------------------------


def test_digi_manual_tx_request_vector() -> None:
    frame = TxRequest16(frame_id=1, dest=0x5001, options=0, data=b"Hello")
    wire = bytes.fromhex("7E000A01015001004865 6C6C6FB8".replace(" ", ""))
    assert encode_frame(frame) == wire
    assert FrameDecoder().feed(wire) == [frame]


def test_digi_manual_at_command_vector() -> None:
    frame = AtCommand(frame_id=0x52, command="MY", parameter=b"")
    wire = bytes.fromhex("7E 00 04 08 52 4D 59 FF".replace(" ", ""))
    assert encode_frame(frame) == wire
    assert FrameDecoder().feed(wire) == [frame]


def test_rssi_byte_is_minus_dbm() -> None:
    wire = encode_frame(UnknownFrame(0x81, bytes([0x20, 0x01, 0x2E, 0x02]) + b"hi"))
    [frame] = FrameDecoder().feed(wire)
    assert frame == RxPacket16(source=0x2001, rssi_dbm=-46, options=0x02, data=b"hi")
    assert encode_frame(frame) == wire


def test_status_codes_decode_to_enums_and_unknown_codes_pass_as_int() -> None:
    decoder = FrameDecoder()
    out = decoder.feed(encode_frame(TxStatus(7, 1)) + encode_frame(TxStatus(8, 0x42)))
    assert out == [TxStatus(7, TxStatusCode.NO_ACK), TxStatus(8, 0x42)]
    assert isinstance(out[0], TxStatus)
    assert isinstance(out[1], TxStatus)
    assert out[0].status is TxStatusCode.NO_ACK
    assert type(out[1].status) is int
    [response] = decoder.feed(encode_frame(AtResponse(1, "CH", 2, b"")))
    assert response == AtResponse(1, "CH", AtStatusCode.INVALID_COMMAND, b"")
    assert isinstance(response, AtResponse)
    assert response.status is AtStatusCode.INVALID_COMMAND
    assert decoder.errors == 0


def test_enum_values_match_the_manual() -> None:
    assert [int(c) for c in TxStatusCode] == [0, 1, 2, 3]
    assert [int(c) for c in AtStatusCode] == [0, 1, 2, 3]
    assert xbee.TX_OPTION_DISABLE_ACK == 0x01
    assert xbee.TX_OPTION_PAN_BROADCAST == 0x04
    assert xbee.RX_OPTION_ADDRESS_BROADCAST == 0x02
    assert xbee.RX_OPTION_PAN_BROADCAST == 0x04
    assert xbee.BROADCAST_ADDRESS == 0xFFFF


def test_frames_are_frozen_and_slotted() -> None:
    frame = RxPacket16(1, -40, 0, b"")
    with pytest.raises(AttributeError):
        frame.source = 2  # type: ignore[misc]
    assert not hasattr(frame, "__dict__")


# --- encoding refusals ----------------------------------------------------------


@pytest.mark.parametrize(
    "frame",
    [
        TxRequest16(1, 0xFFFF, 0, bytes(MAX_RF_DATA_LEN + 1)),
        RxPacket16(1, -40, 0, bytes(MAX_RF_DATA_LEN + 1)),
    ],
)
def test_oversize_rf_payload_is_refused(frame: Frame) -> None:
    with pytest.raises(LocalProtocolError, match="101 bytes exceeds the 100-byte maximum"):
        encode_frame(frame)


def test_largest_rf_payload_is_accepted() -> None:
    frame = TxRequest16(1, 0xFFFF, 0, bytes(MAX_RF_DATA_LEN))
    assert FrameDecoder().feed(encode_frame(frame)) == [frame]


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (TxRequest16(256, 1, 0, b""), "frame_id=256"),
        (TxRequest16(1, 0x10000, 0, b""), "dest=65536"),
        (TxRequest16(1, -1, 0, b""), "dest=-1"),
        (TxRequest16(1, 1, 0x100, b""), "options=256"),
        (RxPacket16(1, 1, 0, b""), "rssi_dbm"),
        (RxPacket16(1, -256, 0, b""), "rssi_dbm"),
        (RxPacket16(0x10000, -40, 0, b""), "source"),
        (TxStatus(1, 256), "status"),
        (AtCommand(1, "M", b""), "two ASCII"),
        (AtCommand(1, "MYX", b""), "two ASCII"),
        (AtResponse(1, "É1", 0, b""), "two ASCII"),
        (AtCommand(1, "MY", bytes(MAX_FRAME_DATA_LEN)), "frame data of"),
        (UnknownFrame(0x8A, bytes(MAX_FRAME_DATA_LEN)), "frame data of"),
        (UnknownFrame(0x100, b""), "frame_type"),
    ],
)
def test_out_of_range_fields_are_refused(frame: Frame, message: str) -> None:
    with pytest.raises(LocalProtocolError, match=message):
        encode_frame(frame)


def test_non_frame_is_refused() -> None:
    with pytest.raises(LocalProtocolError):
        encode_frame(b"\x7e\x00")  # type: ignore[arg-type]


def test_refusals_are_local_not_frame_errors() -> None:
    with pytest.raises(LocalProtocolError) as info:
        encode_frame(TxStatus(-1, 0))
    assert not isinstance(info.value, FrameError)


# --- round trips ----------------------------------------------------------------


@given(
    batch=st.lists(frames, max_size=8),
    escaped=st.booleans(),
    sizes=st.lists(st.integers(1, 40), max_size=5),
)
def test_round_trip_in_any_chunking(batch: list[Frame], escaped: bool, sizes: list[int]) -> None:
    stream = b"".join(encode_frame(f, escaped) for f in batch)
    out, decoder = decode_all(stream, escaped, sizes)
    assert out == batch
    assert decoder.errors == 0
    assert decoder.frames == len(batch)
    assert decoder.unknown == sum(type(f) is UnknownFrame for f in batch)
    assert decoder.buffered == 0
    assert decoder.dropped_bytes == 0


@given(frame=frames)
def test_mode_2_bytes_hold_no_special_byte_after_the_start(frame: Frame) -> None:
    wire = encode_frame(frame, escaped=True)
    assert wire[0] == 0x7E
    assert not set(wire[1:]) & {0x7E, 0x11, 0x13}
    assert wire.count(0x7D) == len(wire) - len(encode_frame(frame))


@given(
    batch=st.lists(frames, max_size=8),
    escaped=st.booleans(),
    sizes=st.one_of(st.just([1]), st.lists(st.integers(1, 40), min_size=1, max_size=5)),
)
def test_each_frame_comes_out_as_soon_as_its_last_byte_is_fed(
    batch: list[Frame], escaped: bool, sizes: list[int]
) -> None:
    wires = [encode_frame(f, escaped) for f in batch]
    ends = [sum(map(len, wires[: k + 1])) for k in range(len(wires))]
    decoder = FrameDecoder(escaped)
    out: list[Frame] = []
    fed = 0
    for piece in chunked(b"".join(wires), sizes):
        out += decoder.feed(piece)
        fed += len(piece)
        assert out == batch[: sum(end <= fed for end in ends)]


def test_feed_accepts_bytearray_and_memoryview() -> None:
    wire = encode_frame(TxStatus(1, 0))
    decoder = FrameDecoder()
    assert decoder.feed(bytearray(wire[:3])) + decoder.feed(memoryview(wire[3:])) == [
        TxStatus(1, 0)
    ]


# --- malformed frames and counters ----------------------------------------------


@pytest.mark.parametrize(
    "frame_data",
    [
        bytes([0x81]),
        bytes([0x81, 0x20, 0x01, 0x2E]),
        bytes([0x81, 0, 1, 40, 0]) + bytes(MAX_RF_DATA_LEN + 1),
        bytes([0x01, 1, 0xFF, 0xFF]),
        bytes([0x89]),
        bytes([0x89, 1]),
        bytes([0x89, 1, 0, 0]),
        bytes([0x08, 1, 0x4D]),
        bytes([0x08, 1, 0x4D, 0xD9]),
        bytes([0x88, 1, 0x4D, 0x59]),
        bytes([0x88, 1, 0xC3, 0x89, 0]),
    ],
)
def test_checksummed_but_malformed_frame_is_counted_and_skipped(frame_data: bytes) -> None:
    good = TxStatus(9, 0)
    for escaped in (False, True):
        bad = encode_frame(UnknownFrame(frame_data[0], frame_data[1:]), escaped)
        decoder = FrameDecoder(escaped)
        assert decoder.feed(bad + encode_frame(good, escaped)) == [good]
        assert decoder.malformed == 1
        assert decoder.errors == 1
        assert decoder.dropped_bytes == len(bad)


def test_unknown_frame_is_counted_and_passed_on() -> None:
    status = UnknownFrame(0x8A, b"\x06")  # modem status: coordinator started
    decoder = FrameDecoder()
    assert decoder.feed(encode_frame(status)) == [status]
    assert decoder.unknown == 1
    assert decoder.frames == 1
    assert decoder.errors == 0


def test_garbage_is_one_error_per_run_and_counted_in_bytes() -> None:
    good = encode_frame(TxStatus(1, 0))
    decoder = FrameDecoder()
    out = []
    for piece in (b"ab", b"cd", good, b"xyz", good):
        out += decoder.feed(piece)
    assert out == [TxStatus(1, 0)] * 2
    assert decoder.garbage == 2
    assert decoder.errors == 2
    assert decoder.dropped_bytes == 7


def test_stats_snapshot_matches_the_counters() -> None:
    decoder = FrameDecoder(escaped=True)
    decoder.feed(b"\x7e\x00\x00\xff" + encode_frame(TxStatus(1, 0), True))
    stats = decoder.stats
    assert stats.bad_length == 1
    assert stats.frames == 1
    assert stats.errors == decoder.errors == 1
    assert decoder.escaped


# --- handle_idle ----------------------------------------------------------------


def test_handle_idle_releases_frames_held_back_by_a_bogus_length() -> None:
    good = TxStatus(3, 0)
    decoder = FrameDecoder()
    assert decoder.feed(b"\x7e\x00\x50" + encode_frame(good)) == []  # waits for 0x50 bytes
    assert decoder.handle_idle() == [good]
    assert decoder.truncated == 1
    assert decoder.buffered == 0


def test_handle_idle_drops_a_truncated_frame() -> None:
    wire = encode_frame(RxPacket16(1, -50, 0, b"abc"), escaped=True)
    decoder = FrameDecoder(escaped=True)
    assert decoder.feed(wire[:-2]) == []
    assert decoder.handle_idle() == []
    assert decoder.truncated == 1
    assert decoder.dropped_bytes == len(wire) - 2
    assert decoder.feed(wire) == [RxPacket16(1, -50, 0, b"abc")]


def test_handle_idle_on_an_empty_decoder_does_nothing() -> None:
    decoder = FrameDecoder()
    assert decoder.handle_idle() == []
    assert decoder.errors == 0


# --- sans-I/O -------------------------------------------------------------------


def test_codec_module_imports_no_io() -> None:
    tree = ast.parse(inspect.getsource(xbee))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    assert not imported & {"asyncio", "serial", "serial_asyncio", "time", "random", "lcm"}
    assert "xbee" not in imported
