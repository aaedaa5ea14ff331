"""The LCM types: generated from their schema, current, and carrying the Zumy's fingerprints."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from swarm.lcmtypes.fearing import base_cmd, carrier_state, header, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change

ROOT = Path(__file__).resolve().parents[1]

# From lcm-gen 1.5 on the robot's own definitions (jlamyi/zumy, types/*.lcm at 5b29e20):
ZUMY_FINGERPRINTS = {
    header: "49ddc3b4426251a3",
    base_cmd: "918c5cc02072ca3f",
    carrier_state: "fa4dc721f5a6d20d",
    xbee: "639327e7ec8f4aff",
}


def _script() -> object:
    spec = importlib.util.spec_from_file_location("lcm_gen", ROOT / "scripts" / "lcm_gen.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["lcm_gen"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("kind", list(ZUMY_FINGERPRINTS), ids=lambda k: k.__name__)
def test_every_type_carries_the_zumys_fingerprint(kind: type) -> None:
    assert kind._get_packed_fingerprint().hex() == ZUMY_FINGERPRINTS[kind]  # type: ignore[attr-defined]


def test_the_committed_code_is_what_lcm_gen_writes_from_the_schema(tmp_path: Path) -> None:
    texts = _script().generate(tmp_path)  # type: ignore[attr-defined]
    committed = {
        f"{package}/{p.name}": p.read_text()
        for package in ("fearing", "swarm_msgs")
        for p in sorted((ROOT / "swarm" / "lcmtypes" / package).glob("*.py"))
    }
    stale = sorted(set(texts.items()) ^ set(committed.items()))
    assert not stale, f"run .venv/bin/python scripts/lcm_gen.py ({sorted({n for n, _ in stale})})"


def test_a_wheel_command_round_trips_with_its_header() -> None:
    cmd = base_cmd()
    cmd.header.seq = 7
    cmd.header.time = 12.5
    cmd.left_cmd, cmd.right_cmd = 0.25, -0.5
    back = base_cmd.decode(cmd.encode())
    assert (back.header.seq, back.header.time, back.left_cmd, back.right_cmd) == (
        7,
        12.5,
        0.25,
        -0.5,
    )
    with pytest.raises(ValueError, match="Decode error"):
        carrier_state.decode(cmd.encode())  # another type's fingerprint


def test_the_projects_own_types_round_trip() -> None:
    where = pose()
    where.bot, where.x_m, where.y_m, where.heading_rad = "02", 1.5, -0.25, 3.0
    back = pose.decode(where.encode())
    assert (back.bot, back.x_m, back.y_m, back.heading_rad) == ("02", 1.5, -0.25, 3.0)
    change = state_change()
    change.bot, change.machine, change.source, change.dest, change.trigger = (
        "bot2",
        "ours_ascent",
        "measure",
        "drive",
        "window",
    )
    again = state_change.decode(change.encode())
    assert (again.machine, again.source, again.dest, again.trigger) == (
        "ours_ascent",
        "measure",
        "drive",
        "window",
    )
