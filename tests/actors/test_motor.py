"""The motor actor: its pure core step by step, then the actor on a simulated robot in
virtual time (ground truth read only by the tests, through tests.helpers.motor)."""

from __future__ import annotations

import asyncio
import enum
import itertools
import math
from collections.abc import Sequence

import pytest

from swarm.actors import vtime
from swarm.actors.base import Mailbox, RestartPolicy, Supervisor
from swarm.actors.behaviour import BehaviourActor
from swarm.actors.motor import (
    DEFAULT_LEASE_S,
    Answer,
    Halt,
    MotorActor,
    MotorCore,
    MotorState,
    Move,
    NoteMotion,
    PortFailed,
    Renew,
    SetDuties,
    StopMotors,
)
from swarm.actors.sampler import Motion as MotionNotice
from swarm.behaviour import io
from swarm.motion.calibration import Calibration
from swarm.motion.commands import Drive, MotionDone, MotionReport, MotionStatus, Turn
from swarm.motion.odometry import dead_reckon
from tests.helpers.motor import Rig, rig, seconds_until_stopped

CAL = Calibration()
LONG = Drive(0.15, distance_m=3.0)  # 20 s
SHORT = Drive(0.15, distance_m=0.03)  # 0.2 s


def answers(actions: Sequence[object]) -> list[MotionReport]:
    return [a.done.report for a in actions if isinstance(a, Answer)]


def notices(actions: Sequence[object]) -> list[MotionNotice]:
    return [a.notice for a in actions if isinstance(a, NoteMotion)]


# ------------------------------------------------------------------------------ the core


def test_a_move_tells_the_sampler_then_sets_the_calibrated_duties() -> None:
    core = MotorCore(CAL)
    actions = core.handle(Move(SHORT, tag="a"), now=1.0)
    duties = CAL.motion_duties(SHORT)
    assert actions == [
        NoteMotion(MotionNotice(stationary=False, time_s=1.0, motion=1)),
        SetDuties(duties.left, duties.right),
    ]
    assert core.state is MotorState.RUNNING
    assert core.next_deadline() == pytest.approx(1.1)


def test_the_command_is_sent_again_every_refresh_period() -> None:
    core = MotorCore(CAL, refresh_s=0.1)
    core.handle(Move(LONG, lease_s=10.0), now=0.0)
    sent = []
    t = 0.0
    while t < 1.0 - 1e-9:
        deadline = core.next_deadline()
        assert deadline is not None
        t = deadline
        sent += [a for a in core.handle_timer(now=t) if isinstance(a, SetDuties)]
    assert len(sent) == 10


def test_a_motion_ends_stops_settles_and_is_answered_once() -> None:
    core = MotorCore(CAL, settle_s=0.4)
    box: Mailbox[MotionDone] = Mailbox(4)
    core.handle(Move(SHORT, lease_s=10.0, tag="a", reply_to=box), now=0.0)
    assert core.handle_timer(now=0.1) == [SetDuties(*_pair(CAL.motion_duties(SHORT)))]
    assert core.handle_timer(now=0.2) == [StopMotors()]
    assert core.state is MotorState.SETTLING
    assert core.handle_timer(now=0.5) == []
    settled = core.next_deadline()
    assert settled == pytest.approx(0.6)
    done = core.handle_timer(now=settled)
    (report,) = answers(done)
    assert report.status is MotionStatus.DONE
    assert (report.started_s, report.stopped_s, report.settled_s) == pytest.approx((0, 0.2, 0.6))
    assert report.fraction == 1.0
    assert report.motion_id == 1
    assert notices(done) == [MotionNotice(stationary=True, time_s=settled)]
    assert core.state is MotorState.IDLE
    assert core.next_deadline() is None
    assert core.handle_timer(now=5.0) == []


