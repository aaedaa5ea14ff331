"""The compact, versioned binary encoding of :class:`~swarm.protocol.message.Message`.

Layout of version 1 (big-endian)::

    0   1   version << 4 | flags        (flag bit 0: authenticated)
    1   1   kind
    2   2   src
    4   2   dst
    6   4   epoch
    10  4   seq
    14  n   payload
    --- authenticated only ---
    14+n 8  sender counter: sender's own epoch << 32 | count within that epoch
    22+n 8  HMAC-SHA256 over everything before it, truncated to 8 bytes

Guaranteed:

- ``decode(encode(m, key), key) == m`` for every valid message, with and without a key.
- Every encoded message fits one XBee Series 1 frame (100 bytes); :func:`encode`
  refuses anything larger with :class:`~swarm.errors.LocalProtocolError`.
- :func:`decode` raises only :class:`~swarm.errors.ProtocolError` subclasses,
  whatever bytes it is given: :class:`~swarm.errors.DecodeError` for malformed
  bytes, :class:`~swarm.errors.AuthenticationError` for a tag that does not verify
  (forged or tampered) and :class:`~swarm.errors.ReplayError` for a counter already
  seen or older than the replay window. Rejections are counted in the
  :class:`SwarmKey`; a rejected message is never returned.

Not guaranteed: confidentiality (use the XBee's AES for that), or protection
against a replay across a restart of the *receiver* (its replay windows are in
memory). A sender must restart with a greater epoch, or its counters would repeat
and its messages be rejected as replays.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass, field

from swarm.errors import (
    AuthenticationError,
    ConfigError,
    DecodeError,
    LocalProtocolError,
    ReplayError,
)
from swarm.protocol.message import (
    BROADCAST,
    MAX_ADDRESS,
    MAX_EPOCH,
    MAX_SEQ,
    Kind,
    Message,
)

__all__ = [
    "HEADER_BYTES",
    "MAX_ENCODED_BYTES",
    "MAX_PAYLOAD_AUTHENTICATED",
    "MAX_PAYLOAD_UNAUTHENTICATED",
    "TRAILER_BYTES",
    "VERSION",
    "SwarmKey",
    "check_message",
    "decode",
    "encode",
]

VERSION = 1
MAX_ENCODED_BYTES = 100
"""XBee Series 1 RF payload limit."""

_HEADER = struct.Struct(">BBHHII")
HEADER_BYTES = _HEADER.size
_COUNTER = struct.Struct(">Q")
TAG_BYTES = 8
TRAILER_BYTES = _COUNTER.size + TAG_BYTES
MAX_PAYLOAD_UNAUTHENTICATED = MAX_ENCODED_BYTES - HEADER_BYTES
MAX_PAYLOAD_AUTHENTICATED = MAX_PAYLOAD_UNAUTHENTICATED - TRAILER_BYTES

_FLAG_AUTHENTICATED = 0x01
_KNOWN_FLAGS = _FLAG_AUTHENTICATED
_KINDS = {k.value: k for k in Kind}
_REPLAY_WINDOW = 64
_MIN_SECRET_BYTES = 16


@dataclass
class _ReplayWindow:
    """Highest counter seen from one sender, and a bitmap of the ones just below it."""

    highest: int = -1
    bitmap: int = 0

    def check_and_record(self, counter: int) -> bool:
        if counter > self.highest:
            shift = counter - self.highest
            if shift >= _REPLAY_WINDOW:
                self.bitmap = 1
            else:
                self.bitmap = ((self.bitmap << shift) | 1) & ((1 << _REPLAY_WINDOW) - 1)
            self.highest = counter
            return True
        offset = self.highest - counter
        if offset >= _REPLAY_WINDOW or self.bitmap & (1 << offset):
            return False
        self.bitmap |= 1 << offset
        return True


@dataclass
class SwarmKey:
    """A bot's authentication context: the shared swarm secret and its counters.

    Each bot holds one. It numbers the messages the bot sends (``epoch`` is the bot's
    own, increasing boot epoch) and keeps a replay window per sender for the
    messages it receives. ``forged`` and ``replayed`` count rejections.
    """

    secret: bytes
    epoch: int
    forged: int = 0
    replayed: int = 0
    _sent: int = field(default=0, repr=False)
    _windows: dict[int, _ReplayWindow] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.secret, bytes) or len(self.secret) < _MIN_SECRET_BYTES:
            raise ConfigError(f"a swarm key needs at least {_MIN_SECRET_BYTES} bytes of secret")
        if not 0 <= self.epoch <= MAX_EPOCH:
            raise ConfigError(f"key epoch must be 0..{MAX_EPOCH}, got {self.epoch}")

    def _next_counter(self) -> int:
        if self._sent >= 0xFFFF_FFFF:
            raise LocalProtocolError("message counter exhausted for this epoch; restart the bot")
        self._sent += 1
        return (self.epoch << 32) | self._sent

    def _tag(self, data: bytes) -> bytes:
        return hmac.new(self.secret, data, hashlib.sha256).digest()[:TAG_BYTES]


def check_message(msg: Message, max_payload: int = MAX_PAYLOAD_UNAUTHENTICATED) -> None:
    """Raise :class:`LocalProtocolError` unless ``msg`` can be put on the air."""
    if not isinstance(msg.kind, Kind):
        raise LocalProtocolError(f"kind must be a Kind, got {msg.kind!r}")
    if not 0 <= msg.src <= MAX_ADDRESS:
        raise LocalProtocolError(f"src must be 0..{MAX_ADDRESS:#x}, got {msg.src!r}")
    if msg.dst == BROADCAST:
        if msg.kind is not Kind.BEACON:
            raise LocalProtocolError(f"{msg.kind.name} cannot be broadcast")
    elif not 0 <= msg.dst <= MAX_ADDRESS:
        raise LocalProtocolError(f"dst must be 0..{MAX_ADDRESS:#x} or broadcast, got {msg.dst!r}")
    if not 0 <= msg.epoch <= MAX_EPOCH:
        raise LocalProtocolError(f"epoch must be 0..{MAX_EPOCH}, got {msg.epoch!r}")
    low = 0 if msg.kind is Kind.BEACON else 1
    if not low <= msg.seq <= MAX_SEQ:
        raise LocalProtocolError(f"{msg.kind.name} seq must be {low}..{MAX_SEQ}, got {msg.seq!r}")
    if not isinstance(msg.payload, bytes):
        raise LocalProtocolError(f"payload must be bytes, got {type(msg.payload).__name__}")
    if len(msg.payload) > max_payload:
        raise LocalProtocolError(
            f"payload of {len(msg.payload)} bytes does not fit one XBee frame "
            f"(at most {max_payload} bytes here)"
        )


def encode(msg: Message, key: SwarmKey | None = None) -> bytes:
    """Encode ``msg``; with ``key``, append the sender counter and tag."""
    if key is not None and not isinstance(key, SwarmKey):
        raise LocalProtocolError("key must be a SwarmKey (the secret with its counters)")
    limit = MAX_PAYLOAD_AUTHENTICATED if key is not None else MAX_PAYLOAD_UNAUTHENTICATED
    check_message(msg, limit)
    flags = _FLAG_AUTHENTICATED if key is not None else 0
    head = _HEADER.pack(VERSION << 4 | flags, msg.kind.value, msg.src, msg.dst, msg.epoch, msg.seq)
    body = head + msg.payload
    if key is None:
        return body
    body += _COUNTER.pack(key._next_counter())
    return body + key._tag(body)


def decode(data: bytes, key: SwarmKey | None = None) -> Message:
    """Decode one message; see the module docstring for what is rejected."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise DecodeError(f"expected bytes, got {type(data).__name__}")
    try:
        view = bytes(data)
    except (TypeError, ValueError) as exc:
        raise DecodeError(f"expected bytes, got {type(data).__name__}") from exc
    if len(view) < HEADER_BYTES:
        raise DecodeError(f"message of {len(view)} bytes is shorter than its header")
    if len(view) > MAX_ENCODED_BYTES:
        raise DecodeError(f"message of {len(view)} bytes exceeds one XBee frame")
    first, kind_code, src, dst, epoch, seq = _HEADER.unpack_from(view)
    version, flags = first >> 4, first & 0x0F
    try:
        if version != VERSION:
            raise DecodeError(f"unsupported message version {version} (this is version {VERSION})")
        if flags & ~_KNOWN_FLAGS:
            raise DecodeError(f"unknown message flags {flags:#x}")
        if key is not None and not flags & _FLAG_AUTHENTICATED:
            raise AuthenticationError("unauthenticated message while a swarm key is configured")
    except (DecodeError, AuthenticationError):
        if key is not None:
            key.forged += 1
        raise
    authenticated = bool(flags & _FLAG_AUTHENTICATED)
    if key is None and authenticated:
        raise AuthenticationError("authenticated message but no swarm key is configured")
    end = len(view)
    if key is not None:
        end = _verify(view, src, key)
    kind = _KINDS.get(kind_code)
    if kind is None:
        raise DecodeError(f"unknown message kind {kind_code}")
    msg = Message(kind, src, dst, seq, epoch, view[HEADER_BYTES:end])
    try:
        check_message(msg)
    except LocalProtocolError as exc:
        raise DecodeError(f"invalid message: {exc}") from exc
    return msg


def _verify(view: bytes, src: int, key: SwarmKey) -> int:
    end = len(view) - TRAILER_BYTES
    if end < HEADER_BYTES:
        key.forged += 1
        raise AuthenticationError("authenticated message too short for its trailer")
    if not hmac.compare_digest(key._tag(view[: end + _COUNTER.size]), view[-TAG_BYTES:]):
        key.forged += 1
        raise AuthenticationError(f"bad authentication tag on a message claiming src {src}")
    (counter,) = _COUNTER.unpack_from(view, end)
    window = key._windows.setdefault(src, _ReplayWindow())
    if not window.check_and_record(counter):
        key.replayed += 1
        raise ReplayError(f"replayed message from src {src} (counter {counter:#x})")
    return end
