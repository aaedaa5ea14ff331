"""The payload of the chain's orders (ASCEND_START, DESCEND_START) and how they are relayed.

An XBee Series 1 has no mesh: a command reaches only the bots that hear its sender. The
chain's orders often have to go farther (the new end of a chain tells a bot waiting at the
base to enter, 30 m back), so an order carries its own route, and each sentry on it
forwards the order one hop, as a command cycle of its own. An :class:`Order` is:

- ``route``: the hops still to go *after* the bot that received it, the last one being the
  bot the order is for; empty when it is for the receiver;
- ``chain``: for ASCEND_START, the sentries to follow, from the base outward (the last is
  the end of the chain); for DESCEND_START, the reference first, then the neighbours to
  spread from.

Wire form: a byte with the length of the route, the route's addresses (little-endian
uint16), a byte with the length of the chain, the chain's addresses. Guaranteed:
:func:`decode_order` of :meth:`Order.encode` is the order; a payload that is no order is
a :class:`~swarm.errors.RemoteProtocolError` naming what is wrong. Not guaranteed: that a
route is short enough for the links on it; a hop that fails is skipped by the relaying
sentry (:mod:`swarm.behaviour.chain`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from swarm.errors import RemoteProtocolError, UsageError
from swarm.protocol.message import MAX_ADDRESS

__all__ = ["MAX_HOPS", "Order", "decode_order"]

MAX_HOPS = 32
"""The most addresses a route or a chain may hold."""


@dataclass(frozen=True, slots=True)
class Order:
    """An order's route and chain; see the module docstring."""

    route: tuple[int, ...] = ()
    chain: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        for name, seq in (("route", self.route), ("chain", self.chain)):
            if len(seq) > MAX_HOPS:
                raise UsageError(f"an order's {name} holds at most {MAX_HOPS} bots, got {len(seq)}")
            for address in seq:
                if not 0 <= address <= MAX_ADDRESS:
                    raise UsageError(f"an order's {name} names address {address:#06x}")

    @property
    def for_receiver(self) -> bool:
        """True when the bot that received the order is the one it is for."""
        return not self.route

    def forwarded(self) -> tuple[int, Order]:
        """The next hop and the order as that hop gets it."""
        if not self.route:
            raise UsageError("an order for its receiver is not forwarded")
        return self.route[0], Order(self.route[1:], self.chain)

    def encode(self) -> bytes:
        return b"".join(
            struct.pack(f"<B{len(seq)}H", len(seq), *seq) for seq in (self.route, self.chain)
        )


def decode_order(payload: bytes) -> Order:
    """The order ``payload`` carries; see the module docstring."""
    parts: list[tuple[int, ...]] = []
    at = 0
    for name in ("route", "chain"):
        if at >= len(payload):
            raise RemoteProtocolError(f"an order of {len(payload)} bytes has no {name}")
        count = payload[at]
        end = at + 1 + 2 * count
        if count > MAX_HOPS or end > len(payload):
            raise RemoteProtocolError(f"an order's {name} of {count} bots does not fit")
        parts.append(struct.unpack_from(f"<{count}H", payload, at + 1))
        at = end
    if at != len(payload):
        raise RemoteProtocolError(f"an order has {len(payload) - at} bytes too many")
    try:
        return Order(parts[0], parts[1])
    except UsageError as exc:
        raise RemoteProtocolError(str(exc)) from exc