def test_a_motion_may_be_answered_before_the_robot_is_at_rest() -> None:
    core = MotorCore(CAL, settle_s=0.4)
    quick = Drive(0.15, distance_m=0.03, answer_after_s=0.1)
    core.handle(Move(quick, lease_s=10.0, tag="a"), now=0.0)
    core.handle_timer(now=0.1)
    assert core.handle_timer(now=0.2) == [StopMotors()]
    answer_at = core.next_deadline()
    assert answer_at == pytest.approx(0.3)
    (report,) = answers(core.handle_timer(now=answer_at))
    assert report.settled_s == pytest.approx(0.3)
    assert core.state is MotorState.SETTLING  # the sampler still waits for rest
    rest_at = core.next_deadline()
    assert rest_at == pytest.approx(0.6)
    done = core.handle_timer(now=rest_at)
    assert answers(done) == []
    assert notices(done) == [MotionNotice(stationary=True, time_s=rest_at)]
    # a move in that gap does not answer the first one twice
    core.handle(Move(quick, lease_s=10.0, tag="b"), now=1.0)
    core.handle_timer(now=1.1)
    core.handle_timer(now=1.2)
    core.handle_timer(now=1.3)
    assert answers(core.handle(Move(SHORT, lease_s=10.0, tag="c"), now=1.35)) == []


def _pair(d: object) -> tuple[float, float]:
    return d.left, d.right  # type: ignore[attr-defined]


def test_the_watchdog_stops_a_motion_whose_lease_is_not_renewed() -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=0.3), now=0.0)
    for t in (0.1, 0.2):
        assert StopMotors() not in core.handle_timer(now=t)
    assert core.next_deadline() == pytest.approx(0.3)
    assert core.handle_timer(now=0.3)[0] == StopMotors()
    (report,) = answers(core.handle_timer(now=0.3 + core.settle_s))
    assert report.status is MotionStatus.LEASE_EXPIRED
    assert report.fraction == pytest.approx(0.3 / LONG.planned_s)


def test_a_renewal_extends_only_its_own_motions_lease() -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=0.3, tag="mine"), now=0.0)
    core.handle(Renew("someone else's"), now=0.25)
    assert core.next_deadline() == pytest.approx(0.1)
    core.handle(Renew("mine"), now=0.25)
    for t in (0.1, 0.2, 0.3, 0.4, 0.5):
        assert StopMotors() not in core.handle_timer(now=t)
    assert core.handle_timer(now=0.55)[0] == StopMotors()


def test_a_new_move_preempts_the_running_one() -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=10, tag="first"), now=0.0)
    actions = core.handle(Move(Turn(1.0), tag="second"), now=2.0)
    (report,) = answers(actions)
    assert report.status is MotionStatus.PREEMPTED
    assert report.stopped_s == report.settled_s == 2.0
    assert report.fraction == pytest.approx(2.0 / LONG.planned_s)
    assert notices(actions) == [MotionNotice(stationary=False, time_s=2.0, motion=2)]
    assert StopMotors() not in actions
    assert isinstance(actions[-1], SetDuties)


def test_a_move_while_settling_answers_the_settling_motion_at_once() -> None:
    core = MotorCore(CAL, settle_s=0.4)
    core.handle(Move(SHORT, lease_s=10), now=0.0)
    core.handle_timer(now=0.2)
    actions = core.handle(Move(SHORT), now=0.3)
    (report,) = answers(actions)
    assert report.status is MotionStatus.DONE
    assert report.settled_s == 0.3
    assert core.state is MotorState.RUNNING
    assert core.motion_id == 2


@pytest.mark.parametrize(
    ("item", "status"), [(Halt(), MotionStatus.STOPPED), (PortFailed("x"), MotionStatus.FAILED)]
)
def test_a_halt_or_a_port_failure_stops_the_motion(item: Halt, status: MotionStatus) -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=10), now=0.0)
    assert core.handle(item, now=1.0) == [StopMotors()]
    (report,) = answers(core.handle_timer(now=1.0 + core.settle_s))
    assert report.status is status
    assert report.stopped_s == 1.0


def test_a_halt_at_rest_stops_again_and_answers_nothing() -> None:
    core = MotorCore(CAL)
    assert core.handle(Halt(), now=0.0) == [StopMotors()]
    assert core.state is MotorState.IDLE


def test_an_empty_motion_at_rest_is_done_at_once_without_moving() -> None:
    core = MotorCore(CAL)
    actions = core.handle(Move(Turn(0.0)), now=3.0)
    assert [type(a) for a in actions] == [Answer]
    assert answers(actions)[0].status is MotionStatus.DONE


def test_a_shutdown_stops_and_answers_the_motion_in_progress() -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=10), now=0.0)
    actions = core.shutdown(now=4.0)
    assert actions[0] == StopMotors()
    assert answers(actions)[0].status is MotionStatus.STOPPED
    assert notices(actions) == [MotionNotice(stationary=True, time_s=4.0)]
    assert core.state is MotorState.IDLE


