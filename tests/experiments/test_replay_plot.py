"""replay's pictures: the spans of a machine, sender names, and the files drawn."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.errors import UsageError
from swarm.experiments.log_read import read_logs
from swarm.experiments.mission_log import write_lcm_log
from swarm.experiments.mission_record import StateChange
from swarm.experiments.replay_plot import (
    machine_spans,
    plot_replay_rssi,
    plot_replay_trajectories,
    plot_timeline,
    sender_names,
)
from tests.helpers.lcm_logs import WALL_T0_US, message, write_log
from tests.helpers.mission_record import Leg, synthetic_record

PNG = b"\x89PNG\r\n\x1a\n"


def test_a_machine_is_in_the_source_of_its_first_change_until_then() -> None:
    changes = [
        StateChange(2.0, "02", "chain", "WAITING", "ASCENDING", "walk"),
        StateChange(5.0, "02", "chain", "ASCENDING", "DESCENDING", "part_done"),
    ]
    assert machine_spans(changes, 9.0) == [
        (0.0, 2.0, "WAITING"),
        (2.0, 5.0, "ASCENDING"),
        (5.0, 9.0, "DESCENDING"),
    ]
    assert machine_spans(changes[:1], 1.0) == [(0.0, 2.0, "WAITING")]
    assert machine_spans([], 3.0) == []


def test_senders_are_named_by_their_bots_address() -> None:
    assert sender_names(("01", "02", "bot7", "walker")) == {1: "01", 2: "02", 7: "bot7"}
    assert sender_names(("01",), {1: "anchor", 4: "far"}) == {1: "anchor", 4: "far"}


def test_a_sim_log_draws_all_three_pictures(tmp_path: Path) -> None:
    record = synthetic_record(legs=(Leg(1, 2.0, 20.0, (6.0, 1.5)),), end_s=30.0)
    write_lcm_log(record, tmp_path / "run.lcmlog")
    replay = read_logs([tmp_path / "run.lcmlog"])
    senders = sender_names(replay.bots)
    for path in (
        plot_replay_trajectories(replay, tmp_path / "trajectories.png"),
        plot_replay_rssi(replay, tmp_path / "rssi.png", senders),
        plot_timeline(replay, tmp_path / "timeline.png"),
    ):
        assert path.read_bytes()[:8] == PNG


def test_a_log_without_poses_or_readings_draws_only_its_timeline(tmp_path: Path) -> None:
    cmd = message("base_cmd", 0, WALL_T0_US / 1e6, left_cmd=0.5, right_cmd=-0.5)
    write_log(tmp_path / "bot.lcmlog", [(WALL_T0_US, "02/base_cmd", cmd)])
    replay = read_logs([tmp_path / "bot.lcmlog"])
    assert plot_timeline(replay, tmp_path / "timeline.png").read_bytes()[:8] == PNG
    with pytest.raises(UsageError, match="no poses"):
        plot_replay_trajectories(replay, tmp_path / "trajectories.png")
    with pytest.raises(UsageError, match="no readings"):
        plot_replay_rssi(replay, tmp_path / "rssi.png", {})
