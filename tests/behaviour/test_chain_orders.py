"""The chain's orders on the wire: a round trip, and payloads that are no order refused."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.behaviour.chain_orders import MAX_HOPS, Order, decode_order
from swarm.errors import RemoteProtocolError, UsageError
from swarm.protocol.message import MAX_ADDRESS

addresses = st.lists(st.integers(0, MAX_ADDRESS), max_size=MAX_HOPS).map(tuple)
orders = st.builds(Order, addresses, addresses)


@given(orders)
def test_decode_of_encode_is_the_order(order: Order) -> None:
    payload = order.encode()
    assert decode_order(payload) == order
    assert len(payload) == 2 + 2 * (len(order.route) + len(order.chain))


@given(orders, st.integers(1, 8))
def test_a_truncated_order_is_a_remote_protocol_error(order: Order, cut: int) -> None:
    payload = order.encode()
    with pytest.raises(RemoteProtocolError):
        decode_order(payload[: max(0, len(payload) - cut)])


@given(orders, st.binary(min_size=1, max_size=4))
def test_trailing_bytes_are_a_remote_protocol_error(order: Order, extra: bytes) -> None:
    with pytest.raises(RemoteProtocolError, match="too many"):
        decode_order(order.encode() + extra)


@given(st.binary(max_size=80))
def test_any_payload_decodes_to_an_order_or_is_refused(payload: bytes) -> None:
    try:
        order = decode_order(payload)
    except RemoteProtocolError:
        return
    assert order.encode() == payload


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"", "has no route"),
        (b"\x00", "has no chain"),
        (bytes([MAX_HOPS + 1]) + b"\x00" * 2 * (MAX_HOPS + 1) + b"\x00", "route of 33"),
        (b"\x00" + bytes([2]) + b"\x01\x00", "chain of 2 bots does not fit"),
        (b"\x01" + struct.pack("<H", 0xFFFF) + b"\x00", "address 0xffff"),
    ],
)
def test_each_malformed_payload_is_named(payload: bytes, match: str) -> None:
    with pytest.raises(RemoteProtocolError, match=match):
        decode_order(payload)


def test_forwarding_takes_the_first_hop_off_the_route() -> None:
    order = Order((5, 6, 7), (1, 2))
    assert not order.for_receiver
    hop, rest = order.forwarded()
    assert (hop, rest) == (5, Order((6, 7), (1, 2)))
    assert rest.forwarded()[1].forwarded() == (7, Order((), (1, 2)))
    assert Order((), (1, 2)).for_receiver
    with pytest.raises(UsageError, match="not forwarded"):
        Order((), (1,)).forwarded()


@pytest.mark.parametrize(
    ("route", "chain"),
    [(tuple(range(1, MAX_HOPS + 2)), ()), ((), (MAX_ADDRESS + 1,)), ((-1,), ())],
)
def test_an_order_that_cannot_be_sent_is_refused_at_once(
    route: tuple[int, ...], chain: tuple[int, ...]
) -> None:
    with pytest.raises(UsageError):
        Order(route, chain)