def test_the_duties_follow_the_battery() -> None:
    core = MotorCore(CAL)
    core.handle(Move(LONG, lease_s=10), now=0.0)
    core.note_voltage(CAL.reference_voltage_v * 0.9)
    (refresh,) = core.handle_timer(now=0.1)
    assert isinstance(refresh, SetDuties)
    assert refresh.left == pytest.approx(CAL.duty_for(LONG.speed_m_s / 0.9))


# ------------------------------------------------------------- the actor on a robot


async def _started(*actors: MotorActor | BehaviourActor) -> list[asyncio.Task[None]]:
    tasks = [asyncio.create_task(a.run()) for a in actors]
    for a in actors:
        await a.wait_started()
    return tasks


def test_it_drives_a_robot_as_commanded_and_dead_reckoning_follows() -> None:
    """Nominal robot, noiseless floor: the truth matches the reports' dead reckoning."""

    async def main() -> None:
        r = rig()
        actor = MotorActor(r.port, CAL)
        (task,) = await _started(actor)
        box: Mailbox[MotionDone] = Mailbox(4)
        start = r.truth_pose()
        reports = []
        for motion in (
            Drive(0.15, distance_m=1.0),
            Turn(math.pi / 2),
            Drive(0.25, distance_m=1.0, curvature_1_m=-1.0),
            Drive(-0.1, duration_s=2.0),
        ):
            await actor.inbox.put(Move(motion, lease_s=10, reply_to=box))
            reports.append((await box.get()).report)
            assert reports[-1].status is MotionStatus.DONE
        belief, truth = dead_reckon(reports), r.truth_pose()
        assert belief.x_m == pytest.approx(truth.x_m - start.x_m, abs=0.02)
        assert belief.y_m == pytest.approx(truth.y_m - start.y_m, abs=0.02)
        assert belief.heading_rad == pytest.approx(truth.heading_rad, abs=math.radians(1))
        actor.stop()
        await task

    vtime.run(main())


def test_the_robot_stops_within_the_lease_after_the_asker_dies() -> None:
    async def main() -> None:
        r = rig()
        actor = MotorActor(r.port, CAL)
        (task,) = await _started(actor)

        async def asker() -> None:
            await actor.inbox.put(Move(LONG, lease_s=DEFAULT_LEASE_S, tag="t"))
            while True:
                await asyncio.sleep(0.1)
                await actor.inbox.put(Renew("t"))

        asking = asyncio.create_task(asker())
        await asyncio.sleep(2.0)
        assert r.commanded() != (0.0, 0.0)
        asking.cancel()
        assert await seconds_until_stopped(r) <= DEFAULT_LEASE_S + 1e-9
        await asyncio.sleep(1.0)
        assert not r.moving()
        actor.stop()
        await task

    vtime.run(main())


class _State(enum.Enum):
    DRIVING = "driving"
    DONE = "done"


class _CrashingWalk:
    """Drives a long way and crashes once, one second into the drive."""

    name = "crashing_walk"

    def __init__(self) -> None:
        self.state = _State.DRIVING
        self.finished = False
        self.crash_at: float | None = None
        self.heard: list[MotionDone] = []

    def handle(self, item: io.Input, *, now: float) -> list[io.Action]:
        if isinstance(item, io.Start):
            self.crash_at = now + 1.0
            return [io.Move("walk", LONG)]
        if isinstance(item, MotionDone):
            self.heard.append(item)
        return []

    def handle_timer(self, *, now: float) -> list[io.Action]:
        self.crash_at = None
        raise RuntimeError("behaviour bug")

    def next_deadline(self) -> float | None:
        return self.crash_at


class _Radio:
    def start_beacons(self, period_s: float | None = None) -> None: ...

    def stop_beacons(self) -> None: ...


def test_a_crash_in_the_behaviour_stops_the_robot_within_half_a_second() -> None:
    """Behaviour actor, motor actor and a robot, supervised (wired by hand here)."""

    async def main() -> None:
        r = rig()
        motor = MotorActor(r.port, CAL)
        core = _CrashingWalk()
        behaviour = BehaviourActor(
            core, bot=1, sampler=Mailbox(8), protocol=Mailbox(8), radio=_Radio(), motor=motor.inbox
        )
        supervisor = Supervisor(RestartPolicy(initial_backoff_s=0.05))
        supervisor.add(motor)
        supervisor.add(behaviour, after=[motor.name])
        supervisor.add_shutdown_hook(motor.stop_motors)
        running = asyncio.create_task(supervisor.run())
        await asyncio.sleep(0.5)
        assert r.commanded() != (0.0, 0.0)
        await asyncio.sleep(0.5)  # the behaviour crashes now, at 1 s into the drive
        assert await seconds_until_stopped(r) <= 0.5
        await asyncio.sleep(1.0)
        assert supervisor.restarts(behaviour.name) == 1
        assert [d.report.status for d in core.heard] == [MotionStatus.LEASE_EXPIRED]
        assert not r.moving()
        supervisor.stop()
        await running

    vtime.run(main())


