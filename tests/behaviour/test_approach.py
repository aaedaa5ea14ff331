"""The approach: beacons asked for, the navigator run as a part, arrival told, beacons off."""

from __future__ import annotations

import dataclasses

import pytest

from swarm.behaviour.approach import Approach, ApproachState
from swarm.behaviour.compose import Scoped
from swarm.behaviour.io import Finish, Measure, Move, Send, parse_beacon_request
from swarm.behaviour.measure import WindowPolicy
from swarm.behaviour.paper import ASCENT_CONFIG, PaperAscent
from swarm.errors import UsageError
from swarm.protocol.events import CommandResult, Completed, Delivered
from swarm.protocol.message import Kind
from tests.helpers.behaviour import FakeWorld, Pose, Script

TARGET = 4


def approach(**kwargs: object) -> Approach:
    return Approach(TARGET, PaperAscent(TARGET), beacon_period_s=0.05, **kwargs)  # type: ignore[arg-type]


def kinds(world: FakeWorld) -> list[Kind]:
    return [a.kind for a in world.of_type(Send) if isinstance(a, Send)]


def test_a_whole_approach_in_the_toy_world() -> None:
    world = FakeWorld(seed=2, senders={TARGET: (0.0, 0.0)}, pose=Pose(1.2, 0.0, 2.0))
    finish = world.run(approach())
    assert finish.outcome == "arrived"
    assert dict(finish.detail)["target"] == TARGET
    assert kinds(world) == [Kind.TRANSMIT_START, Kind.ARRIVAL, Kind.TRANSMIT_STOP]
    first = world.of_type(Send)[0]
    assert isinstance(first, Send)
    assert first.dst == TARGET
    assert parse_beacon_request(first.payload) == pytest.approx(0.05)
    assert world.distance_m(TARGET) < 0.8


def test_the_navigator_starts_only_once_the_target_acknowledged() -> None:
    s = Script(approach())
    out = s.start()
    assert [type(a) for a in out] == [Send]
    assert s.core.state is ApproachState.REQUESTING
    out = s.command(ok=True)
    (m,) = [a for a in out if isinstance(a, Measure)]
    assert m.tag == Scoped("nav", ("window", 1))
    assert s.core.state is ApproachState.NAVIGATING


def test_the_navigator_s_answers_reach_it_unscoped_and_stale_commands_do_not() -> None:
    s = Script(approach())
    s.start()
    old = s.send
    assert old is not None
    s.command(ok=True)
    stale = CommandResult(old.tag, Completed(TARGET, Kind.TRANSMIT_START, 1))
    assert s.core.handle(stale, now=s.now) == []
    assert s.core.handle(Delivered(9, Kind.ARRIVAL, b"", 3), now=s.now) == []
    nav = s.core.nav.core
    assert isinstance(nav, PaperAscent)
    out = s.window([-60] * 30)  # the survey
    assert [a.tag for a in out if isinstance(a, Measure)] == [Scoped("nav", ("window", 2))]
    out = s.window([-60] * 30)
    (move,) = [a for a in out if isinstance(a, Move)]
    assert move.tag == Scoped("nav", ("move", 3))


@pytest.mark.parametrize("lost", [Kind.TRANSMIT_START, Kind.ARRIVAL, Kind.TRANSMIT_STOP])
def test_a_failed_command_is_sent_again_up_to_the_budget(lost: Kind) -> None:
    failures = {"left": 2}

    def lose(send: Send) -> bool:
        if send.kind is lost and failures["left"] > 0:
            failures["left"] -= 1
            return True
        return False

    world = FakeWorld(seed=3, senders={TARGET: (0.0, 0.0)}, pose=Pose(0.3, 0.0, 0.0), lose=lose)
    finish = world.run(approach(command_attempts=3))
    assert finish.outcome == "arrived"
    assert kinds(world).count(lost) == 3


@pytest.mark.parametrize("lost", [Kind.TRANSMIT_START, Kind.ARRIVAL, Kind.TRANSMIT_STOP])
def test_a_command_that_keeps_failing_ends_the_approach(lost: Kind) -> None:
    world = FakeWorld(
        seed=3,
        senders={TARGET: (0.0, 0.0)},
        pose=Pose(0.3, 0.0, 0.0),
        lose=lambda send: send.kind is lost,
    )
    finish = world.run(approach(command_attempts=2))
    assert finish.outcome == "failed"
    detail = dict(finish.detail)
    assert detail["command"] == lost.name
    assert detail["attempts"] == 2
    assert kinds(world).count(lost) == 2
    assert lost is Kind.TRANSMIT_START or detail["navigator"] == "arrived"
    assert kinds(world)[-1] is lost


def test_a_command_without_a_result_counts_as_failed_at_its_deadline() -> None:
    s = Script(approach(command_timeout_s=4.0, command_attempts=2))
    s.start()
    first = s.send
    assert s.core.next_deadline() == pytest.approx(4.0)
    out = s.timer()
    assert [a.kind for a in out if isinstance(a, Send)] == [Kind.TRANSMIT_START]
    assert s.send is not first
    out = s.timer()
    assert len(out) == 1
    assert isinstance(out[0], Finish)
    assert dict(out[0].detail)["reason"] == "no result in 4.0 s"


def test_a_navigator_that_gives_up_still_releases_the_target() -> None:
    world = FakeWorld(
        seed=1, senders={TARGET: (0.0, 0.0)}, pose=Pose(1.0, 0.0, 0.0), silent=frozenset({TARGET})
    )
    policy = WindowPolicy(timeout_s=2.0, max_failed_windows=1)
    nav = PaperAscent(TARGET, config=dataclasses.replace(ASCENT_CONFIG, window=policy))
    finish = world.run(Approach(TARGET, nav))
    assert finish.outcome == "gave_up"
    assert dict(finish.detail)["target"] == TARGET
    assert kinds(world) == [Kind.TRANSMIT_START, Kind.TRANSMIT_STOP]
    assert world.of_type(Send)[0] == Send(("command", 1), TARGET, Kind.TRANSMIT_START, b"")


def test_its_deadline_is_the_navigator_s_while_navigating() -> None:
    s = Script(approach())
    s.start()
    s.command(ok=True)
    assert s.core.next_deadline() == s.core.nav.next_deadline() == pytest.approx(0.1 + 35.0)


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(UsageError, match="command_attempts"):
        approach(command_attempts=0)
    with pytest.raises(UsageError, match="beacon period"):
        Approach(TARGET, PaperAscent(TARGET), beacon_period_s=20.0)
