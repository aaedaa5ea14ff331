"""Our codec against the reference, python-xbee 2.3.2, byte for byte, in both API modes.

python-xbee lays out the fields (``XBee._build_command`` for the frames a host sends,
the ``XBee.api_responses`` structures for the frames a radio sends) and frames them
(``APIFrame(data, escaped).output()``); its parser is ``APIFrame.fill`` byte by
byte, ``parse`` and ``XBee._split_response``. Only its framing and field tables are
used, never its serial loop.
"""

from __future__ import annotations

from typing import Any

from hypothesis import given
from hypothesis import strategies as st
from xbee import XBee
from xbee.frame import APIFrame

from swarm.protocol.xbee import (
    MAX_FRAME_DATA_LEN,
    MAX_RF_DATA_LEN,
    AtCommand,
    AtResponse,
    Frame,
    FrameDecoder,
    FrameType,
    RxPacket16,
    TxRequest16,
    TxStatus,
    UnknownFrame,
    encode_frame,
)

REFERENCE = XBee(None)  # no serial port and no callback: no thread is started

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
rf_data = st.binary(max_size=MAX_RF_DATA_LEN)
command = st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E), min_size=2, max_size=2)
# python-xbee rewrites the value of a successful IS response into IO samples.
response_command = command.filter(lambda c: c.lower() != "is")

host_frames: st.SearchStrategy[Frame] = st.one_of(
    st.builds(TxRequest16, frame_id=u8, dest=u16, options=u8, data=rf_data),
    st.builds(AtCommand, frame_id=u8, command=command, parameter=st.binary(max_size=20)),
)
radio_frames: st.SearchStrategy[Frame] = st.one_of(
    st.builds(RxPacket16, source=u16, rssi_dbm=st.integers(-255, 0), options=u8, data=rf_data),
    st.builds(TxStatus, frame_id=u8, status=u8),
    st.builds(
        AtResponse,
        frame_id=u8,
        command=response_command,
        status=u8,
        value=st.binary(max_size=20),
    ),
)
unknown_frames = st.builds(
    UnknownFrame,
    frame_type=u8.filter(lambda t: t not in {int(k) for k in FrameType}),
    data=st.binary(max_size=MAX_FRAME_DATA_LEN - 1),
)
all_frames = st.one_of(host_frames, radio_frames, unknown_frames)


def _byte(value: int) -> bytes:
    return bytes((value,))


def _build_response(type_byte: int, fields: dict[str, bytes]) -> bytes:
    """Frame data laid out by python-xbee's ``api_responses`` table."""
    packet = _byte(type_byte)
    for field in REFERENCE.api_responses[_byte(type_byte)]["structure"]:
        value = fields[field["name"]]
        assert field["len"] is None or len(value) == field["len"]
        packet += value
    return bytes(packet)


def reference_frame_data(frame: Frame) -> bytes:
    """The frame data python-xbee's own tables give for the fields of ``frame``."""
    if isinstance(frame, TxRequest16):
        return bytes(
            REFERENCE._build_command(
                "tx",
                frame_id=_byte(frame.frame_id),
                dest_addr=frame.dest.to_bytes(2, "big"),
                options=_byte(frame.options),
                data=frame.data,
            )
        )
    if isinstance(frame, AtCommand):
        return bytes(
            REFERENCE._build_command(
                "at",
                frame_id=_byte(frame.frame_id),
                command=frame.command,
                parameter=frame.parameter,
            )
        )
    if isinstance(frame, RxPacket16):
        fields = {
            "source_addr": frame.source.to_bytes(2, "big"),
            "rssi": _byte(-frame.rssi_dbm),
            "options": _byte(frame.options),
            "rf_data": frame.data,
        }
        return _build_response(0x81, fields)
    if isinstance(frame, TxStatus):
        return _build_response(
            0x89, {"frame_id": _byte(frame.frame_id), "status": _byte(frame.status)}
        )
    if isinstance(frame, AtResponse):
        fields = {
            "frame_id": _byte(frame.frame_id),
            "command": frame.command.encode("ascii"),
            "status": _byte(frame.status),
            "parameter": frame.value,
        }
        return _build_response(0x88, fields)
    return _byte(frame.frame_type) + frame.data


def reference_wire(frame: Frame, escaped: bool) -> bytes:
    return bytes(APIFrame(reference_frame_data(frame), escaped=escaped).output())


def reference_parse(wire: bytes, escaped: bool) -> bytes:
    """python-xbee's parser on one whole frame: its frame data."""
    frame = APIFrame(escaped=escaped)
    for k in range(len(wire)):
        frame.fill(wire[k : k + 1])
    assert frame.remaining_bytes() == 0
    frame.parse()
    return bytes(frame.data)


def from_reference(info: dict[str, Any]) -> Frame:
    """Our value for a dictionary from python-xbee's ``_split_response``."""
    if info["id"] == "rx":
        return RxPacket16(
            source=int.from_bytes(info["source_addr"], "big"),
            rssi_dbm=-info["rssi"][0],
            options=info["options"][0],
            data=info.get("rf_data", b""),
        )
    if info["id"] == "tx_status":
        return TxStatus(frame_id=info["frame_id"][0], status=info["status"][0])
    assert info["id"] == "at_response"
    return AtResponse(
        frame_id=info["frame_id"][0],
        command=info["command"].decode("ascii"),
        status=info["status"][0],
        value=info.get("parameter", b""),
    )


@given(frame=all_frames, escaped=st.booleans())
def test_our_encoding_equals_python_xbee(frame: Frame, escaped: bool) -> None:
    assert encode_frame(frame, escaped) == reference_wire(frame, escaped)


@given(frame=all_frames, escaped=st.booleans())
def test_python_xbee_bytes_decode_to_the_same_fields(frame: Frame, escaped: bool) -> None:
    decoder = FrameDecoder(escaped)
    assert decoder.feed(reference_wire(frame, escaped)) == [frame]
    assert decoder.errors == 0


@given(frame=radio_frames, escaped=st.booleans())
def test_python_xbee_splits_our_radio_frames_into_the_same_fields(
    frame: Frame, escaped: bool
) -> None:
    data = reference_parse(encode_frame(frame, escaped), escaped)
    assert from_reference(REFERENCE._split_response(data)) == frame


@given(frame=st.one_of(host_frames, unknown_frames), escaped=st.booleans())
def test_python_xbee_parses_our_other_frames_into_the_same_frame_data(
    frame: Frame, escaped: bool
) -> None:
    # python-xbee refuses to split frames a host sends (CommandFrameException) and
    # frames it has no table for, so compare the frame data it recovers.
    assert reference_parse(encode_frame(frame, escaped), escaped) == reference_frame_data(frame)


@given(
    batch=st.lists(all_frames, max_size=10),
    escaped=st.booleans(),
    sizes=st.lists(st.integers(1, 50), min_size=1, max_size=4),
)
def test_a_python_xbee_stream_decodes_in_any_chunking(
    batch: list[Frame], escaped: bool, sizes: list[int]
) -> None:
    stream = b"".join(reference_wire(f, escaped) for f in batch)
    decoder = FrameDecoder(escaped)
    out: list[Frame] = []
    pos = k = 0
    while pos < len(stream):
        size = sizes[k % len(sizes)]
        out += decoder.feed(stream[pos : pos + size])
        pos += size
        k += 1
    assert out == batch
    assert decoder.errors == 0
    assert decoder.buffered == 0
