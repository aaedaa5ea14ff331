"""A mission's ground-truth figures: reach, ideal reach, spread, and the time-weighted
connection shares, checked against a brute-force evaluation and hand-built traces."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from swarm.experiments.coverage import (
    connected_to,
    link_distance_m,
    link_matrix_dbm,
)
from swarm.experiments.mission_metrics import connection_fractions, mission_metrics
from swarm.experiments.mission_record import MissionRecord
from tests.helpers.errors import raises_usage_error
from tests.helpers.mission_record import Leg, synthetic_record

LINK_DBM = -80.0


def _brute_force(record: MissionRecord, link_dbm: float) -> tuple[float, float]:
    """Every sample's whole matrix, each sample weighed by the time to the next."""
    times = np.append(record.trace_times_s, record.end_s)
    pos = np.concatenate([record.trace_positions_m, record.final_positions_m[None]])
    head = np.concatenate([record.trace_headings_rad, record.final_headings_rad[None]])
    n = len(record.names)
    anchored = whole = 0.0
    for k in range(times.size - 1):
        up = link_matrix_dbm(record.channel, pos[k], head[k], record.radio_channel) >= link_dbm
        dt = times[k + 1] - times[k]
        anchored += dt * (len(connected_to(up, 0)) == n)
        whole += dt * ({1, 2, 3} <= connected_to(up, 1))
    span = times[-1] - times[0]
    return anchored / span, whole / span


def _hop_record(hops_m: list[list[float]], times_s: list[float], end_s: float) -> MissionRecord:
    """Four bots on the corridor's axis at the given x per sample (heading 0)."""
    record = synthetic_record(legs=(), end_s=1.0)
    xs = np.asarray(hops_m, dtype=np.float64)
    pos = np.stack([xs, np.ones_like(xs)], axis=-1)
    return replace(
        record,
        trace_times_s=np.asarray(times_s, dtype=np.float64),
        trace_positions_m=pos,
        trace_headings_rad=np.zeros(xs.shape),
        final_positions_m=pos[-1].copy(),
        final_headings_rad=np.zeros(xs.shape[1]),
        end_s=end_s,
    )


def test_the_incremental_shares_equal_a_brute_force_evaluation() -> None:
    record = synthetic_record()
    anchored, whole = connection_fractions(record, LINK_DBM)
    expected = _brute_force(record, LINK_DBM)
    assert (anchored, whole) == pytest.approx(expected, abs=1e-9)
    assert 0.0 < anchored < 1.0  # the script does lose the anchor for a while
    assert whole >= anchored


def test_each_sample_holds_until_the_next_and_the_final_poses_close_the_series() -> None:
    near, far = [0.5, 3.0, 6.0, 9.0], [0.5, 3.0, 6.0, 39.0]
    # Connected for 0-10 s, bot 4 out of range for 10-40 s, back for 40-60 s: 30 of 60 s.
    record = _hop_record([near, far, far, near], [0.0, 10.0, 20.0, 40.0], end_s=60.0)
    up = link_matrix_dbm(record.channel, record.trace_positions_m[0], np.zeros(4), 0x0E)
    assert len(connected_to(up >= LINK_DBM, 0)) == 4  # the premise of the figures below
    assert connection_fractions(record, LINK_DBM) == pytest.approx((0.5, 0.5))
    split = [0.5, 3.0, 36.0, 39.0]  # bots 3 and 4 together, far from 1 and 2
    record = _hop_record([near, split], [0.0, 15.0], end_s=60.0)
    assert connection_fractions(record, LINK_DBM) == pytest.approx((0.25, 0.25))
    away = [0.5, 30.0, 33.0, 36.0]  # the three walkers together, the anchor alone
    record = _hop_record([near, away], [0.0, 15.0], end_s=60.0)
    assert connection_fractions(record, LINK_DBM) == pytest.approx((0.25, 1.0))


def test_a_record_without_a_trace_is_judged_by_its_final_poses() -> None:
    record = _hop_record([[0.5, 3.0, 6.0, 9.0]], [5.0], end_s=5.0)
    assert connection_fractions(record, LINK_DBM) == (1.0, 1.0)
    empty = replace(record, trace_times_s=np.zeros(0))
    assert connection_fractions(empty, LINK_DBM) == (1.0, 1.0)
    apart = replace(empty, final_positions_m=np.array([[0.5, 1], [15, 1], [25, 1], [39, 1]]))
    assert connection_fractions(apart, LINK_DBM) == (0.0, 0.0)


def test_the_figures_at_the_final_poses() -> None:
    record = synthetic_record()
    metrics = mission_metrics(record, LINK_DBM)
    ideal = 3 * link_distance_m(record.channel, LINK_DBM, record.radio_channel)
    assert metrics.ideal_reach_m == pytest.approx(ideal)
    assert metrics.coverage_ratio == pytest.approx(metrics.reach_m / ideal)
    power = link_matrix_dbm(
        record.channel, record.final_positions_m, record.final_headings_rad, record.radio_channel
    )
    joined = sorted(connected_to(power >= LINK_DBM, 0))
    farthest = max(np.hypot(*(record.final_positions_m[j] - record.base_m)) for j in joined)
    assert metrics.reach_m == pytest.approx(farthest)
    assert 0.0 < metrics.spread_area_m2 <= 40.0 * 2.0
    assert metrics.final_positions_m[3][0] == "04"
    assert metrics.final_positions_m[3][1] == pytest.approx(26.0)


def test_the_figures_serialise_under_the_summarys_keys() -> None:
    metrics = mission_metrics(synthetic_record(legs=(Leg(1, 1.0, 5.0, (4.0, 1.0)),), end_s=8.0))
    data = json.loads(json.dumps(metrics.as_json()))
    assert set(data) >= {
        "reach_m",
        "ideal_reach_m",
        "coverage_ratio",
        "connected_fraction",
        "spread_area_m2",
        "swarm_connected_fraction",
        "final_positions",
        "base",
    }
    assert data["final_positions"]["02"] == pytest.approx([4.0, 1.0])
    assert data["base"] == [0.5, 1.0]


def test_a_malformed_record_is_a_usage_error() -> None:
    record = synthetic_record(legs=(), end_s=2.0)
    with raises_usage_error("final poses"):
        mission_metrics(replace(record, final_headings_rad=np.zeros(3)))
    with raises_usage_error("must not decrease"):
        connection_fractions(replace(record, end_s=0.2), LINK_DBM)
