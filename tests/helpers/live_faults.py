"""The cross-process fault scenarios (tests/test_live_faults.py), run inside a network
namespace: ``python -m tests.helpers.live_faults SCENARIO OUT``.

Each scenario drives a live swarm (:class:`tests.helpers.live_swarm.LiveSwarm`), then
prints one JSON line of what it saw; every process's lines go to ``OUT/transcript.json``.
The test judges; this module only measures.

- ``chain``: 3 bots, ``explore`` at -55 dBm, no fault, until 03 reports the mission complete.
- ``kill``: the same swarm. Bot 01 (the anchor) is frozen (SIGSTOP) as soon as 02 has
  delivered its first order, in the middle of that command cycle, then killed (SIGKILL)
  and started again; the world unplugs 02's radio for 2 s at 25 s. Runs until 02 has gone on
  (a chain state change after both its reconnection and the restarted anchor's order).
- ``guard``: 2 bots. 02 is killed (SIGKILL) 0.2 s into a drive of its ascent; the world's
  log says when its robot's commands stopped, and the bot's own log which commands it sent.
- ``silent``: 2 bots. 01 is frozen (SIGSTOP) once 02 has its order; 02's commands to it
  fail and 02 goes on to the end of its mission.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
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
from swarm.lcmtypes.swarm_msgs import pose
from tests.helpers.live_swarm import LiveSwarm

CHAIN_LIMIT_S = 300.0
"""How long the whole chain may take before the scenario gives up (the issue asks for 3 minutes;
docs/robots.md gives the measured times)."""
AFTER_KILL_S = 2.0
ASCENT_BOUND_S = 240.0
"""An ascent ends, arrived or given up, within its own budget (``OursConfig.max_spins``, 80
spins of about 2.4 s); 02's to the anchor usually takes 20 to 45 s."""
LINK_DBM = "-50"
"""Short hops: the whole chain takes 78 to 158 s of sim time at -50 dBm (seeds 1 to 5)."""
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
        await swarm.start_world(3, "--link-dbm", LINK_DBM)
        for address in (2, 3):
            await swarm.start_bot(address)
            await swarm.wait_line(f"{address:02d}", r" running$", 30)
        await swarm.start_bot(1)
        t_started, _ = await swarm.wait_line("01", r" running$", 30)
        t_done, _ = await swarm.wait_line("03", r"event=mission_complete", CHAIN_LIMIT_S)
        result["mission_s"] = t_done - t_started
        result["duplicates"] = _duplicates(swarm, ["01", "02", "03"])
        result["notes"] = {
            name: [line.split(" ", 2)[2] for _, line in swarm.procs[name].lines if " note " in line]
            for name in ("01", "02", "03")
        }
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    return result


async def kill(out: Path) -> dict[str, Any]:
    swarm = LiveSwarm(out)
    result: dict[str, Any] = {}
    try:
        await swarm.start_world(3, "--link-dbm", LINK_DBM, "--unplug", "02@25:2")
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
        await swarm.start_bot(1)
        _, epoch = await swarm.wait_line("01", r"starting bot 1 epoch=(\d+)", 30)
        result["restarted_epoch"] = int(epoch.group(1))
        t_up, _ = await swarm.wait_line("02", r"link up again after", 90)
        t_dup, _ = await swarm.wait_line("02", r"event=ignored .*reason=a duplicate", 90)
        await swarm.wait_line("02", r"state chain ", ASCENT_BOUND_S, after=max(t_up, t_dup))
        lines_02 = [line for _, line in swarm.procs["02"].lines]
        result["reconnects_s"] = [
            float(m.group(1))
            for line in lines_02
            if (m := re.search(r"link up again after ([\d.]+) s", line))
        ]
        result["02_after_reconnect"] = [
            line.split(" ", 2)[2] for t, line in swarm.procs["02"].lines
            if t > t_up and " state chain " in line
        ]  # fmt: skip
        result["duplicates"] = _duplicates(swarm, ["01", "02", "03"])
        result["orders_to_02"] = [
            d for d in _deliveries(lines_02) if d[0] == "ASCEND_START"
        ]  # fmt: skip
        result["ignored_02"] = [
            line.split(" ", 2)[2] for line in lines_02 if "event=ignored" in line
        ]
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    return result


