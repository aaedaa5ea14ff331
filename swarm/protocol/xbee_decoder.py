"""Incremental decoder for XBee Series 1 API frames: bytes in, frame values out.

Theory of operation
-------------------
The framing and the frame values are those of :mod:`swarm.protocol.xbee`. A
:class:`FrameDecoder` turns bytes, fed in chunks of any size, into those values:
:class:`~swarm.protocol.xbee.TxRequest16`, :class:`~swarm.protocol.xbee.RxPacket16`,
:class:`~swarm.protocol.xbee.TxStatus`, :class:`~swarm.protocol.xbee.AtCommand`,
:class:`~swarm.protocol.xbee.AtResponse`, and for every other type an
:class:`~swarm.protocol.xbee.UnknownFrame`, counted and passed on. The module does no
I/O and keeps no clock: the caller feeds bytes and, when the line has been quiet, may
say so with :meth:`FrameDecoder.handle_idle`. :class:`DecoderStats` is a snapshot of
the decoder's counters. Both are re-exported by :mod:`swarm.protocol.xbee`.

Guaranteed
----------
- ``feed`` never raises on any bytes and always returns. A call costs time linear
  in the bytes it holds (times at most 128 when many candidates fail).
- A frame comes out of the call that delivers its last byte (in mode 1, unless an
  earlier incomplete candidate holds it back: see below).
- The buffer stays bounded: after any call at most :attr:`FrameDecoder.max_buffered`
  bytes are held (131 in mode 1, 262 in mode 2). A length of 0, or above
  :data:`~swarm.protocol.xbee.MAX_FRAME_DATA_LEN` (128; the largest Series 1 frame
  has 111 bytes of frame data), is refused at once, so 0x7FFF or 0xFFFF never makes
  the decoder wait.
- Resynchronisation: after a bad length, a bad checksum, a bad escape or (mode 2) a
  truncated frame, the decoder rescans from the byte after the failed start byte, so
  a stray start byte in garbage cannot swallow a following intact frame. A frame
  whose checksum passes but whose data does not fit its type (too short, or the
  wrong size for a fixed-size type, or a command that is not ASCII) is *malformed*:
  it is counted and skipped whole.
- The result does not depend on how the bytes are split into chunks: the same
  frames come out, in order, and every counter ends with the same value.
- Every frame the decoder returns is accepted by
  :func:`~swarm.protocol.xbee.encode_frame`; in mode 1 it re-encodes to the exact
  bytes received.
- In mode 2 a raw ``7E`` always starts a frame, so an incomplete frame is abandoned
  as *truncated* as soon as the next start byte arrives.

Not guaranteed
--------------
- In mode 1 the payload may hold ``7E``, so framing is a guess that the checksum
  confirms. One bogus start byte in 256 whose bytes happen to pass the checksum is
  decoded as a frame, and it can swallow the bytes of a real frame that overlaps it.
- In mode 1 an incomplete candidate (a truncated frame, or a stray start byte with
  a plausible length) holds back the frames after it until enough bytes arrive to
  refute it, or until :meth:`FrameDecoder.handle_idle` is called.
- Unknown status codes are passed on as plain ``int``; known ones are enum members.
- In mode 2 an unescaped ``11`` or ``13`` inside a frame is accepted as data.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarm.protocol.xbee_frames import (
    ESCAPE_BYTE,
    MAX_FRAME_DATA_LEN,
    MAX_RF_DATA_LEN,
    START_BYTE,
    AtCommand,
    AtResponse,
    AtStatusCode,
    Frame,
    RxPacket16,
    TxRequest16,
    TxStatus,
    TxStatusCode,
    UnknownFrame,
)

__all__ = ["DecoderStats", "FrameDecoder"]


@dataclass(frozen=True, slots=True)
class DecoderStats:
    """A snapshot of a decoder's counters.

    ``errors`` is the sum of the error counters: ``bad_length``, ``bad_checksum``,
    ``bad_escape``, ``truncated``, ``malformed`` and ``garbage`` (one per run of stray
    bytes that does not follow a failed frame). ``dropped_bytes`` counts every byte
    that went into no returned frame, failed start bytes included.
    """

    frames: int
    unknown: int
    bad_length: int
    bad_checksum: int
    bad_escape: int
    truncated: int
    malformed: int
    garbage: int
    dropped_bytes: int

    @property
    def errors(self) -> int:
        return (
            self.bad_length
            + self.bad_checksum
            + self.bad_escape
            + self.truncated
            + self.malformed
            + self.garbage
        )


# --- decoding -------------------------------------------------------------------

_TX_STATUS: dict[int, int] = {int(code): code for code in TxStatusCode}
_AT_STATUS: dict[int, int] = {int(code): code for code in AtStatusCode}
_UNESCAPED: dict[int, bytes] = {b ^ 0x20: bytes((b,)) for b in (0x7E, 0x7D, 0x11, 0x13)}


_new = object.__new__
_set_rx_source, _set_rx_rssi, _set_rx_options, _set_rx_data = (
    RxPacket16.__dict__[name].__set__ for name in ("source", "rssi_dbm", "options", "data")
)


def _decode_other(body: bytes) -> Frame | None:
    """The value for frame data ``body`` (type byte first) of any type but a well-sized
    0x81 (see FrameDecoder._accept); None if malformed."""
    t = body[0]
    size = len(body)
    if t == 0x81:
        return None  # an RxPacket16 of the wrong size
    if t == 0x89:
        if size != 3:
            return None
        return TxStatus(body[1], _TX_STATUS.get(body[2], body[2]))
    if t == 0x01:
        if not 5 <= size <= 5 + MAX_RF_DATA_LEN:
            return None
        return TxRequest16(body[1], (body[2] << 8) | body[3], body[4], body[5:])
    if t == 0x88:
        if size < 5 or not body[2:4].isascii():
            return None
        return AtResponse(
            body[1], body[2:4].decode("ascii"), _AT_STATUS.get(body[4], body[4]), body[5:]
        )
    if t == 0x08:
        if size < 4 or not body[2:4].isascii():
            return None
        return AtCommand(body[1], body[2:4].decode("ascii"), body[4:])
    return UnknownFrame(t, body[1:])


def _unescape_all(raw: bytes) -> bytes:
    """Undo every valid escape in ``raw``; 7D 5D last, so no 7D it yields is reread.

    Exact only when every 7D in ``raw`` leads a valid escape, that is when ``raw``
    holds as many 7D bytes as the result is shorter.
    """
    return (
        raw.replace(b"\x7d\x5e", b"\x7e")
        .replace(b"\x7d\x31", b"\x11")
        .replace(b"\x7d\x33", b"\x13")
        .replace(b"\x7d\x5d", b"\x7d")
    )


def _unescape(raw: bytes, r: int, want: int, closed: bool) -> tuple[bytes, int, bool]:
    """Unescape up to ``want`` bytes of ``raw`` from index ``r``, one escape at a time.

    Returns ``(out, end, ok)``: ``end`` is the index after the last raw byte used; a
    short ``out`` means ``raw`` ran out. ``ok`` is False for an invalid escape, or for a
    lone 7D at the end of a ``closed`` candidate (one a start byte follows).
    """
    parts: list[bytes] = []
    need = want
    n = len(raw)
    while need:
        stop = min(n, r + need)
        k = raw.find(ESCAPE_BYTE, r, stop)
        if k < 0:
            parts.append(raw[r:stop])
            r = stop
            break
        parts.append(raw[r:k])
        need -= k - r
        if k + 1 >= n:
            return b"".join(parts), k, not closed
        plain = _UNESCAPED.get(raw[k + 1])
        if plain is None:
            return b"", k, False
        parts.append(plain)
        need -= 1
        r = k + 2
    return b"".join(parts), r, True


_OK = "ok"
_INCOMPLETE = "incomplete"
_BAD_LENGTH = "bad length"
_BAD_CHECKSUM = "bad checksum"
_BAD_ESCAPE = "bad escape"


def _judge_escaped(raw: bytes, closed: bool) -> tuple[str, bytes, int]:
    """Judge a mode-2 candidate: ``raw`` is every byte after its start byte, up to the
    next start byte (``closed``) or the end of the buffer.

    Returns ``(verdict, frame data, raw bytes used)``; the last two mean something only
    for ``_OK``. This is the careful path; ``FrameDecoder`` tries a faster one first.
    """
    head, r, ok = _unescape(raw, 0, 2, closed)
    if not ok:
        return _BAD_ESCAPE, b"", 0
    if len(head) < 2:
        return _INCOMPLETE, b"", 0
    length = (head[0] << 8) | head[1]
    if length == 0 or length > MAX_FRAME_DATA_LEN:
        return _BAD_LENGTH, b"", 0
    rest, r, ok = _unescape(raw, r, length + 1, closed)
    if not ok:
        return _BAD_ESCAPE, b"", 0
    if len(rest) <= length:
        return _INCOMPLETE, b"", 0
    if sum(rest) & 0xFF != 0xFF:
        return _BAD_CHECKSUM, b"", 0
    return _OK, rest[:-1], r


class FrameDecoder:
    """Incremental decoder: ``feed`` it bytes, take frames out. See the module docstring.

    Counters (``frames``, ``unknown``, ``bad_length``, ``bad_checksum``,
    ``bad_escape``, ``truncated``, ``malformed``, ``garbage``, ``dropped_bytes``) are
    public attributes; :attr:`errors` is their error total and :attr:`stats` a
    snapshot.
    """

    __slots__ = (
        "_buf",
        "_clean",
        "_escaped",
        "_need",
        "bad_checksum",
        "bad_escape",
        "bad_length",
        "dropped_bytes",
        "frames",
        "garbage",
        "malformed",
        "truncated",
        "unknown",
    )

    def __init__(self, escaped: bool = False) -> None:
        self._escaped = escaped
        self._buf = b""
        self._need = 0  # fewer buffered bytes than this cannot complete the pending frame
        self._clean = True  # the last thing consumed was a good frame (or nothing)
        self.frames = 0
        self.unknown = 0
        self.bad_length = 0
        self.bad_checksum = 0
        self.bad_escape = 0
        self.truncated = 0
        self.malformed = 0
        self.garbage = 0
        self.dropped_bytes = 0

    @property
    def escaped(self) -> bool:
        """True in API mode 2."""
        return self._escaped

    @property
    def buffered(self) -> int:
        """How many bytes are held, waiting for the rest of a frame."""
        return len(self._buf)

    @property
    def max_buffered(self) -> int:
        """The most bytes ever held between calls."""
        if self._escaped:
            return 2 * (MAX_FRAME_DATA_LEN + 3)
        return MAX_FRAME_DATA_LEN + 3

    @property
    def errors(self) -> int:
        """Every error so far: bad lengths, checksums, escapes, truncated, malformed, garbage."""
        return self.stats.errors

    @property
    def stats(self) -> DecoderStats:
        return DecoderStats(
            frames=self.frames,
            unknown=self.unknown,
            bad_length=self.bad_length,
            bad_checksum=self.bad_checksum,
            bad_escape=self.bad_escape,
            truncated=self.truncated,
            malformed=self.malformed,
            garbage=self.garbage,
            dropped_bytes=self.dropped_bytes,
        )

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Add ``data`` and return every frame it completes, in order. Never raises."""
        chunk = data if isinstance(data, bytes) else bytes(data)
        if not self._buf:
            buf = chunk
        else:  # a frame is pending; _need is meaningful
            buf = self._buf + chunk
            # Still too short for the pending frame: skip the rescan. In mode 2 only
            # if no start byte (truncation) or escape (maybe a bad one) arrived.
            if len(buf) < self._need and not (
                self._escaped and (START_BYTE in chunk or ESCAPE_BYTE in chunk)
            ):
                self._buf = buf
                return []
        out: list[Frame] = []
        self._buf = buf[self._scan(buf, out) :]
        return out

    def handle_idle(self) -> list[Frame]:
        """The line has been quiet longer than a frame takes: drop the incomplete frame.

        Each incomplete candidate still held is counted as truncated and the bytes
        after its start byte are rescanned, so frames it held back come out. Afterwards
        nothing is buffered. Calling it while a real frame is still arriving loses that
        frame.
        """
        out: list[Frame] = []
        data = self._buf
        while data:
            data = data[self._scan(data, out) :]
            if data:  # data[0] is the start byte of an incomplete candidate
                self.truncated += 1
                self._fail()
                data = data[1:]
        self._buf = b""
        self._need = 0
        return out

    def _scan(self, data: bytes, out: list[Frame]) -> int:
        if self._escaped:
            return self._scan_escaped(data, out)
        return self._scan_plain(data, out)

    def _skip(self, count: int) -> None:
        self.dropped_bytes += count
        if self._clean:
            self.garbage += 1
            self._clean = False

    def _fail(self) -> None:
        self.dropped_bytes += 1
        self._clean = False

    def _accept(self, body: bytes, size: int, out: list[Frame]) -> None:
        """Decode checksummed frame data ``body`` (``size`` raw bytes) into ``out``."""
        self._clean = True
        self.frames += 1
        if body[0] == 0x81 and 5 <= len(body) <= 5 + MAX_RF_DATA_LEN:
            # The beacon path: filling the slots directly is twice as fast as the
            # frozen dataclass __init__, which calls object.__setattr__ per field.
            rx = _new(RxPacket16)
            _set_rx_source(rx, (body[1] << 8) | body[2])
            _set_rx_rssi(rx, -body[3])
            _set_rx_options(rx, body[4])
            _set_rx_data(rx, body[5:])
            out.append(rx)
            return
        frame = _decode_other(body)
        if frame is None:
            self.frames -= 1
            self.malformed += 1
            self.dropped_bytes += size
            self._clean = False
            return
        if type(frame) is UnknownFrame:
            self.unknown += 1
        out.append(frame)

    def _scan_plain(self, data: bytes, out: list[Frame]) -> int:
        """Mode 1. Returns the index of the first byte to keep."""
        n = len(data)
        pos = 0
        find = data.find
        while True:
            i = find(START_BYTE, pos)
            if i < 0:
                if n > pos:
                    self._skip(n - pos)
                return n
            if i > pos:
                self._skip(i - pos)
            if n - i < 3:
                self._need = 3
                return i
            length = (data[i + 1] << 8) | data[i + 2]
            if length == 0 or length > MAX_FRAME_DATA_LEN:
                self.bad_length += 1
                self._fail()
                pos = i + 1
                continue
            end = i + 4 + length
            if end > n:
                self._need = end - i
                return i
            body = data[i + 3 : end - 1]
            if (sum(body) + data[end - 1]) & 0xFF != 0xFF:
                self.bad_checksum += 1
                self._fail()
                pos = i + 1
                continue
            self._accept(body, length + 4, out)
            pos = end

    def _scan_escaped(self, data: bytes, out: list[Frame]) -> int:
        """Mode 2. Returns the index of the first byte to keep.

        A raw 7E always starts a frame here, so the buffer splits at every 7E into
        candidates; a failed one is dropped whole, which is the same as rescanning from
        the byte after its start byte.
        """
        candidates = data.split(b"\x7e")
        if candidates[0]:
            self._skip(len(candidates[0]))
        last = len(candidates) - 1
        for k in range(1, last + 1):
            raw = candidates[k]
            closed = k < last
            # Fast path: unescape in C and frame as in mode 1.
            if ESCAPE_BYTE in raw:
                plain = _unescape_all(raw)
                exact = raw.count(ESCAPE_BYTE) == len(raw) - len(plain)
            else:
                plain = raw
                exact = True
            if exact:
                m = len(plain)
                length = (plain[0] << 8) | plain[1] if m >= 2 else -1
                if 0 < length <= MAX_FRAME_DATA_LEN:
                    if m == length + 3 or (m > length + 3 and plain is raw):
                        body = plain[2 : length + 2]
                        if (sum(body) + plain[length + 2]) & 0xFF == 0xFF:
                            self._accept_escaped(body, length + 3 + len(raw) - m, raw, out)
                            continue
                    elif m < length + 3 and not closed:
                        # Incomplete: each missing byte needs at least one more raw byte.
                        self._need = len(raw) + 1 + length + 3 - m
                        return len(data) - len(raw) - 1
                elif length < 0 and not closed:
                    self._need = 0
                    return len(data) - len(raw) - 1
            # Escapes with garbage after them, or a failure: the careful path decides.
            verdict, body, used = _judge_escaped(raw, closed)
            if verdict is _OK:
                self._accept_escaped(body, used, raw, out)
                continue
            if verdict is _INCOMPLETE:
                if not closed:
                    self._need = 0
                    return len(data) - len(raw) - 1  # wait for more bytes
                self.truncated += 1  # a start byte came before the frame was complete
            elif verdict is _BAD_LENGTH:
                self.bad_length += 1
            elif verdict is _BAD_CHECKSUM:
                self.bad_checksum += 1
            else:
                self.bad_escape += 1
            self._fail()
            if raw:
                self._skip(len(raw))
        return len(data)

    def _accept_escaped(self, body: bytes, used: int, raw: bytes, out: list[Frame]) -> None:
        self._accept(body, used + 1, out)
        if used < len(raw):
            self._skip(len(raw) - used)  # garbage between the frame and the next 7E
