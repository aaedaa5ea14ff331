"""The in-memory lossy medium, on the virtual-time loop."""

from __future__ import annotations

import asyncio

import pytest

from swarm.actors import vtime
from swarm.actors.memlink import LinkModel, Medium, MediumStats
from swarm.errors import ConfigError, LinkError
from swarm.protocol import BROADCAST, Kind, Message, SwarmKey

Arrival = tuple[float, int, int]  # (time, receiver, seq)


def msg(src: int, dst: int, seq: int, kind: Kind = Kind.ASCEND_START) -> Message:
    return Message(kind, src, dst, seq, epoch=1, payload=b"p%d" % seq)


def exchange(
    medium: Medium,
    sends: list[tuple[float, Message]],
    bots: tuple[int, ...] = (1, 2, 3),
    keys: dict[int, SwarmKey] | None = None,
) -> list[Arrival]:
    """Attach ``bots``, send each message at its time, return every arrival."""

    async def main() -> list[Arrival]:
        arrivals: list[Arrival] = []
        ports = {}
        for bot in bots:
            port = medium.attach(bot, key=(keys or {}).get(bot))

            def receive(m: Message, bot: int = bot) -> None:
                assert m.dst in (bot, BROADCAST)
                arrivals.append((vtime.now(), bot, m.seq))

            port.set_receiver(receive)
            ports[bot] = port
        for when, m in sends:
            await asyncio.sleep(when - vtime.now())
            ports[m.src].send(m)
        await asyncio.sleep(3600)
        return arrivals

    return vtime.run(main())


def test_a_perfect_link_delivers_everything_in_order() -> None:
    medium = Medium()
    arrivals = exchange(medium, [(0.0, msg(1, 2, s)) for s in range(1, 6)])
    assert arrivals == [(0.0, 2, s) for s in range(1, 6)]
    assert medium.stats() == MediumStats(5, 0, 0, 0, 0, 5, 0)


def test_loss_is_seeded_and_counted() -> None:
    sends = [(i * 0.01, msg(1, 2, i + 1)) for i in range(1000)]
    first = Medium(LinkModel(loss=0.3), seed=7)
    a = exchange(first, sends)
    again = Medium(LinkModel(loss=0.3), seed=7)
    assert exchange(again, sends) == a
    other = Medium(LinkModel(loss=0.3), seed=8)
    assert exchange(other, sends) != a
    stats = first.stats()
    assert stats.lost + stats.delivered == 1000
    assert 230 < stats.lost < 370


def test_total_loss_and_duplication() -> None:
    lossy = Medium(LinkModel(loss=1.0))
    assert exchange(lossy, [(0, msg(1, 2, 1))]) == []
    doubled = Medium(LinkModel(duplicate=1.0))
    assert exchange(doubled, [(0, msg(1, 2, 1))]) == [(0, 2, 1), (0, 2, 1)]
    assert doubled.stats().duplicated == 1


def test_delays_stay_in_range_and_fifo_without_reorder() -> None:
    model = LinkModel(min_delay_s=0.01, max_delay_s=0.5)
    medium = Medium(model, seed=3)
    arrivals = exchange(medium, [(i * 0.001, msg(1, 2, i + 1)) for i in range(200)])
    assert [seq for _, _, seq in arrivals] == list(range(1, 201))
    assert all(0.01 <= t <= 0.2 + 0.5 for t, _, _ in arrivals)


def test_fifo_holds_for_equal_delivery_times() -> None:
    medium = Medium(LinkModel(duplicate=0.5), seed=1)
    arrivals = exchange(medium, [(0.0, msg(1, 2, s)) for s in range(1, 50)])
    seqs = [seq for _, _, seq in arrivals]
    assert seqs == sorted(seqs)
    assert len(seqs) > 49


def test_reorder_lets_copies_overtake() -> None:
    model = LinkModel(min_delay_s=0.0, max_delay_s=0.5, reorder=True)
    medium = Medium(model, seed=3)
    arrivals = exchange(medium, [(i * 0.001, msg(1, 2, i + 1)) for i in range(200)])
    seqs = [seq for _, _, seq in arrivals]
    assert sorted(seqs) == list(range(1, 201))
    assert seqs != sorted(seqs)
    times = [t for t, _, _ in arrivals]
    assert times == sorted(times)


def test_unicast_goes_to_dst_only_and_broadcast_to_all_others() -> None:
    beacon = Message(Kind.BEACON, 1, BROADCAST, 0, 1)
    arrivals = exchange(Medium(), [(0, msg(1, 3, 1)), (1, beacon)])
    assert arrivals == [(0, 3, 1), (1, 2, 0), (1, 3, 0)]


