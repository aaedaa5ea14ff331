"""``python -m swarm world`` as a process, over LCM ``udpm://`` in a network namespace:
driven from another process, it moves robot 01, logs the channels, and exits 0 on SIGTERM
and on SIGINT, its links removed (tests/helpers/world_driver.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers.netns import needs_namespace, run_in_namespace


@needs_namespace
@pytest.mark.parametrize("signame", ["TERM", "INT"])
def test_world_is_driven_over_lcm_and_stops_cleanly_on_a_signal(
    tmp_path: Path, signame: str
) -> None:
    done = run_in_namespace("tests.helpers.world_driver", str(tmp_path), signame, timeout_s=60)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["status"] == 0
    assert result["ready"] == f"world: ready {tmp_path / 'swarm.toml'}"
    assert result["last"][0] - result["first"][0] > 0.05  # 01 drove forward, along +x
    assert {"01/base_cmd", "01/carrier_state", "01/pose", "02/pose"} <= set(result["channels"])
    assert "02/base_cmd" not in result["channels"]
    assert result["left_in_dev"] == []
