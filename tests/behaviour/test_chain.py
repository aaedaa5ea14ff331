"""The chain's rows, one at a time, through its public handle() and handle_timer().

The parts are :class:`~tests.helpers.chain.OneLook` (one window; arrive or give up), so
every test sees the chain's own commands and the approach's around each part.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.chain import Chain, ChainRole, SentryState, WalkerState
from swarm.behaviour.chain_orders import Order
from swarm.behaviour.compose import Scoped
from swarm.behaviour.io import Action, Finish, Input, Measure, Move, Report, ReportKind, Send, Start
from swarm.behaviour.missions import ChainPlan, Mission
from swarm.machines import Nested, TableMachine
from swarm.motion.commands import Drive, Motion, MotionDone, Turn
from swarm.protocol.events import CommandResult, Completed, Delivered, Failed
from swarm.protocol.message import Kind
from tests.helpers.chain import Answering, one_look_ascent, one_look_descent

EXPLORE = ChainPlan(Mission.EXPLORE, (1, 2, 3), command_timeout_s=5.0)
LEAPFROG = ChainPlan(Mission.LEAPFROG, (1, 2, 3, 4), command_timeout_s=5.0)


def chain(plan: ChainPlan, me: int) -> Chain:
    return Chain(plan, me, ascent=one_look_ascent, descent=one_look_descent)


def order(kind: Kind, route: tuple[int, ...], chain_: tuple[int, ...], src: int = 9) -> Delivered:
    return Delivered(src, kind, Order(route, chain_).encode(), 1)


def sends(actions: list[Action]) -> list[tuple[int, Kind, bytes]]:
    return [(a.dst, a.kind, a.payload) for a in actions if isinstance(a, Send)]


def notes(actions: list[Action], event: str) -> list[Report]:
    return [
        a
        for a in actions
        if isinstance(a, Report) and a.kind is ReportKind.NOTE and a.get("event") == event
    ]


def result(send: Action, ok: bool) -> CommandResult:
    assert isinstance(send, Send)
    outcome = Completed(send.dst, send.kind, 1) if ok else Failed(send.dst, send.kind, 1, "lost")
    return CommandResult(send.tag, outcome)


# --- how each bot starts ---------------------------------------------------------------


def test_the_anchor_s_first_order_sends_the_first_walker_in() -> None:
    anchor = chain(EXPLORE, 1)
    assert anchor.state is SentryState.STANDING
    out = anchor.handle(Start(), now=0.0)
    assert anchor.state is SentryState.RELAYING
    assert sends(out) == [(2, Kind.ASCEND_START, Order((), (1,)).encode())]
    (send,) = [a for a in out if isinstance(a, Send)]
    assert anchor.next_deadline() == 5.0
    anchor.handle(result(send, ok=True), now=1.0)
    assert anchor.state is SentryState.STANDING
    assert anchor.next_deadline() is None


def test_every_state_of_a_nested_table_can_be_the_initial_one() -> None:
    """Regression: a HierarchicalMachine given a child Enum as its initial state set the
    bare name 'STANDING', so the anchor's Start raised (machines.py)."""
    assert isinstance(chain(LEAPFROG, 2).state, SentryState)
    for state in (ChainRole.WAITING, SentryState.BEACONING, WalkerState.RELEASING):
        m: TableMachine[object, object, object] = TableMachine(  # type: ignore[type-var]
            (
                ChainRole.WAITING,
                Nested(ChainRole.SENTRY, SentryState, SentryState.STANDING),
                Nested(ChainRole.WALKER, WalkerState, WalkerState.ASCENDING),
            ),
            [],
            initial=state,
        )
        assert m.state is state
        assert m.triggers() == []


def test_a_waiting_bot_ignores_start_and_walks_on_its_ascend_start() -> None:
    bot = chain(EXPLORE, 2)
    assert bot.state is ChainRole.WAITING
    assert bot.handle(Start(), now=0.0) == []
    out = bot.handle(order(Kind.ASCEND_START, (), (1,), src=1), now=1.0)
    assert bot.state is WalkerState.ASCENDING
    (send,) = [a for a in out if isinstance(a, Send)]
    assert (send.dst, send.kind) == (1, Kind.TRANSMIT_START)
    assert isinstance(send.tag, Scoped)
    assert send.tag.part == "ascent1"


def test_leapfrog_s_back_bot_walks_the_chain_at_once() -> None:
    back = chain(LEAPFROG, 1)
    out = back.handle(Start(), now=0.0)
    assert back.state is WalkerState.ASCENDING
    assert sends(out)[0][:2] == (2, Kind.TRANSMIT_START)
    for other in (2, 3, 4):
        bot = chain(LEAPFROG, other)
        assert bot.handle(Start(), now=0.0) == []
        assert bot.state is SentryState.STANDING


