"""swarm/motion/ is pure: no module there imports a clock, randomness, threads or I/O loops."""

from __future__ import annotations

from pathlib import Path

import pytest

import swarm.motion
from tests.protocol.test_purity import forbidden_imports

MODULES = sorted(Path(swarm.motion.__file__).parent.rglob("*.py"))


def test_the_motion_package_is_found() -> None:
    names = {path.name for path in MODULES}
    assert {"calibration.py", "commands.py", "odometry.py", "calibration_file.py"} <= names


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_module_imports_no_io(path: Path) -> None:
    assert forbidden_imports(path.read_text(encoding="utf-8")) == []
