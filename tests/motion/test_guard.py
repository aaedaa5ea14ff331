"""The motor guard's core: every move of its table, and, by property, that a stop is asked for
exactly when a moving robot's commands have been quiet for quiet_s, once per quiet spell."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.errors import UsageError
from swarm.motion.guard import GuardState, MotorGuardCore, StopNeeded
from swarm.motors import MotorCommand

DRIVE = (0.4, 0.4)
STOP = (0.0, 0.0)


def _core_in(state: GuardState, last_s: float = 10.0) -> MotorGuardCore:
    core = MotorGuardCore(0.5)
    if state is GuardState.DRIVING:
        core.command(*DRIVE, now=last_s)
    assert core.state is state
    return core


# (state, what happens at now = 10.0 + dt, the state after, whether a stop is asked)
TABLE = [
    (GuardState.STILL, ("command", DRIVE), GuardState.DRIVING, False),
    (GuardState.STILL, ("command", STOP), GuardState.STILL, False),
    (GuardState.STILL, ("poll", 0.0), GuardState.STILL, False),
    (GuardState.STILL, ("poll", 99.0), GuardState.STILL, False),
    (GuardState.DRIVING, ("command", DRIVE), GuardState.DRIVING, False),
    (GuardState.DRIVING, ("command", (-0.2, 0.2)), GuardState.DRIVING, False),
    (GuardState.DRIVING, ("command", STOP), GuardState.STILL, False),
    (GuardState.DRIVING, ("poll", 0.0), GuardState.DRIVING, False),
    (GuardState.DRIVING, ("poll", 0.499), GuardState.DRIVING, False),
    (GuardState.DRIVING, ("poll", 0.5), GuardState.STILL, True),
    (GuardState.DRIVING, ("poll", 7.0), GuardState.STILL, True),
]


@pytest.mark.parametrize(("state", "event", "after", "stops"), TABLE)
def test_every_move_of_the_table(
    state: GuardState, event: tuple[str, object], after: GuardState, stops: bool
) -> None:
    core = _core_in(state)
    kind, value = event
    if kind == "command":
        assert isinstance(value, tuple)
        core.command(*value, now=10.2)
        asked = None
    else:
        assert isinstance(value, float)
        asked = core.poll(10.0 + value)
    assert core.state is after
    assert (asked is not None) is stops
    if asked is not None:
        assert asked == StopNeeded(pytest.approx(value), MotorCommand(*DRIVE))  # type: ignore[arg-type]


def test_after_its_stop_the_guard_stays_quiet_until_a_new_moving_command() -> None:
    core = MotorGuardCore(0.5)
    core.command(*DRIVE, now=0.0)
    assert core.next_deadline() == 0.5
    assert core.poll(0.6) is not None
    assert core.next_deadline() is None
    core.command(*STOP, now=0.61)  # its own stop, heard back
    assert [core.poll(t) for t in (1.0, 5.0, 50.0)] == [None, None, None]
    core.command(0.1, 0.0, now=60.0)
    assert core.poll(60.4) is None
    assert core.poll(60.5) == StopNeeded(0.5, MotorCommand(0.1, 0.0))


def test_each_command_pushes_the_deadline_back() -> None:
    core = MotorGuardCore(0.5)
    for i in range(10):
        core.command(*DRIVE, now=0.3 * i)
        assert core.poll(0.3 * i + 0.29) is None
        assert core.next_deadline() == pytest.approx(0.3 * i + 0.5)


def test_quiet_s_must_be_positive() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(UsageError, match="quiet_s"):
            MotorGuardCore(bad)


steps = st.lists(
    st.tuples(
        st.floats(0.0, 1.0),  # time since the previous step
        st.sampled_from(["poll", "drive", "stop"]),
    ),
    max_size=40,
)


@given(steps, st.sampled_from([0.05, 0.5, 0.7]))
def test_a_stop_is_asked_exactly_when_a_moving_robot_has_been_quiet(
    script: list[tuple[float, str]], quiet_s: float
) -> None:
    core = MotorGuardCore(quiet_s)
    now = 0.0
    moving_since: float | None = None  # the reference: last moving command not yet answered
    for dt, kind in script:
        now += dt
        if kind == "poll":
            asked = core.poll(now)
            due = moving_since is not None and now - moving_since >= quiet_s
            assert (asked is not None) is due
            if asked is not None:
                assert asked.quiet_s >= quiet_s
                moving_since = None
        else:
            core.command(*(DRIVE if kind == "drive" else STOP), now=now)
            moving_since = now if kind == "drive" else None
        assert core.still is (moving_since is None)
        deadline = core.next_deadline()
        assert deadline == (None if moving_since is None else moving_since + quiet_s)