# --- relaying --------------------------------------------------------------------------


def relaying_front() -> tuple[Chain, Answering]:
    """Leapfrog's front bot, at rest."""
    front = Answering(chain(LEAPFROG, 4))
    front.give(Start())
    return front.chain, front


def test_a_sentry_forwards_an_order_to_the_next_hop_of_its_route() -> None:
    front = chain(LEAPFROG, 4)
    out = front.handle(order(Kind.ASCEND_START, (3, 2), (3, 4, 1), src=1), now=0.0)
    assert front.state is SentryState.RELAYING
    assert sends(out) == [(3, Kind.ASCEND_START, Order((2,), (3, 4, 1)).encode())]
    (send,) = [a for a in out if isinstance(a, Send)]
    front.handle(result(send, ok=True), now=1.0)
    assert front.state is SentryState.STANDING


def test_a_hop_that_fails_every_attempt_is_skipped() -> None:
    front, a = relaying_front()
    a.fail = lambda send: send.dst == 3
    out = a.give(order(Kind.ASCEND_START, (3, 2), (3, 4, 1), src=1))
    payload = Order((2,), (3, 4, 1)).encode()
    assert sends(out) == [(3, Kind.ASCEND_START, payload)] * 3 + [
        (2, Kind.ASCEND_START, Order((), (3, 4, 1)).encode())
    ]
    (skipped,) = notes(out, "hop_skipped")
    assert skipped.get("hop") == 3
    assert front.state is SentryState.STANDING


def test_a_last_hop_that_fails_is_reported_and_the_sentry_stands_again() -> None:
    front, a = relaying_front()
    a.fail = lambda send: True
    out = a.give(order(Kind.ASCEND_START, (3, 2), (3, 4, 1), src=1))
    assert len(sends(out)) == 6
    (failed,) = notes(out, "relay_failed")
    assert (failed.get("to"), failed.get("command")) == (2, "ASCEND_START")
    assert front.state is SentryState.STANDING


def test_a_command_without_a_result_fails_by_its_timer() -> None:
    front = Answering(chain(LEAPFROG, 4))
    front.fail = lambda send: None
    out = front.give(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1))
    assert len(sends(out)) == 1
    assert front.chain.next_deadline() == front.now + 5.0
    resent = front.timer() + front.timer()
    assert len(sends(resent)) == 2
    out = front.timer()
    assert notes(out, "relay_failed")
    assert front.chain.state is SentryState.STANDING
    assert front.chain.next_deadline() is None


def test_an_order_that_comes_while_relaying_is_queued_then_sent() -> None:
    front = chain(LEAPFROG, 4)
    first = front.handle(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1), now=0.0)
    second = front.handle(order(Kind.DESCEND_START, (2,), (4, 1, 2, 3), src=1), now=0.5)
    assert sends(second) == []
    assert front.state is SentryState.RELAYING
    (send,) = [a for a in first if isinstance(a, Send)]
    out = front.handle(result(send, ok=True), now=1.0)
    assert sends(out) == [(2, Kind.DESCEND_START, Order((), (4, 1, 2, 3)).encode())]
    assert front.state is SentryState.RELAYING
    (send,) = [a for a in out if isinstance(a, Send)]
    front.handle(result(send, ok=True), now=2.0)
    assert front.state is SentryState.STANDING


def test_relaying_returns_to_beaconing_if_it_was_beaconing() -> None:
    front = chain(LEAPFROG, 4)
    front.handle(Delivered(1, Kind.TRANSMIT_START, b"", 1), now=0.0)
    assert front.state is SentryState.BEACONING
    out = front.handle(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1), now=0.5)
    (send,) = [a for a in out if isinstance(a, Send)]
    (resend,) = [a for a in front.handle(result(send, ok=False), now=1.0) if isinstance(a, Send)]
    assert resend.tag != send.tag
    assert front.handle(result(send, ok=True), now=1.2) == []
    front.handle(result(resend, ok=True), now=1.5)
    assert front.state is SentryState.BEACONING


def test_beacons_stopped_while_relaying_return_it_to_standing() -> None:
    front = chain(LEAPFROG, 4)
    front.handle(Delivered(1, Kind.TRANSMIT_START, b"", 1), now=0.0)
    out = front.handle(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1), now=0.5)
    front.handle(Delivered(1, Kind.TRANSMIT_STOP, b"", 2), now=0.7)
    assert front.state is SentryState.RELAYING
    (send,) = [a for a in out if isinstance(a, Send)]
    front.handle(result(send, ok=True), now=1.0)
    assert front.state is SentryState.STANDING


