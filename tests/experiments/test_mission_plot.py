"""trajectories.png and rssi.png: the phase per sample, the final links, and the files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm.experiments.coverage import link_matrix_dbm
from swarm.experiments.mission_plot import (
    Phase,
    final_links,
    phase_of,
    phases_at,
    plot_rssi,
    plot_trajectories,
)
from tests.helpers.mission_record import Leg, synthetic_record

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("state", "phase"),
    [
        ("WAITING", Phase.WAITING),
        ("ASCENDING", Phase.ASCENDING),
        ("WALKER_ASCENDING", Phase.ASCENDING),
        ("WALKER_REQUESTING", Phase.REQUESTING),
        ("DESCENDING", Phase.DESCENDING),
        ("RELEASING", Phase.RELEASING),
        ("STANDING", Phase.SENTRY),
        ("SENTRY_BEACONING", Phase.SENTRY),
        ("SENTRY_RELAYING", Phase.SENTRY),
        ("measure", Phase.UNKNOWN),
    ],
)
def test_a_chain_state_names_its_phase(state: str, phase: Phase) -> None:
    assert phase_of(state) is phase


def test_each_sample_takes_the_phase_of_the_last_change_at_or_before_it() -> None:
    record = synthetic_record(legs=(Leg(1, 3.0, 9.0, (5.0, 1.0)),), end_s=12.0)
    # 02: ASCENDING at 3 s, DESCENDING at 7 s, RELEASING at 9 s, STANDING at 10 s.
    times = np.array([0.0, 2.5, 3.0, 6.5, 7.0, 9.5, 11.0])
    assert phases_at(record, "02", times) == [
        Phase.WAITING,  # before the first change: its source
        Phase.WAITING,
        Phase.ASCENDING,
        Phase.ASCENDING,
        Phase.DESCENDING,
        Phase.RELEASING,
        Phase.SENTRY,
    ]
    assert phases_at(record, "01", times) == [Phase.UNKNOWN] * 7
    assert phases_at(record, "02", times, machine="ascent") == [Phase.UNKNOWN] * 7


def test_the_final_links_are_exactly_the_up_pairs() -> None:
    record = synthetic_record()
    power = link_matrix_dbm(
        record.channel, record.final_positions_m, record.final_headings_rad, record.radio_channel
    )
    for level in (-80.0, -70.0, -95.0):
        links = final_links(record, level)
        expect = {(i, j) for i in range(4) for j in range(i + 1, 4) if power[i, j] >= level}
        assert {(i, j) for i, j, _ in links} == expect
        assert all(dbm == pytest.approx(power[i, j]) for i, j, dbm in links)
    assert (0, 3) not in {(i, j) for i, j, _ in final_links(record, -80.0)}  # 25.5 m apart
    assert final_links(record, -20.0) == []


@pytest.mark.parametrize("scene_name", ["corridor", "hall"])
def test_the_pictures_are_written_as_png(tmp_path: Path, scene_name: str) -> None:
    record = synthetic_record(
        scene_name=scene_name, legs=(Leg(1, 2.0, 20.0, (6.0, 1.5)),), end_s=30.0
    )
    for draw, name in ((plot_trajectories, "trajectories.png"), (plot_rssi, "rssi.png")):
        out = draw(record, tmp_path / name)
        assert out == tmp_path / name
        assert out.read_bytes()[:8] == PNG
