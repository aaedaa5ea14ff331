"""The two missions as plans: who walks, when, and along which route each order goes.

The plans are run here as the mission runs them, without machines: each order is sent when
its sender's part is done, and the set of sentries is tracked as the module docstring
describes it (explore: the anchor, then each walker once it has descended; leapfrog: every
bot but the one walking).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.behaviour.chain_orders import MAX_HOPS, decode_order
from swarm.behaviour.missions import ChainPlan, Dispatch, Mission
from swarm.errors import UsageError
from swarm.protocol.message import MAX_ADDRESS, Kind


def rosters(min_size: int = 2, max_size: int = 8) -> st.SearchStrategy[tuple[int, ...]]:
    return st.lists(
        st.integers(1, MAX_ADDRESS), min_size=min_size, max_size=max_size, unique=True
    ).map(tuple)


plans = st.one_of(
    rosters().map(lambda r: ChainPlan(Mission.EXPLORE, r)),
    rosters(3).map(lambda r: ChainPlan(Mission.LEAPFROG, r)),
)


@dataclass
class Run:
    """A plan run to its end: each order with its sender and the sentries when it was sent."""

    plan: ChainPlan
    sent: list[tuple[int, Dispatch, frozenset[int]]] = field(default_factory=list)
    walks: Counter[int] = field(default_factory=Counter)
    descents: Counter[int] = field(default_factory=Counter)
    completed_by: int | None = None


def run(plan: ChainPlan) -> Run:
    r = Run(plan)
    sentries = {b for b in plan.roster if not plan.waits(b)}
    pending: list[tuple[int, Dispatch | None]] = []
    for me in plan.roster:
        start = plan.start(me)
        if isinstance(start, Dispatch):
            pending.append((me, start))
        elif isinstance(start, tuple):
            assert set(start) <= sentries - {me}, "a walker follows sentries only"
            sentries.discard(me)
            r.walks[me] += 1
            sentries.add(me)
            pending.append((me, plan.after_walk(me)))
    assert len(pending) == 1, "exactly one bot acts first"
    for _ in range(4 * len(plan.roster)):
        sender, dispatch = pending.pop()
        if dispatch is None:
            r.completed_by = sender
            break
        r.sent.append((sender, dispatch, frozenset(sentries)))
        to = dispatch.route[-1]
        sentries.discard(to)
        if dispatch.kind is Kind.ASCEND_START:
            assert set(dispatch.chain) <= sentries, "a walker follows sentries only"
            r.walks[to] += 1
            nxt = plan.after_walk(to)
        else:
            assert dispatch.kind is Kind.DESCEND_START
            r.descents[to] += 1
            nxt = plan.after_descent(to)
        sentries.add(to)
        pending.append((to, nxt))
    return r


@given(plans)
def test_every_bot_but_the_hub_walks_exactly_once(plan: ChainPlan) -> None:
    r = run(plan)
    others = [b for b in plan.roster if b != plan.hub]
    assert r.walks == Counter(others)
    if plan.mission is Mission.EXPLORE:
        assert not r.descents
        assert all(d.kind is Kind.ASCEND_START for _, d, _ in r.sent)
        assert [d.route[-1] for _, d, _ in r.sent] == list(plan.roster[1:])
    else:
        assert r.descents == Counter(others)
        assert [d.route[-1] for _, d, _ in r.sent] == [*plan.roster[1:-1], *plan.roster[:-1]]


@given(plans)
def test_the_mission_ends_with_the_plan_s_last_bot(plan: ChainPlan) -> None:
    assert run(plan).completed_by == plan.last


@given(plans)
def test_routes_end_at_the_addressee_through_sentries_only(plan: ChainPlan) -> None:
    for sender, dispatch, sentries in run(plan).sent:
        *hops, to = dispatch.route
        assert dispatch.first_hop == dispatch.route[0]
        assert (to in sentries) is (plan.mission is Mission.LEAPFROG), "explore's wait outside"
        assert set(hops) <= sentries - {sender, to}
        assert sender not in dispatch.route
        assert len(set(dispatch.route)) == len(dispatch.route)


@given(plans)
def test_each_hop_receives_the_rest_of_the_route(plan: ChainPlan) -> None:
    for _, dispatch, _ in run(plan).sent:
        for hop in range(len(dispatch.route)):
            order = decode_order(dispatch.order(hop).encode())
            assert order.route == dispatch.route[hop + 1 :]
            assert order.chain == dispatch.chain
        assert dispatch.order(len(dispatch.route) - 1).for_receiver


@given(rosters(3, 8))
def test_explore_s_walker_follows_the_whole_chain_and_descends(roster: tuple[int, ...]) -> None:
    plan = ChainPlan(Mission.EXPLORE, roster)
    assert plan.descends_after_walk()
    for k, (_, dispatch, _) in enumerate(run(plan).sent, start=1):
        assert dispatch.chain == roster[:k]
        assert dispatch.route == (*reversed(dispatch.chain[:-1]), roster[k]), "back along it"
        assert plan.neighbours(roster[k], dispatch.chain) == tuple(
            reversed(roster[max(0, k - 2) : k])
        )


@given(rosters(3, 8))
def test_leapfrog_gathers_at_the_front_then_spreads_from_the_hub(roster: tuple[int, ...]) -> None:
    plan = ChainPlan(Mission.LEAPFROG, roster)
    assert not plan.descends_after_walk()
    assert plan.start(roster[0]) == roster[1:]
    for sender, dispatch, _ in run(plan).sent:
        me = dispatch.route[-1]
        assert set(dispatch.chain) == set(roster) - (
            {me} if dispatch.kind is Kind.ASCEND_START else set()
        )
        if dispatch.kind is Kind.ASCEND_START:
            assert dispatch.chain[-1] == sender, "the walker heads for the newest at the front"
        else:
            assert dispatch.chain[0] == plan.hub
            assert plan.neighbours(me, dispatch.chain)[0] == plan.hub
            assert me not in plan.neighbours(me, dispatch.chain)


def test_explore_of_four_in_full() -> None:
    plan = ChainPlan(Mission.EXPLORE, (1, 2, 3, 4))
    assert plan.start(1) == Dispatch(Kind.ASCEND_START, (2,), (1,))
    assert [plan.start(b) for b in (2, 3, 4)] == [None, None, None]
    assert plan.after_walk(2) == Dispatch(Kind.ASCEND_START, (1, 3), (1, 2))
    assert plan.after_walk(3) == Dispatch(Kind.ASCEND_START, (2, 1, 4), (1, 2, 3))
    assert plan.after_walk(4) is None
    assert (plan.hub, plan.last) == (1, 4)


def test_leapfrog_of_four_in_full() -> None:
    plan = ChainPlan(Mission.LEAPFROG, (1, 2, 3, 4))
    assert plan.start(1) == (2, 3, 4)
    assert plan.after_walk(1) == Dispatch(Kind.ASCEND_START, (4, 3, 2), (3, 4, 1))
    assert plan.after_walk(2) == Dispatch(Kind.ASCEND_START, (1, 4, 3), (4, 1, 2))
    assert plan.after_walk(3) == Dispatch(Kind.DESCEND_START, (1,), (4, 1, 2, 3))
    assert plan.after_descent(1) == Dispatch(Kind.DESCEND_START, (2,), (4, 1, 2, 3))
    assert plan.after_descent(2) == Dispatch(Kind.DESCEND_START, (3,), (4, 1, 2, 3))
    assert plan.after_descent(3) is None
    assert (plan.hub, plan.last) == (4, 3)


@pytest.mark.parametrize(
    ("mission", "roster", "match"),
    [
        (Mission.EXPLORE, (1,), "2..32 bots"),
        (Mission.EXPLORE, tuple(range(1, MAX_HOPS + 2)), "2..32 bots"),
        (Mission.LEAPFROG, (1, 2), "leapfrog needs at least 3"),
        (Mission.EXPLORE, (1, 2, 1), "each bot once"),
        (Mission.EXPLORE, (0, 2), "out of range"),
        (Mission.EXPLORE, (1, MAX_ADDRESS + 1), "out of range"),
    ],
)
def test_a_bad_roster_is_refused(mission: Mission, roster: tuple[int, ...], match: str) -> None:
    with pytest.raises(UsageError, match=match):
        ChainPlan(mission, roster)


@pytest.mark.parametrize(
    ("field_name", "value", "match"),
    [
        ("link_dbm", float("nan"), "link_dbm"),
        ("command_attempts", 0, "command_attempts"),
        ("command_attempts", 1.5, "command_attempts"),
        ("command_timeout_s", 0.0, "command_timeout_s"),
        ("command_timeout_s", float("inf"), "command_timeout_s"),
    ],
)
def test_bad_plan_parameters_are_refused(field_name: str, value: float, match: str) -> None:
    with pytest.raises(UsageError, match=match):
        ChainPlan(Mission.EXPLORE, (1, 2), **{field_name: value})  # type: ignore[arg-type]


def test_a_bot_off_the_roster_is_refused() -> None:
    plan = ChainPlan(Mission.EXPLORE, (1, 2))
    with pytest.raises(UsageError, match="not on the roster"):
        plan.start(9)