# --- orders that change nothing --------------------------------------------------------


def test_a_duplicate_order_while_relaying_is_not_relayed_twice() -> None:
    """Regression: a resent copy of an order being relayed was queued and relayed again."""
    front = chain(LEAPFROG, 4)
    first = front.handle(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1), now=0.0)
    again = front.handle(order(Kind.ASCEND_START, (3,), (3, 4, 1), src=1), now=0.5)
    assert sends(again) == []
    assert notes(again, "ignored")[0].get("reason") == "a duplicate"
    (send,) = [a for a in first if isinstance(a, Send)]
    assert sends(front.handle(result(send, ok=True), now=1.0)) == []
    assert front.state is SentryState.STANDING


def test_a_duplicate_order_after_the_walk_does_not_walk_again() -> None:
    """Regression: a sentry that had walked walked again on a resent copy of its order
    (the first copy arrived, its acknowledgement did not)."""
    bot = Answering(chain(LEAPFROG, 2))
    bot.give(Start())
    walk = order(Kind.ASCEND_START, (), (3, 4, 1), src=3)
    bot.give(walk)
    assert bot.chain.state is SentryState.STANDING
    out = bot.give(walk)
    assert [a for a in out if not isinstance(a, Report)] == []
    assert notes(out, "ignored")[0].get("reason") == "a duplicate"
    assert bot.chain.state is SentryState.STANDING


def test_a_duplicate_order_while_walking_is_ignored() -> None:
    bot = chain(EXPLORE, 2)
    walk = order(Kind.ASCEND_START, (), (1,), src=1)
    bot.handle(walk, now=0.0)
    out = bot.handle(walk, now=0.5)
    assert [a for a in out if not isinstance(a, Report)] == []
    assert notes(out, "ignored")
    assert bot.state is WalkerState.ASCENDING


def test_a_malformed_order_is_reported_and_changes_nothing() -> None:
    for plan, me in ((EXPLORE, 2), (LEAPFROG, 4)):
        bot = chain(plan, me)
        before = bot.state
        out = bot.handle(Delivered(1, Kind.ASCEND_START, b"\x05\x01", 1), now=0.0)
        (note,) = notes(out, "ignored")
        assert "route of 5 bots" in str(note.get("reason"))
        assert out == [note]
        assert bot.state is before
        assert bot.next_deadline() is None


def test_an_order_without_a_chain_is_ignored() -> None:
    bot = chain(EXPLORE, 2)
    out = bot.handle(order(Kind.ASCEND_START, (), ()), now=0.0)
    assert notes(out, "ignored")
    assert bot.state is ChainRole.WAITING


def test_a_descend_start_to_a_waiting_bot_is_ignored() -> None:
    bot = chain(EXPLORE, 2)
    out = bot.handle(order(Kind.DESCEND_START, (), (1,)), now=0.0)
    assert "DESCEND_START in state WAITING" in str(notes(out, "ignored")[0].get("reason"))
    assert bot.state is ChainRole.WAITING


# --- the walker ------------------------------------------------------------------------


def parts_of(actions: list[Action]) -> list[str]:
    names: list[str] = []
    for a in actions:
        if isinstance(a, Measure | Move) and isinstance(a.tag, Scoped):
            part = a.tag.part
            if not names or names[-1] != part:
                names.append(part)
    return names


def states_of(actions: list[Action]) -> list[str]:
    return [
        str(a.get("state"))
        for a in actions
        if isinstance(a, Report) and a.kind is ReportKind.STATE and a.get("machine") == "chain"
    ]


def test_explore_s_walker_ascends_to_each_sentry_descends_releases_and_completes() -> None:
    bot = Answering(chain(EXPLORE, 3))
    bot.give(Start())
    out = bot.give(order(Kind.ASCEND_START, (), (1, 2), src=2))
    assert parts_of(out) == ["ascent1", "ascent2", "descent"]
    assert states_of(out) == ["ASCENDING", "REQUESTING", "DESCENDING", "RELEASING", "STANDING"]
    own = [(s.dst, s.kind) for s in out if isinstance(s, Send) and not isinstance(s.tag, Scoped)]
    assert own == [
        (2, Kind.TRANSMIT_START),
        (1, Kind.TRANSMIT_START),
        (2, Kind.TRANSMIT_STOP),
        (1, Kind.TRANSMIT_STOP),
    ]
    ascents = notes(out, "ascent")
    assert [(n.get("target"), n.get("outcome")) for n in ascents] == [
        (1, "arrived"),
        (2, "arrived"),
    ]
    assert notes(out, "descent")[0].get("outcome") == "arrived"
    assert notes(out, "mission_complete")
    assert bot.chain.complete


