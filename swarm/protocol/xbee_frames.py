"""XBee Series 1 (802.15.4) API frames: values, constants and the encoder.

Import these names from :mod:`swarm.protocol.xbee`, which also holds the decoder.

Theory of operation
-------------------
An API frame on the serial line is ``7E``, a big-endian 16-bit length counting the
frame data, the frame data (a frame-type byte, then the fields of that type) and a
checksum byte, ``0xFF - (sum of frame data & 0xFF)``. In API mode 2 (``escaped=True``)
every ``7E 7D 11 13`` after the start byte, length and checksum included, is sent as
``7D`` followed by the byte XOR ``0x20``.

Five frame types become their own values: :class:`TxRequest16` (0x01),
:class:`RxPacket16` (0x81), :class:`TxStatus` (0x89), :class:`AtCommand` (0x08) and
:class:`AtResponse` (0x88). Every other type is an :class:`UnknownFrame`.
:func:`encode_frame` turns a value into bytes. The incremental decoder that turns
bytes back into values, :class:`FrameDecoder` (with :class:`DecoderStats`), lives in
:mod:`swarm.protocol.xbee_decoder`. The module does no I/O and keeps no clock.

Guaranteed
----------
- :func:`encode_frame` either returns one whole API frame (start byte, length, frame
  data, checksum; escaped in mode 2) or raises
  :class:`~swarm.errors.LocalProtocolError`: for a field out of range, an AT command
  that is not two ASCII characters, more than :data:`MAX_RF_DATA_LEN` (100) bytes of
  RF data, or more than :data:`MAX_FRAME_DATA_LEN` (128) bytes of frame data.

Not guaranteed
--------------
- Field values are checked only by :func:`encode_frame` (ranges, ASCII command,
  payload size). Constructing an out-of-range value is not refused.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass
from typing import TypeAlias

from swarm.errors import LocalProtocolError

__all__ = [
    "BROADCAST_ADDRESS",
    "MAX_FRAME_DATA_LEN",
    "MAX_RF_DATA_LEN",
    "RX_OPTION_ADDRESS_BROADCAST",
    "RX_OPTION_PAN_BROADCAST",
    "START_BYTE",
    "TX_OPTION_DISABLE_ACK",
    "TX_OPTION_PAN_BROADCAST",
    "AtCommand",
    "AtResponse",
    "AtStatusCode",
    "Frame",
    "FrameType",
    "RxPacket16",
    "TxRequest16",
    "TxStatus",
    "TxStatusCode",
    "UnknownFrame",
    "encode_frame",
]

START_BYTE = 0x7E
ESCAPE_BYTE = 0x7D
BROADCAST_ADDRESS = 0xFFFF
MAX_RF_DATA_LEN = 100
"""The most RF data bytes one TX request or RX packet carries (Series 1)."""
MAX_FRAME_DATA_LEN = 128
"""The largest length field the decoder accepts (frame data incl. the type byte)."""

TX_OPTION_DISABLE_ACK = 0x01
TX_OPTION_PAN_BROADCAST = 0x04
RX_OPTION_ADDRESS_BROADCAST = 0x02
RX_OPTION_PAN_BROADCAST = 0x04


class FrameType(enum.IntEnum):
    """The API frame-type byte of the frames this module decodes into values."""

    TX_REQUEST_16 = 0x01
    AT_COMMAND = 0x08
    RX_PACKET_16 = 0x81
    AT_RESPONSE = 0x88
    TX_STATUS = 0x89


class TxStatusCode(enum.IntEnum):
    """Status of a TX status frame (0x89)."""

    SUCCESS = 0
    NO_ACK = 1
    CCA_FAILURE = 2
    PURGED = 3


class AtStatusCode(enum.IntEnum):
    """Status of an AT command response (0x88)."""

    OK = 0
    ERROR = 1
    INVALID_COMMAND = 2
    INVALID_PARAMETER = 3


@dataclass(frozen=True, slots=True)
class TxRequest16:
    """Send ``data`` (at most 100 bytes) to 16-bit address ``dest`` (0xFFFF broadcasts).

    A ``frame_id`` of 0 asks the radio for no :class:`TxStatus`.
    """

    frame_id: int
    dest: int
    options: int
    data: bytes


@dataclass(frozen=True, slots=True)
class RxPacket16:
    """``data`` received from 16-bit address ``source``; ``rssi_dbm`` is 0 or negative."""

    source: int
    rssi_dbm: int
    options: int
    data: bytes


@dataclass(frozen=True, slots=True)
class TxStatus:
    """The outcome of the :class:`TxRequest16` with the same ``frame_id``."""

    frame_id: int
    status: int


@dataclass(frozen=True, slots=True)
class AtCommand:
    """Run AT ``command`` (two ASCII characters); an empty ``parameter`` reads it."""

    frame_id: int
    command: str
    parameter: bytes


@dataclass(frozen=True, slots=True)
class AtResponse:
    """The answer to the :class:`AtCommand` with the same ``frame_id``."""

    frame_id: int
    command: str
    status: int
    value: bytes


@dataclass(frozen=True, slots=True)
class UnknownFrame:
    """A frame of any other type; ``data`` is the frame data after the type byte."""

    frame_type: int
    data: bytes


Frame: TypeAlias = TxRequest16 | RxPacket16 | TxStatus | AtCommand | AtResponse | UnknownFrame


# --- encoding -------------------------------------------------------------------

_U8 = 0xFF
_U16 = 0xFFFF
_HEAD_TX16 = struct.Struct(">BBHB")
_HEAD_RX16 = struct.Struct(">BHBB")


def _check(name: str, value: int, high: int) -> None:
    if not 0 <= value <= high:
        raise LocalProtocolError(f"{name}={value!r} is outside 0..{high:#x}")


def _check_rf_data(data: bytes) -> None:
    if len(data) > MAX_RF_DATA_LEN:
        raise LocalProtocolError(
            f"RF payload of {len(data)} bytes exceeds the {MAX_RF_DATA_LEN}-byte maximum"
        )


def _command_bytes(command: str) -> bytes:
    if len(command) != 2 or not command.isascii():
        raise LocalProtocolError(f"AT command {command!r} is not two ASCII characters")
    return command.encode("ascii")


def _encode_body(frame: Frame) -> bytes:
    """The frame data (type byte and fields) of ``frame``, after range checks."""
    if isinstance(frame, RxPacket16):
        _check("source", frame.source, _U16)
        _check("-rssi_dbm", -frame.rssi_dbm, _U8)
        _check("options", frame.options, _U8)
        _check_rf_data(frame.data)
        head = _HEAD_RX16.pack(0x81, frame.source, -frame.rssi_dbm, frame.options)
        return head + frame.data
    if isinstance(frame, TxRequest16):
        _check("frame_id", frame.frame_id, _U8)
        _check("dest", frame.dest, _U16)
        _check("options", frame.options, _U8)
        _check_rf_data(frame.data)
        return _HEAD_TX16.pack(0x01, frame.frame_id, frame.dest, frame.options) + frame.data
    if isinstance(frame, TxStatus):
        _check("frame_id", frame.frame_id, _U8)
        _check("status", frame.status, _U8)
        return bytes((0x89, frame.frame_id, frame.status))
    if isinstance(frame, AtCommand):
        _check("frame_id", frame.frame_id, _U8)
        return bytes((0x08, frame.frame_id)) + _command_bytes(frame.command) + frame.parameter
    if isinstance(frame, AtResponse):
        _check("frame_id", frame.frame_id, _U8)
        _check("status", frame.status, _U8)
        command = _command_bytes(frame.command)
        return bytes((0x88, frame.frame_id)) + command + bytes((frame.status,)) + frame.value
    if isinstance(frame, UnknownFrame):
        _check("frame_type", frame.frame_type, _U8)
        return bytes((frame.frame_type,)) + frame.data
    raise LocalProtocolError(f"not an XBee frame: {frame!r}")


def _escape(raw: bytes) -> bytes:
    # 7D first, so the escape bytes inserted afterwards are never escaped again.
    return (
        raw.replace(b"\x7d", b"\x7d\x5d")
        .replace(b"\x7e", b"\x7d\x5e")
        .replace(b"\x11", b"\x7d\x31")
        .replace(b"\x13", b"\x7d\x33")
    )


def encode_frame(frame: Frame, escaped: bool = False) -> bytes:
    """The API frame for ``frame``; ``escaped=True`` for API mode 2.

    Raises :class:`~swarm.errors.LocalProtocolError` for a field out of range, an AT
    command that is not two ASCII characters, more than 100 bytes of RF data, or more
    than :data:`MAX_FRAME_DATA_LEN` bytes of frame data.
    """
    body = _encode_body(frame)
    if len(body) > MAX_FRAME_DATA_LEN:
        raise LocalProtocolError(
            f"frame data of {len(body)} bytes exceeds the {MAX_FRAME_DATA_LEN}-byte maximum"
        )
    rest = struct.pack(">H", len(body)) + body + bytes((0xFF - (sum(body) & 0xFF),))
    if escaped:
        rest = _escape(rest)
    return b"\x7e" + rest
