"""The motor guard's shell over real LCM: in process on ``memq://`` (one instance: memq does
not cross instances), and the ``motor-guard`` command over ``udpm://`` in a network namespace
(tests/helpers/motor_guard_driver.py). No timing is asserted beyond "the stop came, and not
before quiet_s of quiet"."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import os
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import lcm
import pytest

from swarm.cli import main
from swarm.errors import LinkError, UsageError
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, header
from swarm.motor_guard import STOP_COPIES, MotorGuard, spawn_guard
from tests.helpers.netns import needs_namespace, run_in_namespace

QUIET_S = 0.05
WAIT_S = 10.0


class Sender:
    """The bot's side: publishes commands on ``01/base_cmd`` and hears every one there."""

    def __init__(self, lc: lcm.LCM) -> None:
        self.lc = lc
        self.heard: list[tuple[float, float, float]] = []  # (loop time, left, right)
        self.stop_heard = asyncio.Event()
        self.stop_seqs: list[int] = []
        self.seq = 0
        lc.subscribe("01/base_cmd", self._on)

    def send(self, left: float, right: float) -> float:
        msg: Any = new_message(base_cmd)
        msg.header = new_message(header)
        msg.header.seq = self.seq
        msg.left_cmd, msg.right_cmd = left, right
        self.seq += 1
        self.lc.publish("01/base_cmd", msg.encode())
        return asyncio.get_running_loop().time()

    def _on(self, channel: str, data: bytes) -> None:
        msg = base_cmd.decode(data)
        self.heard.append((asyncio.get_running_loop().time(), msg.left_cmd, msg.right_cmd))
        if msg.left_cmd == msg.right_cmd == 0.0:
            self.stop_seqs.append(msg.header.seq)
            self.stop_heard.set()


async def _settle() -> None:
    for _ in range(5):
        await asyncio.sleep(0)


@contextlib.asynccontextmanager
async def _guarding(guard: MotorGuard) -> AsyncIterator[None]:
    """``guard`` running (subscribed) for the block, then cancelled as a supervisor would."""
    task = asyncio.ensure_future(guard.run())
    await _settle()
    try:
        yield
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


@pytest.mark.asyncio
async def test_quiet_commands_get_one_stop_not_before_quiet_s() -> None:
    lc = lcm.LCM("memq://")
    sender = Sender(lc)
    guard = MotorGuard(lc, "01", quiet_s=QUIET_S)
    async with _guarding(guard):
        for _ in range(3):
            last_s = sender.send(0.25, 0.25)
            await asyncio.sleep(QUIET_S / 5)
        await asyncio.wait_for(sender.stop_heard.wait(), WAIT_S)
        stop_s = sender.heard[-1][0]
        assert stop_s - last_s >= QUIET_S
        heard = [(left, right) for _, left, right in sender.heard]
        assert heard == [(0.25, 0.25)] * 3 + [(0.0, 0.0)]
        assert len(guard.stops) == 1
        assert guard.stops[0].quiet_s >= QUIET_S
        assert guard.stops[0].last.left == pytest.approx(0.25)
        assert guard.core.still
        assert guard.core.next_deadline() is None


@pytest.mark.asyncio
async def test_a_sender_that_ends_with_a_stop_gets_no_extra_stop() -> None:
    lc = lcm.LCM("memq://")
    sender = Sender(lc)
    guard = MotorGuard(lc, "01", quiet_s=QUIET_S)
    async with _guarding(guard):
        sender.send(0.25, -0.25)
        sender.send(0.0, 0.0)
        await asyncio.wait_for(sender.stop_heard.wait(), WAIT_S)
        await _settle()
        assert guard.core.still
        assert guard.core.next_deadline() is None  # it can never ask now
        await asyncio.sleep(4 * QUIET_S)
        assert guard.stops == []
        assert len(sender.heard) == 2


@pytest.mark.asyncio
async def test_with_a_parent_it_stops_the_robot_then_returns_once_the_parent_is_gone() -> None:
    parent = await asyncio.create_subprocess_exec(
        sys.executable, "-c", "import time; time.sleep(60)"
    )
    lc = lcm.LCM("memq://")
    sender = Sender(lc)
    guard = MotorGuard(lc, "01", quiet_s=QUIET_S)
    task = asyncio.ensure_future(guard.run(parent=parent.pid))
    await _settle()
    sender.send(0.5, 0.5)
    parent.kill()
    await parent.wait()
    await asyncio.wait_for(task, WAIT_S)  # returns by itself, once every copy is out
    assert len(guard.stops) == 1
    while lc.handle_timeout(100) > 0:  # the guard served this instance; its stops are queued
        pass
    assert [cmd for _, *cmd in sender.heard] == [[0.5, 0.5]] + [[0.0, 0.0]] * STOP_COPIES


@pytest.mark.asyncio
async def test_each_stop_goes_out_as_copies_with_their_own_seq_and_counts_once() -> None:
    lc = lcm.LCM("memq://")
    sender = Sender(lc)
    guard = MotorGuard(lc, "01", quiet_s=QUIET_S, stop_copies=3, stop_gap_s=0.02)
    async with _guarding(guard):
        sender.send(0.25, 0.25)
        await asyncio.sleep(QUIET_S + 0.3)
        assert sender.stop_seqs == [0, 1, 2]
        times = [t for t, left, right in sender.heard if left == right == 0.0]
        assert all(later - earlier >= 0.02 for earlier, later in itertools.pairwise(times))
        assert len(guard.stops) == 1
        assert guard.core.still


