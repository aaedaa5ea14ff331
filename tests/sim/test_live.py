"""serve_world in process, over ``memq://``, for a second and a half of world time: what it
writes, what it says, and that it cleans up. (Driving it over LCM from another process is
tests/cli/test_world.py's.)"""

from __future__ import annotations

import asyncio
import csv
from pathlib import Path

import lcm
import pytest

from swarm.errors import ConfigError
from swarm.motion.calibration_file import load_calibrations
from swarm.sim.live import TRUTH_COLUMNS, Unplug, WorldOptions, parse_unplug, serve_world
from swarm.swarm_file import load_swarm_file


@pytest.mark.asyncio
async def test_serve_world_writes_its_files_and_unplugs_on_schedule(tmp_path: Path) -> None:
    said: list[str] = []
    ready: list[Path] = []
    options = WorldOptions(
        out=tmp_path, lcm_url="memq://", bots=2, duration_s=1.5, unplugs=(Unplug("02", 0.3, 0.4),)
    )

    def on_ready(path: Path) -> None:
        ready.append(path)
        config = load_swarm_file(path)  # complete when ready is told
        assert [b.port for b in config.bots] == [
            f"serial://{tmp_path / 'dev' / n}?baud=57600&api=1" for n in ("01", "02")
        ]
        assert all((tmp_path / "dev" / n).is_symlink() for n in ("01", "02"))

    await serve_world(options, on_ready, say=said.append, progress=said.append)
    assert ready == [tmp_path / "swarm.toml"]
    config = load_swarm_file(tmp_path / "swarm.toml")
    assert config.lcm == "memq://"
    assert config.roster == (1, 2)
    assert config.calibration_file == tmp_path / "calibration.toml"
    assert set(load_calibrations(tmp_path / "calibration.toml")) == {1, 2}
    rows = list(csv.reader((tmp_path / "truth.csv").read_text().splitlines()))
    assert tuple(rows[0]) == TRUTH_COLUMNS
    assert {r[1] for r in rows[1:]} == {"01", "02"}
    assert 10 <= len(rows[1:]) // 2 <= 17  # 10 Hz over 1.5 s
    channels = {event.channel for event in lcm.EventLog(str(tmp_path / "world.lcmlog"), "r")}
    assert channels == {"01/pose", "02/pose", "01/carrier_state", "02/carrier_state"}
    assert any("unplugged 02" in line for line in said)
    assert any("replugged 02" in line for line in said)
    assert not any((tmp_path / "dev").iterdir())


@pytest.mark.asyncio
async def test_a_stop_ends_it_and_bad_options_name_themselves(tmp_path: Path) -> None:
    stop = asyncio.Event()
    options = WorldOptions(out=tmp_path, lcm_url="memq://", bots=2)
    await serve_world(options, lambda path: stop.set(), stop=stop, say=print, progress=print)
    with pytest.raises(ConfigError, match="--unplug 07@1:1: no robot '07'"):
        await serve_world(
            WorldOptions(out=tmp_path, lcm_url="memq://", unplugs=(Unplug("07", 1, 1),)), print
        )
    with pytest.raises(ConfigError, match="--lcm udpm://nonsense"):
        await serve_world(WorldOptions(out=tmp_path, lcm_url="udpm://nonsense:x"), print)
    with pytest.raises(ConfigError, match="--bots"):
        await serve_world(WorldOptions(out=tmp_path, lcm_url="memq://", bots=1), print)


@pytest.mark.parametrize("text", ["02", "02@", "02@1", "@1:2", "02@x:1", "02@1:0", "02@-1:1"])
def test_unplug_specs_are_checked(text: str) -> None:
    with pytest.raises(ValueError, match=r"NAME@AT_S:FOR_S|seconds"):
        parse_unplug(text)
    assert parse_unplug("02@5:3") == Unplug("02", 5.0, 3.0)
