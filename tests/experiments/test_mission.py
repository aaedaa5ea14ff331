"""Whole missions through every bot's stack: placement, completion, repeatability, the command.

The missions here keep their hops short (a high ``link_dbm``) so they finish in a few
hundred seconds of sim time; docs/missions.md measures the full-size ones.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import lcm
import pytest

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.cli import main
from swarm.errors import ConfigError, UsageError
from swarm.experiments.mission import MissionConfig, mission_scene, run_mission
from swarm.experiments.mission_summary import summary

SHORT = MissionConfig(bots=2, link_dbm=-60.0, until_s=900.0)


def test_explore_places_the_scene_slots_and_leapfrog_a_straight_chain() -> None:
    explore = mission_scene(MissionConfig(bots=3))
    assert [r.name for r in explore.robots] == ["01", "02", "03"]
    chain = mission_scene(MissionConfig(bots=4, mission=Mission.LEAPFROG, hop_m=1.5))
    xs = [r.x_m for r in chain.robots]
    assert xs == pytest.approx([0.5, 2.0, 3.5, 5.0])
    assert {r.y_m for r in chain.robots} == {1.0}


def test_a_chain_that_leaves_the_floor_or_too_many_bots_is_refused() -> None:
    with pytest.raises(ConfigError, match="--hop-m"):
        mission_scene(MissionConfig(bots=5, mission=Mission.LEAPFROG, hop_m=15.0))
    with pytest.raises(ConfigError, match="start slots"):
        mission_scene(MissionConfig(bots=9))
    with pytest.raises(UsageError, match="leapfrog"):
        MissionConfig(bots=2, mission=Mission.LEAPFROG)


def test_a_short_explore_completes_with_every_bot_a_sentry_and_repeats_exactly() -> None:
    first = run_mission(SHORT)
    assert first.completed
    assert set(first.final_states.values()) <= {"SENTRY_STANDING", "SENTRY_BEACONING"}
    assert [(a.bot, a.target) for a in first.ascents] == [("02", "01")]
    assert first.violations == []
    assert first.commands_failed == 0
    assert first.record.readings
    assert first.record.motor_commands
    assert first.record.battery
    first_moves = [(c.bot, c.source, c.dest) for c in first.record.states if c.machine == "chain"]
    assert first_moves[0] == ("01", "STANDING", "RELAYING")
    walked = first.record.final_positions_m[1] - first.record.final_positions_m[0]
    assert math.hypot(*walked) > 0.3
    again = run_mission(SHORT)
    a, b = summary(first), summary(again)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_sim_writes_its_four_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sim", "--bots", "3", "--mission", "leapfrog", "--hop-m", "0.6"]
    argv += ["--link-dbm", "-50", "--until", "1500", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "completed", "sim_time_s", "wall_s", "bots", "reach_m", "ideal_reach_m",
        "coverage_ratio", "connected_fraction", "spread_area_m2", "swarm_connected_fraction",
        "collisions", "commands_submitted", "commands_failed", "violations", "ascents",
        "final_positions", "base",
    ):  # fmt: skip
        assert key in data, key
    assert data["completed"], data["final_states"]
    assert sorted(data["final_positions"]) == ["01", "02", "03"]
    assert len(data["ascents"]) == 4
    assert all(a["duration_s"] > 1.0 for a in data["ascents"]), data["ascents"]
    assert (tmp_path / "trajectories.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "rssi.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    log = lcm.EventLog(str(tmp_path / "run.lcmlog"), "r")
    channels = {event.channel for event in log}
    assert {"01/base_cmd", "02/xbee", "03/pose", "01/state"} <= channels


def test_the_paper_algorithm_runs_the_same_missions() -> None:
    config = MissionConfig(
        bots=2, algorithm=Algorithm.PAPER, link_dbm=-60.0, until_s=600.0, calibrate=False
    )
    run = run_mission(config)
    assert run.completed
    assert [(a.bot, a.target) for a in run.ascents] == [("02", "01")]
    assert run.record.end_s < 600.0
    moved = run.record.final_positions_m[1] - run.record.final_positions_m[0]
    assert math.hypot(*moved) > 0.3
