"""The cross-process fault scenarios (tests/test_live_faults.py), run inside a network
namespace: ``python -m tests.helpers.live_faults SCENARIO OUT``.

Each scenario drives a live swarm (:class:`tests.helpers.live_swarm.LiveSwarm`), then
prints one JSON line of what it saw; every process's lines go to ``OUT/transcript.json``.
The test judges; this module only measures.

- ``chain``: 3 bots, ``explore`` at -55 dBm. Bot 01 (the anchor) is frozen (SIGSTOP) as
  soon as 02 has delivered its first order, in the middle of that command cycle, then
  killed (SIGKILL) and started again. The world unplugs 02's radio for 2 s at 15 s.
  Runs until 03 reports the mission complete.
- ``guard``: 2 bots. 02 is killed (SIGKILL) while it drives; the world's log says when
  its robot's commands stopped.
- ``silent``: 2 bots. 01 is frozen (SIGSTOP) once 02 has its order; 02's commands to it
  fail and 02 goes on to the end of its mission.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import lcm

from swarm.lcmtypes.fearing import base_cmd
from tests.helpers.live_swarm import LiveSwarm

CHAIN_LIMIT_S = 180.0
DELIVERED = re.compile(r"delivered (\w+) from (\d+) epoch=(\d+) seq=(\d+)$")


def _deliveries(lines: list[str]) -> list[tuple[str, int, int, int]]:
    found = []
    for line in lines:
        if m := DELIVERED.search(line):
            found.append((m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(4))))
    return found


def _duplicates(swarm: LiveSwarm, names: list[str]) -> dict[str, list[Any]]:
    """Per bot (its current process), the (kind, src, epoch, seq) delivered more than once."""
    out = {}
    for name in names:
        counts = Counter(_deliveries([line for _, line in swarm.procs[name].lines]))
        out[name] = [list(k) for k, n in counts.items() if n > 1]
    return out


async def chain(out: Path) -> dict[str, Any]:
    swarm = LiveSwarm(out)
    result: dict[str, Any] = {}
    try:
        await swarm.start_world(3, "--link-dbm", "-55", "--unplug", "02@15:2")
        for address in (2, 3):
            await swarm.start_bot(address)
            await swarm.wait_line(f"{address:02d}", r" running$", 30)
        await swarm.start_bot(1)
        await swarm.wait_line("02", r"delivered ASCEND_START from 1 epoch=1 ", 30)
        swarm.signal("01", signal.SIGSTOP)
        frozen = [line for _, line in swarm.procs["01"].lines]
        result["anchor_completed_before_freeze"] = any(
            "completed ASCEND_START" in line for line in frozen
        )
        swarm.signal("01", signal.SIGKILL)
        await swarm.procs["01"].proc.wait()
        started = time.time()
        await swarm.start_bot(1)
        _, epoch = await swarm.wait_line("01", r"starting bot 1 epoch=(\d+)", 30)
        result["restarted_epoch"] = int(epoch.group(1))
        t_done, _ = await swarm.wait_line("03", r"event=mission_complete", CHAIN_LIMIT_S)
        result["mission_s"] = t_done - started
        result["duplicates"] = _duplicates(swarm, ["01", "02", "03"])
        result["orders_to_02"] = [
            d for d in _deliveries([line for _, line in swarm.procs["02"].lines])
            if d[0] == "ASCEND_START"
        ]  # fmt: skip
        lines_02 = [line for _, line in swarm.procs["02"].lines]
        result["reconnects"] = [
            float(m.group(1))
            for line in lines_02
            if (m := re.search(r"link up again after ([\d.]+) s", line))
        ]
        result["ignored_02"] = [line for line in lines_02 if "event=ignored" in line]
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    return result


async def guard(out: Path) -> dict[str, Any]:
    swarm = LiveSwarm(out)
    result: dict[str, Any] = {}
    try:
        await swarm.start_world(2, "--link-dbm", "-55")
        await swarm.start_bot(2)
        _, pid = await swarm.wait_line("02", r"motor guard pid=(\d+)", 30)
        await swarm.wait_line("02", r" running$", 30)
        await swarm.start_bot(1)
        moving = r"state ours_ascent \w+ -> (SPINNING|DRIVING)"
        t_moving, _ = await swarm.wait_line("02", moving, 60)
        await asyncio.sleep(max(0.0, t_moving + 0.5 - time.time()))
        result["killed_at"] = swarm.signal("02", signal.SIGKILL)
        await swarm.procs["02"].proc.wait()
        await asyncio.sleep(2.0)
        result["guard_alive_after_2s"] = _alive(int(pid.group(1)))
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    result["commands_02"] = _commands(out / "world" / "world.lcmlog", "02/base_cmd")
    return result


async def silent(out: Path) -> dict[str, Any]:
    swarm = LiveSwarm(out)
    result: dict[str, Any] = {}
    try:
        await swarm.start_world(2, "--link-dbm", "-55")
        await swarm.start_bot(2)
        await swarm.wait_line("02", r" running$", 30)
        await swarm.start_bot(1)
        await swarm.wait_line("02", r"delivered ASCEND_START from 1 epoch=1 ", 30)
        silenced = swarm.signal("01", signal.SIGSTOP)
        t_done, _ = await swarm.wait_line("02", r"event=mission_complete", 150)
        result["until_complete_s"] = t_done - silenced
        lines = [line for _, line in swarm.procs["02"].lines]
        result["failed"] = [line.split(" ", 2)[2] for line in lines if " failed " in line]
        result["notes"] = [line.split(" ", 2)[2] for line in lines if " note " in line]
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    return result


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _commands(path: Path, channel: str) -> list[tuple[float, float, float]]:
    """(wall time s, left, right) of every command the world heard on ``channel``."""
    log = lcm.EventLog(str(path), "r")
    try:
        found = []
        for event in log:
            if event.channel == channel:
                msg = base_cmd.decode(event.data)
                found.append((event.timestamp / 1e6, float(msg.left_cmd), float(msg.right_cmd)))
        return found
    finally:
        log.close()


def _save(swarm: LiveSwarm, out: Path) -> None:
    (out / "transcript.json").write_text(json.dumps(swarm.transcript(), indent=1))


SCENARIOS = {"chain": chain, "guard": guard, "silent": silent}


def main() -> None:
    name, out = sys.argv[1], Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    result = asyncio.run(SCENARIOS[name](out))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
