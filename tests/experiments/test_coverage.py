"""The missions' ground-truth metrics: links from the static field, reach, spread area."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.experiments.coverage import (
    DEFAULT_LINK_DBM,
    connected_to,
    link_distance_m,
    link_matrix_dbm,
    link_series_dbm,
    reach_m,
    spread_area_m2,
)
from swarm.sim.channel import Channel
from swarm.sim.scene import Scene
from tests.helpers.errors import raises_usage_error

RADIO = 0x0E


def test_the_static_field_is_reciprocal_so_links_are_up_both_ways() -> None:
    channel = Channel(4, None, seed=3)
    pos = np.array([[1.0, 1.0], [4.0, 1.5], [9.0, 1.0], [20.0, 1.0]])
    head = np.array([0.0, 1.0, 2.0, 3.0])
    power = link_matrix_dbm(channel, pos, head, RADIO)
    assert np.allclose(power, power.T)
    assert np.all(np.isneginf(np.diag(power)))
    assert power[0, 1] > power[0, 3]  # 3 m against 19 m


def test_connection_follows_up_links_breadth_first() -> None:
    up = np.zeros((5, 5), dtype=bool)
    for a, b in ((0, 1), (1, 2), (3, 4)):
        up[a, b] = up[b, a] = True
    assert connected_to(up, 0) == {0, 1, 2}
    assert connected_to(up, 4) == {3, 4}
    with raises_usage_error("square"):
        connected_to(np.zeros((2, 3), dtype=bool), 0)


def test_reach_is_the_farthest_bot_joined_to_the_anchor() -> None:
    pos = np.array([[0.5, 1.0], [8.0, 1.0], [16.0, 1.0], [30.0, 1.0]])
    up = np.zeros((4, 4), dtype=bool)
    for a, b in ((0, 1), (1, 2)):
        up[a, b] = up[b, a] = True  # bot 3 is out of range of everyone
    assert reach_m(pos, (0.5, 1.0), up, anchor=0) == pytest.approx(15.5)
    assert reach_m(pos, (0.5, 1.0), np.zeros((4, 4), dtype=bool), anchor=0) == 0.0


def test_the_link_distance_is_where_the_mean_reaches_the_level() -> None:
    channel = Channel(2, None, seed=1)
    d = link_distance_m(channel, DEFAULT_LINK_DBM, RADIO)
    assert 5.0 < d < 20.0
    assert channel.mean_dbm(np.array([d - 0.01]), RADIO, 0.0)[0] >= DEFAULT_LINK_DBM
    assert channel.mean_dbm(np.array([d + 0.01]), RADIO, 0.0)[0] < DEFAULT_LINK_DBM
    assert link_distance_m(channel, -70.0, RADIO) < d
    with raises_usage_error("still at least"):
        link_distance_m(channel, -300.0, RADIO)


def test_the_spread_area_grows_with_the_bots_and_is_bounded_by_the_arena() -> None:
    scene = Scene(20.0, 20.0, source="a test hall")
    channel = Channel(2, None, seed=5)
    one = spread_area_m2(channel, scene, np.array([[10.0, 10.0]]), np.zeros(1), RADIO, -80.0)
    two = spread_area_m2(
        channel, scene, np.array([[5.0, 10.0], [15.0, 10.0]]), np.zeros(2), RADIO, -80.0
    )
    assert 0.0 < one < two <= 400.0
    assert spread_area_m2(channel, scene, np.array([[10.0, 10.0]]), np.zeros(1), RADIO, 0.0) == 0


def test_a_link_series_equals_each_samples_matrix_and_holds_while_nobody_moves() -> None:
    channel = Channel(3, None, seed=5)
    rng = np.random.default_rng(2)
    pos = np.broadcast_to(np.array([[0.5, 1.0], [6.0, 1.0], [12.0, 1.0]]), (6, 3, 2)).copy()
    head = np.zeros((6, 3))
    pos[2:, 1] += rng.normal(0.0, 1.0, (4, 2))  # bot 1 moves from sample 2 on
    head[4:, 2] = 1.5  # bot 2 turns at sample 4
    series = link_series_dbm(channel, pos, head, RADIO)
    for k in range(6):
        assert np.allclose(series[k], link_matrix_dbm(channel, pos[k], head[k], RADIO))
        assert np.array_equal(series[k], series[k].T)
    assert np.array_equal(series[0], series[1])
    assert series[3, 0, 2] == series[2, 0, 2]  # neither bot 0 nor bot 2 moved
    with raises_usage_error("positions of 6 samples"):
        link_series_dbm(channel, pos[:, :2], head, RADIO)