def test_a_walker_that_is_not_the_last_sends_the_next_order_on() -> None:
    plan = ChainPlan(Mission.EXPLORE, (1, 2, 3, 4))
    bot = Answering(chain(plan, 2))
    out = bot.give(order(Kind.ASCEND_START, (), (1,), src=1))
    assert sends(out)[-1] == (1, Kind.ASCEND_START, Order((3,), (1, 2)).encode())
    assert states_of(out)[-2:] == ["RELAYING", "STANDING"]
    assert not bot.chain.complete


def test_an_approach_that_gives_up_goes_on_to_the_next_sentry() -> None:
    bot = Answering(chain(EXPLORE, 3), level_dbm=-80)
    out = bot.give(order(Kind.ASCEND_START, (), (1, 2), src=2))
    assert [n.get("outcome") for n in notes(out, "ascent")] == ["gave_up", "gave_up"]
    assert not [a for a in out if isinstance(a, Move)]
    assert parts_of(out) == ["ascent1", "ascent2", "descent"]
    assert bot.chain.state is SentryState.STANDING


def test_a_neighbour_that_does_not_answer_is_descended_without() -> None:
    bot = Answering(chain(EXPLORE, 3))
    bot.fail = lambda send: send.dst == 2 and send.kind is Kind.TRANSMIT_START
    out = bot.give(order(Kind.ASCEND_START, (), (1, 2), src=2))
    assert notes(out, "ascent")[1].get("outcome") == "failed"
    assert parts_of(out)[-1] == "descent"
    assert bot.chain.complete


def test_every_ascent_is_reported_also_the_last_of_a_walk_that_ends_without_descent() -> None:
    walker = Answering(chain(LEAPFROG, 2))
    out = walker.give(order(Kind.ASCEND_START, (), (3, 4, 1), src=1))
    assert [n.get("target") for n in notes(out, "ascent")] == [3, 4, 1]


def test_leapfrog_s_last_walker_starts_the_descents_and_the_last_descender_completes() -> None:
    walker = Answering(chain(LEAPFROG, 3))
    out = walker.give(order(Kind.ASCEND_START, (), (4, 1, 2), src=1))
    assert parts_of(out) == ["ascent1", "ascent2", "ascent3"]
    assert sends(out)[-1] == (1, Kind.DESCEND_START, Order((), (4, 1, 2, 3)).encode())
    assert walker.chain.state is SentryState.STANDING
    out = walker.give(order(Kind.DESCEND_START, (), (4, 1, 2, 3), src=2))
    assert states_of(out) == ["REQUESTING", "DESCENDING", "RELEASING", "STANDING"]
    own = [(s.dst, s.kind) for s in out if isinstance(s, Send) and not isinstance(s.tag, Scoped)]
    assert [dst for dst, kind in own if kind is Kind.TRANSMIT_START] == [4, 1, 2]
    assert walker.chain.complete


def test_a_descender_that_is_not_the_last_orders_the_next_one() -> None:
    first = Answering(chain(LEAPFROG, 1))
    out = first.give(order(Kind.DESCEND_START, (), (4, 1, 2, 3), src=3))
    assert sends(out)[-1] == (2, Kind.DESCEND_START, Order((), (4, 1, 2, 3)).encode())
    assert not first.chain.complete


def test_sentries_and_waiting_bots_never_ask_for_a_move() -> None:
    for plan, me in ((EXPLORE, 1), (EXPLORE, 2), (LEAPFROG, 4)):
        bot = Answering(chain(plan, me))
        out = bot.give(Start())
        out += bot.give(Delivered(3, Kind.TRANSMIT_START, b"", 1))
        out += bot.give(Delivered(3, Kind.ARRIVAL, b"", 2))
        out += bot.give(order(Kind.ASCEND_START, (3,), (1, 2)))
        assert not [a for a in out if isinstance(a, Move)]


def test_an_order_for_the_bot_itself_that_comes_while_relaying_is_not_lost() -> None:
    bot = chain(LEAPFROG, 1)
    out = bot.handle(order(Kind.ASCEND_START, (2,), (3, 4, 1), src=4), now=0.0)
    assert bot.state is SentryState.RELAYING
    bot.handle(order(Kind.DESCEND_START, (), (4, 1, 2, 3), src=3), now=0.5)
    (send,) = [a for a in out if isinstance(a, Send)]
    bot.handle(result(send, ok=True), now=1.0)
    assert bot.state is WalkerState.REQUESTING