async def guard(out: Path, *, guarded: bool = True) -> dict[str, Any]:
    swarm = LiveSwarm(out)
    result: dict[str, Any] = {"guarded": guarded}
    extra = () if guarded else ("--no-guard",)
    try:
        await swarm.start_world(2, "--link-dbm", "-55")
        await swarm.start_bot(2, *extra)
        pid = None
        if guarded:
            _, found = await swarm.wait_line("02", r"motor guard pid=(\d+)", 30)
            pid = int(found.group(1))
        await swarm.wait_line("02", r" running$", 30)
        await swarm.start_bot(1)
        driving = r"state ours_ascent \w+ -> DRIVING"
        t_driving, _ = await swarm.wait_line("02", driving, 90)
        await asyncio.sleep(max(0.0, t_driving + 0.2 - time.time()))
        result["killed_at"] = swarm.signal("02", signal.SIGKILL)
        await swarm.procs["02"].proc.wait()
        await asyncio.sleep(AFTER_KILL_S)
        result["guard_alive_after_kill"] = pid is not None and _alive(pid)
    finally:
        result["exit_codes"] = await swarm.stop_all()
        _save(swarm, out)
    result["commands_02"] = _commands(out / "world" / "world.lcmlog", "02/base_cmd")
    result["bot_commands_02"] = _commands(out / "02-0.lcmlog", "02/base_cmd")
    result["guard_stop"] = _foreign_stop(
        result["commands_02"], result["bot_commands_02"], result["killed_at"]
    )
    result["guard_lines"] = [line for _, line in swarm.procs["02"].lines if "motor-guard" in line]
    result["moved_after_kill_m"] = _moved_after(
        out / "world" / "world.lcmlog", "02", result["killed_at"], AFTER_KILL_S
    )
    return result


async def unguarded(out: Path) -> dict[str, Any]:
    """``guard`` without the guard: what the original system did (the robot drives on)."""
    return await guard(out, guarded=False)


def _foreign_stop(
    heard: list[list[float]], sent: list[list[float]], killed: float
) -> list[float] | None:
    """The first stop the world heard after the kill that the bot did not send: the guard's.
    (A command the bot published as it was killed may be missing from its own log, so the
    first command after the kill is not enough.)"""
    mine = {(c[3], c[4]) for c in sent}
    for c in heard:
        if c[0] > killed and (c[3], c[4]) not in mine and c[1] == c[2] == 0.0:
            return c
    return None


def _moved_after(log: Path, bot: str, since: float, span_s: float) -> float:
    """How far ``bot`` went in the ``span_s`` after wall time ``since``, by the poses of the
    world's log (ground truth)."""
    poses = []
    events = lcm.EventLog(str(log), "r")
    try:
        for event in events:
            t = event.timestamp / 1e6
            if event.channel == f"{bot}/pose" and since <= t <= since + span_s:
                p = pose.decode(event.data)
                poses.append((float(p.x_m), float(p.y_m)))
    finally:
        events.close()
    return sum(math.dist(a, b) for a, b in itertools.pairwise(poses))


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


def _commands(path: Path, channel: str) -> list[list[float]]:
    """[log time s, left, right, header.time, header.seq] of every command logged on
    ``channel`` in ``path`` (the header is what its sender put on the wire)."""
    log = lcm.EventLog(str(path), "r")
    try:
        found = []
        for event in log:
            if event.channel == channel:
                m = base_cmd.decode(event.data)
                found.append(
                    [event.timestamp / 1e6, float(m.left_cmd), float(m.right_cmd),
                     float(m.header.time), float(m.header.seq)]
                )  # fmt: skip
        return found
    finally:
        log.close()


def _save(swarm: LiveSwarm, out: Path) -> None:
    (out / "transcript.json").write_text(json.dumps(swarm.transcript(), indent=1))


SCENARIOS = {
    "chain": chain, "kill": kill, "guard": guard, "unguarded": unguarded, "silent": silent,
}  # fmt: skip


def main() -> None:
    name, out = sys.argv[1], Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    result = asyncio.run(SCENARIOS[name](out))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
