"""The simulated world: motion, calibration, battery, collisions, determinism, invariants."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from swarm.sim import substeps
from swarm.sim import world as world_module
from swarm.sim.robot import RobotParams
from swarm.sim.scene import Circle, Floor, Obstacle, Rectangle, RobotStart, Scene
from swarm.sim.world import COAST_SPEED_M_S, HitKind, World, WorldConfig
from tests.helpers.errors import raises_usage_error

QUIET = Floor(0.0, 0.0)
NOMINAL = RobotParams()


def world(
    robots: Sequence[RobotStart],
    *,
    params: Sequence[RobotParams] | None = None,
    obstacles: Sequence[Obstacle] = (),
    size_m: tuple[float, float] = (6.0, 4.0),
    floor: Floor = QUIET,
    seed: int = 0,
    config: WorldConfig | None = None,
) -> World:
    scene = Scene(*size_m, obstacles=tuple(obstacles), robots=tuple(robots), floor=floor)
    if params is None:
        params = [NOMINAL] * len(robots)
    return World(scene, rng=np.random.default_rng(seed), params=params, config=config)


def one(x: float = 1.0, y: float = 2.0, heading: float = 0.0, **kwargs: object) -> World:
    return world([RobotStart("a", x, y, heading)], **kwargs)  # type: ignore[arg-type]


# -- calibration ------------------------------------------------------------------------


def test_straight_speed_at_twenty_percent_is_013() -> None:
    w = one(x=0.5, size_m=(20.0, 4.0))
    w.set_wheels("a", 0.2, 0.2)
    w.advance_to(1.0)  # past the motor lag
    x0 = w.truth.pose("a").x_m
    w.advance_to(11.0)
    pose = w.truth.pose("a")
    assert (pose.x_m - x0) / 10.0 == pytest.approx(0.13, rel=0.05)
    assert pose.y_m == pytest.approx(2.0)
    assert pose.heading_rad == pytest.approx(0.0)


def test_ninety_degree_turn_in_055_s_at_018() -> None:
    w = one()
    w.set_wheels("a", -0.18, 0.18)
    w.advance_to(0.55)
    w.set_wheels("a", 0.0, 0.0)
    w.advance_to(2.0)
    pose = w.truth.pose("a")
    assert math.degrees(pose.heading_rad) == pytest.approx(90.0, abs=5.0)
    assert (pose.x_m, pose.y_m) == pytest.approx((1.0, 2.0))  # a turn on the spot


def test_turn_gain_under_turns() -> None:
    w = one(params=[replace(NOMINAL, turn_gain=0.9)])
    w.set_wheels("a", -0.18, 0.18)
    w.step(0.55)
    w.set_wheels("a", 0.0, 0.0)
    w.step(1.0)
    assert math.degrees(w.truth.pose("a").heading_rad) < 82.0


def test_mismatch_makes_straight_command_curve() -> None:
    weak_left = replace(NOMINAL, left_gain=0.95, right_gain=1.05)
    w = one(x=0.5, params=[weak_left], size_m=(20.0, 4.0))
    w.set_wheels("a", 0.2, 0.2)
    w.advance_to(3.0)
    # 10 % mismatch on an 8.5 cm track: about 1.2 rad per metre, veering left (towards +y)
    assert math.degrees(w.truth.pose("a").heading_rad) > 20.0


def test_authors_trim_straightens_the_weak_left_motor() -> None:
    weak_left = replace(NOMINAL, left_gain=0.95, right_gain=1.05)
    w = one(x=0.5, params=[weak_left], size_m=(20.0, 4.0))
    w.set_wheels("a", 0.22, 0.20)
    w.advance_to(3.0)
    assert abs(math.degrees(w.truth.pose("a").heading_rad)) < 3.0


def test_top_speed_at_full_duty() -> None:
    w = one(x=0.5, size_m=(20.0, 4.0))
    w.set_wheels("a", 1.0, 1.0)
    w.advance_to(1.0)
    x0 = w.truth.pose("a").x_m
    w.advance_to(2.0)
    assert 0.4 <= w.truth.pose("a").x_m - x0 <= 0.6


def test_reverse_drives_backwards() -> None:
    w = one(x=3.0)
    w.set_wheels("a", -0.3, -0.3)
    w.advance_to(2.0)
    assert w.truth.pose("a").x_m < 2.7


# -- battery ----------------------------------------------------------------------------


def test_low_battery_is_slower_with_the_same_command() -> None:
    starts = [RobotStart("full", 0.5, 1.0), RobotStart("low", 0.5, 2.0)]
    w = world(starts, params=[NOMINAL, replace(NOMINAL, initial_charge=0.05)], size_m=(20, 4))
    w.set_wheels("full", 0.3, 0.3)
    w.set_wheels("low", 0.3, 0.3)
    w.advance_to(5.0)
    full, low = w.truth.distance_travelled()
    assert low < 0.9 * full


def test_battery_sags_over_a_run_and_slows_the_robot() -> None:
    small = replace(NOMINAL, battery_capacity_mah=12.0)  # a short run drains it
    w = one(x=10.0, params=[small], size_m=(20.0, 20.0))
    w.set_wheels("a", 0.3, 0.25)  # drive in circles

    def distance(during_s: float) -> float:
        before = float(w.truth.distance_travelled()[0])
        w.step(during_s)
        return float(w.truth.distance_travelled()[0]) - before

    w.step(1.0)
    v0, early = float(w.truth.battery_voltages()[0]), distance(5.0)
    w.step(30.0)
    v1, late = float(w.truth.battery_voltages()[0]), distance(5.0)
    assert v1 < v0 - 0.3
    assert late < 0.95 * early
    assert 0.0 < w.truth.charges()[0] < 0.5


def test_empty_battery_stops_the_robot_and_its_reports() -> None:
    w = one(params=[replace(NOMINAL, battery_capacity_mah=0.5)])
    port = w.actuator("a")
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(10.0)
    assert w.truth.charges()[0] == 0.0
    x = w.truth.pose("a").x_m
    last = port.reported_voltage()
    w.advance_to(12.0)
    assert w.truth.pose("a").x_m == x
    assert port.reported_voltage() == last


def test_battery_reports_at_two_hertz_with_noise() -> None:
    w = world([RobotStart(str(i), 0.5 + 0.3 * i, 1.0) for i in range(5)], seed=3)
    actuators = [w.actuator(name) for name in w.names]
    assert w.actuator(0).reported_voltage() is None  # nothing heard yet
    w.advance_to(0.5)
    first = [a.reported_voltage() for a in actuators]
    assert all(v is not None and 8.2 < v < 8.45 for v in first)
    assert len(set(first)) == 5  # noise
    changes = 0
    for _ in range(40):  # 4 s in 0.1 s steps: about 8 new reports each
        before = actuators[0].reported_voltage()
        w.step(0.1)
        changes += actuators[0].reported_voltage() != before
    assert changes == 8
    value = actuators[0].reported_voltage()
    assert value is not None
    assert float(np.float32(value)) == value


# -- no watchdog, moving flag -------------------------------------------------------------


def test_last_command_keeps_running_without_a_watchdog() -> None:
    w = one(x=0.5, size_m=(20.0, 4.0))
    w.set_wheels("a", 0.2, 0.2)
    w.advance_to(30.0)
    assert w.truth.moving()[0]
    assert w.truth.distance_travelled()[0] > 3.5
    assert tuple(w.truth.wheel_commands()[0]) == (0.2, 0.2)


def test_moving_covers_commanded_and_coasting() -> None:
    w = one()
    assert not w.truth.moving()[0]
    w.set_wheels("a", 0.01, 0.0)  # inside the deadband: commanded, not turning
    assert w.truth.moving()[0]
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(1.0)
    w.set_wheels("a", 0.0, 0.0)
    w.advance_to(1.05)
    assert w.truth.moving()[0]  # still coasting
    x = w.truth.pose("a").x_m
    w.advance_to(1.6)
    assert not w.truth.moving()[0]
    assert w.truth.pose("a").x_m - x < 0.03
    assert COAST_SPEED_M_S < 0.01


# -- collisions ---------------------------------------------------------------------------


def test_wall_stops_the_robot_and_is_recorded_once() -> None:
    w = one(x=5.5)
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(5.0)
    pose = w.truth.pose("a")
    assert 5.94 < pose.x_m <= 5.95
    (hit,) = w.truth.collisions()
    assert (hit.robot, hit.kind, hit.other) == ("a", HitKind.WALL, "east")
    assert (hit.x_m, hit.y_m) == pytest.approx((pose.x_m, pose.y_m))
    assert 1.5 < hit.time_s < 2.6
    assert w.truth.moving()[0]  # stalled against the wall, motors still on
    w.set_wheels("a", -0.3, -0.3)  # back off, then hit again
    w.step(1.0)
    w.set_wheels("a", 0.3, 0.3)
    w.step(3.0)
    assert [c.other for c in w.truth.collisions()] == ["east", "east"]


def test_robot_pressing_on_a_wall_can_turn_away() -> None:
    w = one(x=5.5)
    w.set_wheels("a", 0.3, 0.3)
    w.step(3.0)
    w.set_wheels("a", -0.18, 0.18)
    w.step(1.1)  # about 180 degrees
    w.set_wheels("a", 0.3, 0.3)
    w.step(2.0)
    assert w.truth.pose("a").x_m < 5.7


def test_robots_collide_with_each_other() -> None:
    starts = [RobotStart("a", 1.0, 2.0, 0.0), RobotStart("b", 2.0, 2.0, math.pi)]
    w = world(starts)
    w.set_wheels("a", 0.3, 0.3)
    w.set_wheels("b", 0.3, 0.3)
    w.advance_to(5.0)
    a, b = w.truth.poses()
    assert 0.1 <= b.x_m - a.x_m < 0.12
    assert w.truth.pairwise_distances()[0, 1] >= 0.1
    hits = {(c.robot, c.kind, c.other) for c in w.truth.collisions()}
    assert hits == {("a", HitKind.ROBOT, "b"), ("b", HitKind.ROBOT, "a")}


def test_robot_hits_a_stationary_robot() -> None:
    w = world([RobotStart("a", 1.0, 2.0), RobotStart("b", 1.5, 2.0)])
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(4.0)
    assert w.truth.pose("b") == w.truth.poses()[1]
    assert w.truth.pose("b").x_m == 1.5  # not pushed
    assert 0.1 <= 1.5 - w.truth.pose("a").x_m < 0.11
    assert len(w.truth.collisions()) == 2


@pytest.mark.parametrize(
    "obstacle", [Rectangle("box", 2.0, 1.5, 2.5, 2.5), Circle("pillar", 2.2, 2.0, 0.2)]
)
def test_obstacles_stop_and_are_named(obstacle: Obstacle) -> None:
    w = one(obstacles=[obstacle])
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(6.0)
    assert w.truth.pose("a").x_m < 2.0
    (hit,) = w.truth.collisions()
    assert (hit.kind, hit.other) == (HitKind.OBSTACLE, obstacle.name)


# -- stepping and determinism -------------------------------------------------------------


def drive_default(seed: int, steps: Sequence[float]) -> World:
    """Four drawn robots in a small room, driving into walls and each other."""
    robots = tuple(RobotStart(f"{i}", 0.3 + 0.3 * i, 0.3 + 0.3 * i, 0.5 * i) for i in range(4))
    scene = Scene(1.5, 1.5, obstacles=(Circle("post", 1.2, 0.4, 0.1),), robots=robots)
    w = World(scene, rng=np.random.default_rng(seed))
    for i, name in enumerate(w.names):
        w.set_wheels(name, 0.2 + 0.1 * i, 0.35)
    for dt in steps:
        w.step(dt)
    return w


def same(a: World, b: World) -> bool:
    return (
        np.array_equal(a.truth.positions(), b.truth.positions())
        and np.array_equal(a.truth.headings(), b.truth.headings())
        and a.truth.collisions() == b.truth.collisions()
        and a.truth.params == b.truth.params
    )


def test_same_seed_same_world() -> None:
    reference = drive_default(5, [8.0])
    assert len(reference.truth.collisions()) >= 4  # the paths below really run
    assert same(reference, drive_default(5, [8.0]))
    assert not same(reference, drive_default(6, [8.0]))


def test_result_does_not_depend_on_how_time_is_cut() -> None:
    reference = drive_default(5, [8.0])
    assert same(reference, drive_default(5, [0.013] * 615 + [0.005]))
    assert same(reference, drive_default(5, [0.1] * 80))


def _state_bytes(w: World) -> list[bytes]:
    """Everything observable about a world, bit for bit (and the generator's next draws)."""
    t = w.truth
    trace = t.trace()
    arrays = [
        t.positions(), t.headings(), t.charges(), t.battery_voltages(), t.moving(),
        t.distance_travelled(), t.wheel_commands(), trace.times_s, trace.positions_m,
        trace.headings_rad,
    ]  # fmt: skip
    reported = [w.actuator(i).reported_voltage() for i in range(len(w.names))]
    extra = repr((t.now_s, t.collisions(), reported)).encode()
    return [a.tobytes() for a in arrays] + [extra, w._rng.standard_normal(4).tobytes()]


def _idle_and_busy(
    seed: int, monkeypatch: pytest.MonkeyPatch, block_ticks: int | None
) -> tuple[World, list[int]]:
    """Six drawn robots (one nearly empty) that stop, drive into each other, the post and
    the walls, and stop again, at random times; and the size of every block the world took
    (at most ``block_ticks`` sub-steps, if given)."""
    if block_ticks is not None:
        monkeypatch.setattr(world_module, "_BLOCK_TICKS", block_ticks)
    sizes: list[int] = []

    def counted(*args: Any, **kwargs: Any) -> substeps.Block:
        block = substeps.plan(*args, **kwargs)
        sizes.append(block.size)
        return block

    monkeypatch.setattr(world_module, "plan", counted)
    rng = np.random.default_rng(seed)
    robots = tuple(
        RobotStart(f"{i}", 0.4 + 0.3 * (i % 3), 0.4 + 0.4 * (i // 3), float(rng.uniform(-3, 3)),
                   0.0008 if i == 0 else None)
        for i in range(6)
    )  # fmt: skip
    scene = Scene(1.5, 1.5, obstacles=(Circle("post", 1.2, 1.2, 0.1),), robots=robots)
    config = WorldConfig(carrier_period_s=0.13, trace_period_s=0.07 if seed % 2 else None)
    w = World(scene, rng=np.random.default_rng(seed), config=config)
    t = 0.0
    for _ in range(120):
        t += float(rng.choice([0.001, 0.01, 0.037, 0.2, 1.3]))
        w.advance_to(t)
        if rng.random() < 0.3:
            w.set_wheels(int(rng.integers(6)), *rng.uniform(-0.8, 0.8, 2).tolist())
        if rng.random() < 0.1:
            for i in range(6):
                w.set_wheels(i, 0.0, -0.0)
    return w, sizes


@pytest.mark.parametrize("seed", range(3))
def test_long_blocks_match_one_sub_step_at_a_time_bit_for_bit(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocks, sizes = _idle_and_busy(seed, monkeypatch, block_ticks=None)
    single, ones = _idle_and_busy(seed, monkeypatch, block_ticks=1)
    assert max(sizes) > 100  # long blocks really ran
    assert set(ones) == {1}
    assert blocks.truth.charges()[0] == 0.0  # robot 0's battery ran out on the way
    assert any(c.kind is HitKind.ROBOT for c in blocks.truth.collisions())  # and collided
    assert _state_bytes(blocks) == _state_bytes(single)


def test_idle_world_keeps_reporting_and_draining() -> None:
    w = drive_default(3, [])
    for name in w.names:
        w.set_wheels(name, 0.0, 0.0)
    w.advance_to(100.0)  # in long blocks
    before = w.truth.charges()
    w.advance_to(130.0)
    assert np.all(w.truth.charges() < before)
    assert not w.truth.moving().any()
    assert all(w.actuator(i).reported_voltage() is not None for i in range(4))


def test_time_is_explicit_and_only_moves_forward() -> None:
    w = one()
    w.advance_to(0.123)
    assert w.now_s == 0.123
    assert w.truth.now_s == 0.123
    with raises_usage_error(match="cannot advance"):
        w.advance_to(0.1)
    with raises_usage_error(match="dt_s"):
        w.step(-0.01)
    with raises_usage_error():
        w.step(math.nan)


@pytest.mark.parametrize(("left", "right"), [(1.01, 0.0), (0.0, -2.0), (math.nan, 0.0)])
def test_bad_wheel_commands_are_usage_errors(left: float, right: float) -> None:
    w = one()
    with raises_usage_error(match="PWM"):
        w.set_wheels("a", left, right)
    assert tuple(w.truth.wheel_commands()[0]) == (0.0, 0.0)


def test_unknown_robot() -> None:
    w = one()
    with raises_usage_error(match="'zz'"):
        w.set_wheels("zz", 0.1, 0.1)
    with raises_usage_error():
        w.actuator(3)
    with raises_usage_error():
        w.truth.index_of("zz")


def test_ground_truth_arrays_are_read_only_copies() -> None:
    w = one()
    positions = w.truth.positions()
    with pytest.raises(ValueError, match="read-only"):
        positions[0, 0] = 9.0
    w.set_wheels("a", 0.3, 0.3)
    w.step(1.0)
    assert positions[0, 0] == 1.0


def test_trace_records_poses_periodically() -> None:
    w = one(config=WorldConfig(trace_period_s=0.5))
    w.set_wheels("a", 0.3, 0.3)
    w.advance_to(2.0)
    trace = w.truth.trace()
    assert trace.times_s == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0])
    assert trace.positions_m.shape == (5, 1, 2)
    assert np.all(np.diff(trace.positions_m[:, 0, 0]) > 0)
    assert one().truth.trace().positions_m.shape == (0, 1, 2)


def test_params_and_robot_count_must_match() -> None:
    scene = Scene(6.0, 4.0, robots=(RobotStart("a", 1, 1),), source="x.toml")
    with raises_usage_error(match=r"x\.toml: 1 robots but 2 parameter sets"):
        World(scene, rng=np.random.default_rng(0), params=[NOMINAL, NOMINAL])


def test_scene_initial_charge_overrides_params() -> None:
    scene = Scene(6.0, 4.0, robots=(RobotStart("a", 1, 1, initial_charge=0.25),))
    w = World(scene, rng=np.random.default_rng(0))
    assert w.truth.params[0].initial_charge == 0.25


@pytest.mark.parametrize(
    "fields",
    [{"substep_s": 0.0}, {"substep_s": math.inf}, {"carrier_period_s": 0.001}],
)
def test_bad_world_config_is_a_usage_error(fields: dict[str, float]) -> None:
    with raises_usage_error(match="WorldConfig"):
        WorldConfig(**fields)


def test_placing_a_robot_onto_a_wall_is_a_usage_error_and_moves_nothing() -> None:
    w = one()
    before = w.truth.pose("a")
    with raises_usage_error(match="cannot place robot 'a'"):
        w.place("a", 0.01, 1.0, 0.0)
    assert w.truth.pose("a") == before


def test_sub_step_too_long_for_the_robot_is_refused() -> None:
    with raises_usage_error(match="substep_s"):
        one(config=WorldConfig(substep_s=0.2))


def test_floor_noise_spreads_headings() -> None:
    headings = []
    for seed in range(12):
        w = one(x=0.5, floor=Floor(), seed=seed)
        w.set_wheels("a", 0.3, 0.3)
        w.advance_to(3.0)
        headings.append(w.truth.pose("a").heading_rad)
    spread = math.degrees(float(np.std(headings)))  # about 0.6 m driven: about 2 degrees
    assert 0.5 < spread < 10.0


# -- invariant: nothing ever overlaps ------------------------------------------------------


def violations(w: World, obstacles: Sequence[Obstacle]) -> list[str]:
    """An independent check of the geometry invariant, written with plain math."""
    found = []
    r = NOMINAL.radius_m
    scene = w.truth.scene
    poses = w.truth.poses()
    for name, p in zip(w.names, poses, strict=True):
        if not (r <= p.x_m <= scene.width_m - r and r <= p.y_m <= scene.height_m - r):
            found.append(f"{name} in a wall at {p}")
        for o in obstacles:
            if isinstance(o, Circle):
                gap = math.hypot(p.x_m - o.x_m, p.y_m - o.y_m) - o.radius_m
            else:
                dx = max(o.x_min_m - p.x_m, 0.0, p.x_m - o.x_max_m)
                dy = max(o.y_min_m - p.y_m, 0.0, p.y_m - o.y_max_m)
                gap = math.hypot(dx, dy)
            if gap < r - 1e-12:
                found.append(f"{name} inside {o.name} at {p}")
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            d = math.hypot(poses[i].x_m - poses[j].x_m, poses[i].y_m - poses[j].y_m)
            if d < 2 * r - 1e-12:
                found.append(f"{w.names[i]} overlaps {w.names[j]}")
    return found


obstacle_strategy = st.one_of(
    st.builds(
        lambda x, y, w, h: Rectangle("rect", x, y, x + w, y + h),
        st.floats(0.0, 1.6),
        st.floats(0.0, 1.6),
        st.floats(0.02, 0.5),
        st.floats(0.02, 0.5),
    ),
    st.builds(
        lambda x, y, r: Circle("circle", x, y, r),
        st.floats(0, 2),
        st.floats(0, 2),
        st.floats(0.01, 0.3),
    ),
)
duty = st.floats(-1.0, 1.0)
action = st.tuples(st.integers(0, 5), duty, duty, st.floats(0.0, 1.0))


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 6),
    obstacles=st.lists(obstacle_strategy, max_size=4),
    actions=st.lists(action, min_size=1, max_size=8),
    seed=st.integers(0, 2**32 - 1),
)
def test_robots_never_overlap_walls_obstacles_or_each_other(
    n: int, obstacles: list[Obstacle], actions: list[tuple[int, float, float, float]], seed: int
) -> None:
    starts = [RobotStart(f"r{i}", 0.3 + 0.25 * (i % 3), 0.3 + 0.25 * (i // 3)) for i in range(n)]
    keep = [o for o in obstacles if not _blocks_a_start(o, starts)]
    scene = Scene(2.0, 2.0, obstacles=tuple(keep), robots=tuple(starts), floor=Floor(0.2, 0.2))
    w = World(scene, rng=np.random.default_rng(seed))
    for robot, left, right, dt in actions:
        w.set_wheels(robot % n, left, right)
        w.step(dt)
        assert violations(w, keep) == []
    event(f"collisions: {'some' if w.truth.collisions() else 'none'}")


def _blocks_a_start(o: Obstacle, starts: Sequence[RobotStart]) -> bool:
    r = NOMINAL.radius_m + 0.01
    for s in starts:
        if isinstance(o, Circle):
            if math.hypot(s.x_m - o.x_m, s.y_m - o.y_m) < o.radius_m + r:
                return True
        elif o.x_min_m - r < s.x_m < o.x_max_m + r and o.y_min_m - r < s.y_m < o.y_max_m + r:
            return True
    return False