# --- onward, and descents tried again -----------------------------------------------------


class Scripted:
    """A part that makes ``motions`` one after another, then finishes ``outcome``."""

    input_budget = 10

    def __init__(self, motions: list[Motion], outcome: str = "arrived") -> None:
        self.name = "scripted"
        self.state = ChainRole.WAITING
        self.motions = list(motions)
        self.outcome = outcome
        self.finished = False
        self._tag = 0

    def handle(self, item: Input, *, now: float) -> list[Action]:
        if isinstance(item, Start) or (isinstance(item, MotionDone) and item.tag == self._tag):
            if self.motions:
                self._tag += 1
                return [Move(self._tag, self.motions.pop(0))]
            self.finished = True
            return [Finish.of(self.outcome)]
        return []

    def handle_timer(self, *, now: float) -> list[Action]:
        return []

    def next_deadline(self) -> float | None:
        return None if self.finished else now_plus_one()


def now_plus_one() -> float:
    return 1e9


def own_turns(actions: list[Action]) -> list[float]:
    return [
        a.motion.angle_rad
        for a in actions
        if isinstance(a, Move) and isinstance(a.motion, Turn) and not isinstance(a.tag, Scoped)
    ]


def test_an_explore_walker_turns_onward_from_the_last_two_sentries_it_met() -> None:
    routes = {
        1: [Turn(math.pi / 2), Drive(0.2, 2.0)],
        2: [Turn(-math.pi / 4), Drive(0.2, 2.0), Turn(math.pi / 2)],
    }
    bot = Answering(
        Chain(
            EXPLORE,
            3,
            ascent=lambda plan, target, seed: Scripted(list(routes[target])),
            descent=one_look_descent,
        )
    )
    out = bot.give(order(Kind.ASCEND_START, (), (1, 2), src=2))
    assert states_of(out)[:4] == ["ASCENDING", "REQUESTING", "ORIENTING", "DESCENDING"]
    assert own_turns(out)[0] == pytest.approx(-math.pi / 2)
    assert bot.chain.pose.heading_rad == pytest.approx(math.pi / 4)


def test_a_descent_that_ends_behind_the_chain_is_run_again_facing_onward() -> None:
    routes = {1: [Drive(0.2, 2.0)], 2: [Drive(0.2, 2.0), Turn(math.pi)]}
    backs = iter([[Drive(0.2, 0.5)], [Drive(0.2, 0.3)], [Drive(0.2, 1.5)]])
    bot = Answering(
        Chain(
            EXPLORE,
            3,
            ascent=lambda plan, target, seed: Scripted(list(routes[target])),
            descent=lambda plan, ref, neighbours: Scripted(next(backs), "spread"),
        )
    )
    out = bot.give(order(Kind.ASCEND_START, (), (1, 2), src=2))
    # Faced onward (a half turn); 0.5 m, then 0.8 m: under 1 m on, so again, facing onward.
    assert own_turns(out) == pytest.approx([-math.pi, 0.0, 0.0])
    descents = notes(out, "descent")
    assert [n.get("again") for n in descents] == [2, 3, None]
    assert bot.chain.pose.x_m == pytest.approx(6.3)


def test_no_onward_turn_without_a_baseline_or_with_the_paper_s_algorithm() -> None:
    far = [Drive(0.2, 2.0)]
    for plan, me, chain_ in (
        (EXPLORE, 2, (1,)),
        (replace(EXPLORE, algorithm=Algorithm.PAPER), 3, (1, 2)),
    ):
        bot = Answering(
            Chain(plan, me, ascent=lambda p, t, s: Scripted(list(far)), descent=one_look_descent)
        )
        out = bot.give(order(Kind.ASCEND_START, (), chain_, src=1))
        assert "ORIENTING" not in states_of(out)
        assert own_turns(out) == []


def test_a_stalled_descent_is_run_again_after_a_right_angle_up_to_the_attempts() -> None:
    outcomes = iter(["stalled", "stalled", "stalled", "spread"])
    bot = Answering(
        Chain(
            EXPLORE,
            2,
            ascent=one_look_ascent,
            descent=lambda plan, ref, neighbours: Scripted([], next(outcomes)),
        )
    )
    out = bot.give(order(Kind.ASCEND_START, (), (1,), src=1))
    descents = notes(out, "descent")
    assert [(n.get("outcome"), n.get("again")) for n in descents] == [
        ("stalled", 2),
        ("stalled", 3),
        ("stalled", None),
    ]
    assert own_turns(out) == pytest.approx([math.pi / 2, -math.pi / 2])
    assert bot.chain.state is SentryState.STANDING