@pytest.mark.parametrize("how", ["cancel", "shutdown", "crash"])
def test_every_way_out_of_the_actor_stops_the_robot(how: str) -> None:
    async def main() -> None:
        r = rig()
        sink: list[MotionNotice] = []

        def crash_on_rest(notice: MotionNotice) -> None:
            sink.append(notice)
            if how == "crash" and len(sink) == 1:
                raise RuntimeError("sink bug")

        actor = MotorActor(r.port, CAL, motion_sink=crash_on_rest)
        (task,) = await _started(actor)
        box: Mailbox[MotionDone] = Mailbox(4)
        await actor.inbox.put(Move(LONG, lease_s=10, reply_to=box))
        await asyncio.sleep(0.5)
        if how == "cancel":
            task.cancel()
        elif how == "shutdown":
            actor.stop()
        await asyncio.gather(task, return_exceptions=True)
        assert r.commanded() == (0.0, 0.0)
        if how != "crash":
            assert (await box.get()).report.status is MotionStatus.STOPPED

    vtime.run(main())


def test_a_port_failure_ends_the_motion_failed_and_stops_the_robot() -> None:
    async def main() -> None:
        r = rig()
        actor = MotorActor(r.port, CAL)
        (task,) = await _started(actor)
        box: Mailbox[MotionDone] = Mailbox(4)
        await actor.inbox.put(Move(LONG, lease_s=10, reply_to=box))
        await asyncio.sleep(0.55)
        r.port.fail_set = True
        report = (await box.get()).report
        assert report.status is MotionStatus.FAILED
        assert report.stopped_s == pytest.approx(0.6)
        assert r.port.stops[-1] == pytest.approx(0.6)
        assert r.commanded() == (0.0, 0.0)
        r.port.fail_stop = True  # a stop that fails too is logged, not raised
        await actor.inbox.put(Halt())
        await asyncio.sleep(0.1)
        assert not task.done()
        actor.stop()
        await task

    vtime.run(main())


def test_it_resends_the_command_every_tenth_of_a_second() -> None:
    async def main() -> None:
        r = rig()
        actor = MotorActor(r.port, CAL)
        (task,) = await _started(actor)
        box: Mailbox[MotionDone] = Mailbox(4)
        await actor.inbox.put(Move(Drive(0.15, duration_s=1.0), lease_s=10, reply_to=box))
        await box.get()
        times = [t for t, _ in r.port.commands]
        assert len(times) == 10
        assert [b - a for a, b in itertools.pairwise(times)] == pytest.approx([0.1] * 9)
        actor.stop()
        await task

    vtime.run(main())


def test_the_sampler_hears_of_motion_before_the_motors_start_and_of_rest_after_it() -> None:
    async def main() -> None:
        r = rig()
        seen: list[tuple[MotionNotice, bool]] = []
        actor = MotorActor(r.port, CAL, motion_sink=lambda n: seen.append((n, r.moving())))
        (task,) = await _started(actor)
        box: Mailbox[MotionDone] = Mailbox(4)
        for motion in (Drive(0.4, distance_m=0.5), Turn(-2.0)):
            await actor.inbox.put(Move(motion, lease_s=10, reply_to=box))
            await box.get()
        assert [(n.stationary, n.motion, moving) for n, moving in seen] == [
            (False, 1, False),
            (True, None, False),
            (False, 2, False),
            (True, None, False),
        ]
        actor.stop()
        await task

    vtime.run(main())


def test_a_restarted_actor_stops_the_robot_first() -> None:
    async def main() -> Rig:
        r = rig()
        await r.port.set_pwm(0.3, 0.3)  # a command left running by an earlier process
        actor = MotorActor(r.port, CAL)
        (task,) = await _started(actor)
        assert r.commanded() == (0.0, 0.0)
        actor.stop()
        await task
        return r

    vtime.run(main())
