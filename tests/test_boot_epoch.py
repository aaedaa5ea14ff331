"""The boot epoch rises on every start and survives as a file."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.boot_epoch import EPOCH_FILE, next_epoch, read_epoch
from swarm.errors import ConfigError
from swarm.protocol.message import MAX_EPOCH


def test_epochs_rise_from_one_and_are_on_disk_before_they_are_used(tmp_path: Path) -> None:
    state = tmp_path / "state" / "bot2"
    assert read_epoch(state) == 0
    assert [next_epoch(state) for _ in range(3)] == [1, 2, 3]
    assert (state / EPOCH_FILE).read_text() == "3\n"
    assert sorted(p.name for p in state.iterdir()) == [EPOCH_FILE]


@pytest.mark.parametrize("text", ["", "x", "-1", "1.5", str(MAX_EPOCH + 1)])
def test_a_file_that_holds_no_epoch_is_named(tmp_path: Path, text: str) -> None:
    (tmp_path / EPOCH_FILE).write_text(text)
    with pytest.raises(ConfigError, match=rf"{tmp_path / EPOCH_FILE}: must hold the boot epoch"):
        next_epoch(tmp_path)


def test_an_epoch_at_its_maximum_is_refused(tmp_path: Path) -> None:
    (tmp_path / EPOCH_FILE).write_text(str(MAX_EPOCH))
    with pytest.raises(ConfigError, match="at its maximum"):
        next_epoch(tmp_path)


def test_a_state_dir_that_cannot_be_made_is_named(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match=r"file/bot: cannot make the state directory"):
        next_epoch(tmp_path / "file" / "bot")