def test_unplug_partition_and_heal() -> None:
    async def main() -> tuple[list[tuple[int, int]], MediumStats]:
        medium = Medium(LinkModel(loss=0.0))
        got: list[tuple[int, int]] = []
        ports = {}
        for bot in (1, 2, 3):
            ports[bot] = medium.attach(bot)

            def receive(m: Message, bot: int = bot) -> None:
                got.append((bot, m.seq))

            ports[bot].set_receiver(receive)
        medium.unplug(2)
        ports[1].send(msg(1, 2, 1))  # blocked: 2 is unplugged
        ports[2].send(msg(2, 1, 2))  # blocked: 2 cannot send
        medium.plug(2)
        medium.partition([1], [2, 3])
        ports[1].send(msg(1, 2, 3))  # blocked by the partition
        ports[3].send(msg(3, 2, 4))  # same side: delivered
        medium.set_model(LinkModel(loss=1.0))
        ports[3].send(msg(3, 2, 5))  # lost
        medium.heal()
        ports[1].send(msg(1, 2, 6))  # healed: delivered
        await asyncio.sleep(1)
        return got, medium.stats()

    got, stats = vtime.run(main())
    assert got == [(2, 4), (2, 6)]
    assert (stats.blocked, stats.lost, stats.delivered) == (3, 1, 2)


def test_a_copy_in_flight_is_blocked_if_its_receiver_unplugs() -> None:
    async def main() -> tuple[list[int], MediumStats]:
        medium = Medium(LinkModel(min_delay_s=1.0, max_delay_s=1.0))
        got: list[int] = []
        a, b = medium.attach(1), medium.attach(2)
        b.set_receiver(lambda m: got.append(m.seq))
        a.send(msg(1, 2, 1))
        await asyncio.sleep(0.5)
        medium.unplug(2)
        await asyncio.sleep(1)
        return got, medium.stats()

    got, stats = vtime.run(main())
    assert got == []
    assert stats.blocked == 1


def test_the_byte_path_round_trips() -> None:
    medium = Medium(LinkModel(duplicate=0.5), seed=2, use_codec=True)
    sends = [(0.0, msg(1, 2, s)) for s in range(1, 20)]
    arrivals = exchange(medium, sends)
    assert {seq for _, _, seq in arrivals} == set(range(1, 20))
    assert medium.stats().rejected == 0


def test_with_keys_duplicates_are_rejected_as_replays() -> None:
    secret = b"s" * 32
    keys = {bot: SwarmKey(secret, epoch=1) for bot in (1, 2, 3)}
    medium = Medium(LinkModel(duplicate=1.0), use_codec=True)
    arrivals = exchange(medium, [(0.0, msg(1, 2, s)) for s in range(1, 6)], keys=keys)
    assert [seq for _, _, seq in arrivals] == [1, 2, 3, 4, 5]
    assert medium.stats().rejected == 5
    assert keys[2].replayed == 5


def test_a_port_only_sends_its_own_messages_and_close_cancels_flight() -> None:
    async def main() -> MediumStats:
        medium = Medium(LinkModel(min_delay_s=1, max_delay_s=1))
        port = medium.attach(1)
        medium.attach(2)
        with pytest.raises(LinkError):
            port.send(msg(2, 1, 1))
        port.send(msg(1, 2, 1))
        in_flight = medium.stats().in_flight
        medium.close()
        with pytest.raises(LinkError):
            port.send(msg(1, 2, 2))
        await asyncio.sleep(2)
        assert in_flight == 1
        return medium.stats()

    assert vtime.run(main()).delivered == 0


def test_a_port_without_receiver_drops() -> None:
    medium = Medium()
    arrivals: list[Arrival] = []

    async def main() -> None:
        medium.attach(2)
        medium.attach(1).send(msg(1, 2, 1))
        await asyncio.sleep(1)

    vtime.run(main())
    assert arrivals == []
    assert medium.stats().blocked == 1


def test_bad_configuration() -> None:
    with pytest.raises(ConfigError):
        LinkModel(loss=1.5)
    with pytest.raises(ConfigError):
        LinkModel(min_delay_s=2, max_delay_s=1)
    medium = Medium()
    medium.attach(1)
    with pytest.raises(ConfigError):
        medium.attach(1)
    with pytest.raises(ConfigError):
        medium.attach(2, key=SwarmKey(b"k" * 16, epoch=1))
