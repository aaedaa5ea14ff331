"""Run inside a fresh network namespace (tests/cli/test_world.py): ``python -m swarm world``
as a subprocess over real UDP multicast on ``lo``, driven by an LcmMotorPort from here.

Usage: ``python -m tests.helpers.world_driver OUT SIGNAL`` (SIGNAL: TERM or INT). Starts the
world, waits for its ready line, drives robot 01 forward, waits until truth.csv shows it
moving and its battery heard, sends the signal, and prints one JSON line: the exit
status, robot 01's first and last positions, the log's channels, and what is left in
OUT/dev.
"""

from __future__ import annotations

import asyncio
import csv
import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import lcm

from swarm.cli.world import READY_PREFIX
from swarm.lcm_motor_port import LcmMotorPort
from tests.helpers.netns import LOOPBACK_LCM

WAIT_S = 20.0


def _positions(out: Path) -> list[tuple[float, float]]:
    with open(out / "truth.csv", newline="") as file:
        return [
            (float(r["x_m"]), float(r["y_m"])) for r in csv.DictReader(file) if r["bot"] == "01"
        ]


async def _drive(out: Path) -> None:
    port = LcmMotorPort.open(LOOPBACK_LCM, "01")
    async with asyncio.timeout(WAIT_S):
        while True:
            await port.set_pwm(0.5, 0.5)  # no acknowledgement on UDP: say it until it shows
            positions = _positions(out)
            moved = positions and abs(positions[-1][0] - positions[0][0]) > 0.05
            if moved and port.battery_voltage() is not None:
                break
            await asyncio.sleep(0.1)


def main(out: Path, signame: str) -> dict[str, Any]:
    world = subprocess.Popen(
        [sys.executable, "-m", "swarm", "world", "--bots", "2", "--lcm", LOOPBACK_LCM,
         "--out", str(out), "--duration-s", "60"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert world.stdout is not None
    lines = []
    for line in world.stdout:
        lines.append(line)
        if line.startswith(READY_PREFIX):
            break
    try:
        asyncio.run(_drive(out))
    except BaseException:
        world.kill()
        raise
    world.send_signal(getattr(signal, f"SIG{signame}"))
    status = world.wait(WAIT_S)
    positions = _positions(out)
    channels = sorted({e.channel for e in lcm.EventLog(str(out / "world.lcmlog"), "r")})
    return {
        "status": status,
        "ready": lines[-1].strip(),
        "first": positions[0],
        "last": positions[-1],
        "channels": channels,
        "left_in_dev": sorted(p.name for p in (out / "dev").iterdir()),
    }


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]), sys.argv[2])))
