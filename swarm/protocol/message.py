"""Message kinds and the message value type.

A :class:`Message` is an immutable value. It says nothing about how it is framed
on the air; :mod:`swarm.protocol.codec` does that.

Field meanings:

- ``src``, ``dst``: bot addresses, 0 to 0xFFFE; ``dst == BROADCAST`` only for BEACON.
- ``seq``: the command's sequence number, allocated by its initiator, 1 to 2**32 - 1,
  increasing within one epoch of the initiator. ACK and STOP_ACK carry the seq of
  the command they belong to. BEACON carries its counter here.
- ``epoch``: the epoch of the *initiator* of the cycle the message belongs to. A
  command and a STOP_ACK carry their sender's own epoch; an ACK echoes the epoch of
  the command it acknowledges. A BEACON carries its sender's epoch. Epochs increase
  every time a bot starts, so a restarted bot's counters are never mistaken for old ones.
- ``payload``: opaque application bytes, passed through unchanged.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = [
    "BROADCAST",
    "COMMAND_KINDS",
    "MAX_ADDRESS",
    "MAX_EPOCH",
    "MAX_SEQ",
    "Kind",
    "Message",
]

BROADCAST = 0xFFFF
MAX_ADDRESS = 0xFFFE
MAX_SEQ = 0xFFFF_FFFF
MAX_EPOCH = 0xFFFF_FFFF


class Kind(enum.IntEnum):
    """What a message is. The numeric values are the wire codes; never reuse one."""

    ASCEND_START = 1
    DESCEND_START = 2
    TRANSMIT_START = 3
    TRANSMIT_STOP = 4
    SET_PREDECESSOR = 5
    ARRIVAL = 6
    ACK = 7
    STOP_ACK = 8
    BEACON = 9

    @property
    def is_command(self) -> bool:
        """True for the kinds that run a command -> ACK -> STOP_ACK cycle."""
        return self in COMMAND_KINDS


COMMAND_KINDS: frozenset[Kind] = frozenset(
    {
        Kind.ASCEND_START,
        Kind.DESCEND_START,
        Kind.TRANSMIT_START,
        Kind.TRANSMIT_STOP,
        Kind.SET_PREDECESSOR,
        Kind.ARRIVAL,
    }
)


@dataclass(frozen=True, slots=True)
class Message:
    """One protocol message. See the module docstring for the meaning of each field."""

    kind: Kind
    src: int
    dst: int
    seq: int
    epoch: int
    payload: bytes = b""
