"""XBee Series 1 (802.15.4) API frames and their codec, in one namespace.

The frame values, constants and :func:`encode_frame` are defined in
:mod:`swarm.protocol.xbee_frames`; the incremental :class:`FrameDecoder` (with
:class:`DecoderStats`) in :mod:`swarm.protocol.xbee_decoder`. Their guarantees are
stated there. Both are sans-I/O.
"""

from swarm.protocol.xbee_decoder import DecoderStats, FrameDecoder
from swarm.protocol.xbee_frames import (
    BROADCAST_ADDRESS,
    ESCAPE_BYTE,
    MAX_FRAME_DATA_LEN,
    MAX_RF_DATA_LEN,
    RX_OPTION_ADDRESS_BROADCAST,
    RX_OPTION_PAN_BROADCAST,
    START_BYTE,
    TX_OPTION_DISABLE_ACK,
    TX_OPTION_PAN_BROADCAST,
    AtCommand,
    AtResponse,
    AtStatusCode,
    Frame,
    FrameType,
    RxPacket16,
    TxRequest16,
    TxStatus,
    TxStatusCode,
    UnknownFrame,
    encode_frame,
)

__all__ = [
    "BROADCAST_ADDRESS",
    "ESCAPE_BYTE",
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
    "DecoderStats",
    "Frame",
    "FrameDecoder",
    "FrameType",
    "RxPacket16",
    "TxRequest16",
    "TxStatus",
    "TxStatusCode",
    "UnknownFrame",
    "encode_frame",
]
