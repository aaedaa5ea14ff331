"""Several chains over a lossy radio (:class:`~tests.helpers.chain.LossyNet`): the
chain's guarantees, for 3-5 bots, both missions, lost, late, duplicated commands and
random windows.

Checked for every run: at most one bot moves at a time; a Move is only ever asked for in a
WALKER state; no input is refused (a UsageError would fail the run); a result that comes
after its command's timeout is stale (the machine had moved on by its deadline), and no
command is sent more than ``command_attempts`` times in a row; every bot but the hub
walks once (and, in leapfrog, descends once). When no relayed order was given up
(``relay_failed``: every hop failed every attempt, which the chain does not promise to
survive), the mission ends: every bot a sentry, the plan's last bot ``complete``.
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Hashable

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from swarm.behaviour.compose import Scoped
from swarm.behaviour.io import Report, ReportKind, Send
from swarm.behaviour.missions import ChainPlan, Mission
from swarm.protocol.message import Kind
from tests.helpers.chain import LossyNet, NetConfig

TIMEOUT_S = 5.0
EXAMPLES = min(settings.default.max_examples, 30)

configs = st.builds(
    NetConfig,
    loss=st.floats(0.0, 0.3),
    ack_loss=st.floats(0.0, 0.3),
    duplicate=st.floats(0.0, 0.3),
    late=st.floats(0.0, 0.2),
    max_delay_s=st.floats(0.05, 3.0),
)


@st.composite
def plans(draw: st.DrawFn, mission: Mission) -> ChainPlan:
    n = draw(st.integers(3, 5))
    roster = tuple(draw(st.permutations(range(1, n + 1))))
    attempts = draw(st.integers(1, 4))
    return ChainPlan(mission, roster, command_attempts=attempts, command_timeout_s=TIMEOUT_S)


def run(plan: ChainPlan, config: NetConfig, seed: int) -> LossyNet:
    net = LossyNet(plan, random.Random(seed), config, seed=seed)
    net.run(until_s=20_000.0)
    return net


def require_done(net: LossyNet) -> None:
    assert net.done, {b: c.state.name for b, c in net.bots.items()}


def chain_states(net: LossyNet, bot: int) -> list[Report]:
    return [
        r
        for b, r in net.reports
        if b == bot and r.kind is ReportKind.STATE and r.get("machine") == "chain"
    ]


def _owner(tag: Hashable) -> str:
    return tag.part if isinstance(tag, Scoped) else "chain"


def longest_resend_run(net: LossyNet, bot: int) -> int:
    """The most times in a row one command (same sender part, peer, kind, payload) was sent."""
    keys = [
        (_owner(a.send.tag), a.send.dst, a.send.kind, a.send.payload)
        for a in net.sent_log
        if a.bot == bot
    ]
    best = run_len = 0
    for i, key in enumerate(keys):
        run_len = run_len + 1 if i and keys[i - 1] == key else 1
        best = max(best, run_len)
    return best


@pytest.mark.parametrize("mission", Mission)
@settings(max_examples=EXAMPLES, deadline=None)
@given(data=st.data(), config=configs, seed=st.integers(0, 2**16))
def test_the_chain_s_guarantees_over_a_lossy_radio(
    mission: Mission, data: st.DataObject, config: NetConfig, seed: int
) -> None:
    plan = data.draw(plans(mission))
    net = run(plan, config, seed)
    assert all(c.next_deadline() is None for c in net.bots.values()), "a command still waits"
    assert net.most_moving <= 1, "two walkers moved at once"
    assert net.moves_at_rest == [], "a sentry or a waiting bot asked for a Move"
    assert net.halts == 0
    assert net.late_results_acted_on == [], "a command was waited on past its deadline"
    for bot in plan.roster:
        assert longest_resend_run(net, bot) <= plan.command_attempts
    entries = Counter(
        (b, r.get("state"))
        for b in plan.roster
        for r in chain_states(net, b)
        if r.get("source") not in {"ASCENDING", "REQUESTING", "DESCENDING", "RELEASING"}
        and r.get("state") in {"ASCENDING", "REQUESTING"}
    )
    assert all(n == 1 for n in entries.values()), f"a bot walked twice: {entries}"
    given_up = [r for _, r in net.reports if r.get("event") == "relay_failed"]
    event(f"{plan.mission.value}: {'stalled' if given_up else 'completed'}")
    if not given_up:
        require_done(net)
        hub = plan.hub
        walkers = {b for b, state in entries if state == "ASCENDING"}
        assert walkers == set(plan.roster) - {hub}
        if plan.mission is Mission.LEAPFROG:
            descenders = {b for b, state in entries if state == "REQUESTING"}
            assert descenders == set(plan.roster) - {hub}


@pytest.mark.parametrize("mission", Mission)
@settings(max_examples=EXAMPLES, deadline=None)
@given(st.data(), st.floats(0.0, 0.5), st.floats(0.0, 0.5), st.integers(0, 2**16))
def test_without_lost_deliveries_every_mission_completes(
    mission: Mission, data: st.DataObject, ack_loss: float, duplicate: float, seed: int
) -> None:
    """Every command reaches its peer (only acknowledgements are lost, and some results
    come late): no order can be given up for good, so the mission always ends."""
    plan = data.draw(plans(mission))
    net = run(plan, NetConfig(ack_loss=ack_loss, duplicate=duplicate, late=0.1), seed)
    require_done(net)
    assert net.bots[plan.last].complete
    assert all(c.next_deadline() is None for c in net.bots.values()), "a command still waits"
    orders = [d for _, d in net.delivered if d.kind in (Kind.ASCEND_START, Kind.DESCEND_START)]
    assert orders


def test_a_lossless_run_sends_each_order_once_per_hop() -> None:
    plan = ChainPlan(Mission.EXPLORE, (1, 2, 3, 4), command_timeout_s=TIMEOUT_S)
    net = run(plan, NetConfig(), seed=1)
    assert net.done
    orders = [s.send for s in net.sent_log if s.send.kind is Kind.ASCEND_START]
    # 1 -> 2; 2 -> 1 -> 3; 3 -> 2 -> 1 -> 4
    assert [s.dst for s in orders] == [2, 1, 3, 2, 1, 4]
    assert all(isinstance(s, Send) for s in orders)