@pytest.mark.asyncio
async def test_a_sender_that_comes_back_between_copies_gets_no_late_stop() -> None:
    lc = lcm.LCM("memq://")
    sender = Sender(lc)
    guard = MotorGuard(lc, "01", quiet_s=0.3, stop_copies=3, stop_gap_s=0.1)
    async with _guarding(guard):
        sender.send(0.25, 0.25)
        await asyncio.wait_for(sender.stop_heard.wait(), WAIT_S)
        for _ in range(4):  # back at once, within the guard's quiet time, past both copies
            sender.send(0.5, 0.5)
            await asyncio.sleep(0.1)
        heard = [cmd for _, *cmd in sender.heard]
        assert heard == [[0.25, 0.25], [0.0, 0.0]] + [[0.5, 0.5]] * 4
        assert not guard.core.still


def test_a_guard_needs_a_copy_and_a_positive_gap() -> None:
    lc = lcm.LCM("memq://")
    with pytest.raises(UsageError, match="stop_copies"):
        MotorGuard(lc, "01", stop_copies=0)
    with pytest.raises(UsageError, match="stop_gap_s"):
        MotorGuard(lc, "01", stop_gap_s=0.0)


@pytest.mark.asyncio
async def test_a_parent_already_gone_and_a_still_robot_return_at_once() -> None:
    parent = await asyncio.create_subprocess_exec(sys.executable, "-c", "pass")
    await parent.wait()
    guard = MotorGuard(lcm.LCM("memq://"), "01", quiet_s=QUIET_S)
    await asyncio.wait_for(guard.run(parent=parent.pid), WAIT_S)
    assert guard.stops == []


@pytest.mark.asyncio
async def test_a_message_that_does_not_decode_is_counted_and_ignored() -> None:
    lc = lcm.LCM("memq://")
    guard = MotorGuard(lc, "01", quiet_s=QUIET_S)
    task = asyncio.ensure_future(guard.run())
    await _settle()
    lc.publish("01/base_cmd", b"not a base_cmd")
    for _ in range(100):
        if guard.bad_messages:
            break
        await asyncio.sleep(0.01)
    assert guard.bad_messages == 1
    assert guard.core.still
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


def test_a_url_lcm_cannot_open_is_one_line_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["motor-guard", "--bot", "01", "--lcm", "nosuch://x"]) == 2
    err = capsys.readouterr().err
    assert "swarm motor-guard: error: --lcm nosuch://x: LCM cannot open it" in err
    assert "Traceback" not in err


def test_bad_options_name_themselves(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["motor-guard", "--bot", "01", "--lcm", "memq://", "--quiet-s", "0"]) == 2
    assert "--quiet-s" in capsys.readouterr().err


@needs_namespace
@pytest.mark.netns
@pytest.mark.parametrize("scenario", ["quiet", "ends_with_stop", "parent"])
def test_the_motor_guard_command_over_udpm(scenario: str) -> None:
    done = run_in_namespace("tests.helpers.motor_guard_driver", scenario, timeout_s=60.0)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    # quiet: the guard outlived the driver and held its stderr; run_in_namespace returned,
    # so it ended by itself once its parent was gone.
    assert result["guard_rc"] == (None if scenario == "quiet" else 0)
    assert result["guard_lines"][0].startswith("motor-guard 01: watching 01/base_cmd on udpm://")
    if scenario == "ends_with_stop":
        assert result["stops"] == 0
        assert len(result["guard_lines"]) == 1
    else:
        assert result["stops"] == 1
        assert result["stop_after_s"] >= result["quiet_s"]
        assert "published a stop after" in result["guard_lines"][1]


def test_spawn_guard_returns_once_the_guard_is_listening() -> None:
    guard = spawn_guard("01", "memq://", quiet_s=QUIET_S, stdout=subprocess.PIPE)
    try:
        assert guard.poll() is None
        assert guard.stdout is not None
        assert guard.stdout.readline().decode().startswith("motor-guard 01: watching 01/base_cmd")
    finally:
        guard.terminate()
        assert guard.wait(WAIT_S) == 0
        guard.stdout.close()  # type: ignore[union-attr]


def test_a_guard_that_exits_before_listening_is_an_error_with_its_status() -> None:
    with pytest.raises(LinkError, match=r"motor guard for 01 exited \(status 2\) before"):
        spawn_guard("01", "nosuch://x", stdout=subprocess.DEVNULL)


def test_a_guard_not_listening_in_time_is_an_error_and_is_killed() -> None:
    before = _guards()
    with pytest.raises(LinkError, match=r"motor guard for 01 was not listening within 0\.001 s"):
        spawn_guard("01", "memq://", stdout=subprocess.DEVNULL, ready_s=0.001)
    assert _guards() == before


def _guards() -> set[int]:
    """The pids of this process's children that are motor guards."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == os.getpid() and b"motor-guard" in cmdline:
            found.add(int(entry.name))
    return found
