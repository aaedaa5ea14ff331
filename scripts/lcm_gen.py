"""Regenerate the Python code of the LCM types (swarm/lcmtypes/*/) from their schema.

The schema files are swarm/lcmtypes/schema/*.lcm; the code is written by ``lcm-gen`` (shipped
in the ``lcm`` wheel) with the package prefix ``swarm.lcmtypes``, so ``fearing.base_cmd`` is
importable as ``swarm.lcmtypes.fearing.base_cmd`` and keeps the fingerprint of the robot's
own ``fearing.base_cmd``. ``tests/test_lcmtypes.py`` fails when the committed code differs
from what this script writes.

Run: ``.venv/bin/python scripts/lcm_gen.py``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "swarm" / "lcmtypes" / "schema"
PACKAGES = ("fearing", "swarm_msgs")


def lcm_gen() -> str:
    """The ``lcm-gen`` beside this interpreter, else on the PATH."""
    beside = Path(sys.executable).with_name("lcm-gen")
    found = str(beside) if beside.exists() else shutil.which("lcm-gen")
    if found is None:
        raise SystemExit("lcm-gen not found: pip install lcm")
    return found


def generate(out: Path) -> dict[str, str]:
    """The generated files (path under swarm/lcmtypes/ -> text), written under ``out``."""
    files = sorted(str(p) for p in SCHEMA.glob("*.lcm"))
    subprocess.run(
        [lcm_gen(), "-p", "--ppath", str(out), "--package-prefix", "swarm.lcmtypes", *files],
        check=True,
    )
    texts: dict[str, str] = {}
    for package in PACKAGES:
        for path in sorted((out / "swarm" / "lcmtypes" / package).glob("*.py")):
            texts[f"{package}/{path.name}"] = path.read_text()
    return texts


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        texts = generate(Path(tmp))
    for package in PACKAGES:
        shutil.rmtree(ROOT / "swarm" / "lcmtypes" / package, ignore_errors=True)
    for name, text in texts.items():
        target = ROOT / "swarm" / "lcmtypes" / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
        print(target.relative_to(ROOT))


if __name__ == "__main__":
    main()
