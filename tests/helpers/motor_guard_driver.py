"""Run inside a fresh network namespace (tests/test_motor_guard.py): the real ``motor-guard``
command over UDP multicast on ``lo``, against a sender of ``01/base_cmd`` on its own LCM.

Scenarios (the first argument):

- ``quiet``: the guard is started by :func:`swarm.motor_guard.spawn_guard` (its parent: this
  process); drives, then silence; the guard's stop is heard; this process ends and the guard,
  its parent gone and the robot still, ends by itself.
- ``ends_with_stop``: drives, then a stop; no stop from the guard in 4 quiet spells; SIGTERM.
- ``parent``: the guard's ``--parent`` is a child process here; drives; the child is killed;
  the guard stops the robot and exits by itself.

Prints one JSON line: stops heard from the guard, the time from the last drive to its stop,
the guard's output lines and exit status (None for ``quiet``: the guard outlives this
process, and holds its stderr open, so ``run_in_namespace`` returns only once it has ended).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from typing import Any

import lcm

from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, header
from swarm.motor_guard import spawn_guard
from tests.helpers.netns import LOOPBACK_LCM

QUIET_S = 0.2
WAIT_S = 20.0


class Sender:
    def __init__(self) -> None:
        self.lc = lcm.LCM(LOOPBACK_LCM)
        self.seq = 0
        self.stops_s: list[float] = []
        self.lc.subscribe("01/base_cmd", self._on)

    def send(self, left: float, right: float) -> float:
        """Publish a command; the monotonic time just *before* it went out (the guard may
        hear it before ``publish`` returns, so a time taken after could be late)."""
        msg: Any = new_message(base_cmd)
        msg.header = new_message(header)
        msg.header.seq = self.seq
        msg.header.time = time.time()
        msg.left_cmd, msg.right_cmd = left, right
        self.seq += 1
        sent_s = time.monotonic()
        self.lc.publish("01/base_cmd", msg.encode())
        return sent_s

    def listen(self, seconds: float, *, until_stops: int | None = None) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            if until_stops is not None and len(self.stops_s) >= until_stops:
                return
            self.lc.handle_timeout(max(1, int(left * 1000)))

    def _on(self, channel: str, data: bytes) -> None:
        msg = base_cmd.decode(data)
        if msg.left_cmd == msg.right_cmd == 0.0:
            self.stops_s.append(time.monotonic())


def _guard(parent: int) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "swarm", "motor-guard", "--bot", "01"]
    command += ["--lcm", LOOPBACK_LCM, "--quiet-s", str(QUIET_S), "--parent", str(parent)]
    return subprocess.Popen(command, stdout=subprocess.PIPE, start_new_session=True)


def _drive(sender: Sender) -> float:
    last_s = 0.0
    for _ in range(5):
        last_s = sender.send(0.25, 0.25)
        sender.listen(QUIET_S / 5)
    return last_s


def main(scenario: str) -> None:
    sender = Sender()
    parent: subprocess.Popen[bytes] | None = None
    if scenario == "quiet":
        guard = spawn_guard("01", LOOPBACK_LCM, quiet_s=QUIET_S, stdout=subprocess.PIPE)
    else:
        parent = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        guard = _guard(parent.pid)
    assert guard.stdout is not None
    lines = [guard.stdout.readline().decode().strip()]  # it is listening
    last_s = _drive(sender)
    if scenario == "ends_with_stop":
        sender.send(0.0, 0.0)
        sender.listen(4 * QUIET_S)
        own_stops = 1
        guard.send_signal(signal.SIGTERM)
    else:
        own_stops = 0
        if parent is not None:
            parent.kill()
            parent.wait()
        sender.listen(WAIT_S, until_stops=1)
    rc: int | None = None
    if scenario != "quiet":
        rc = guard.wait(WAIT_S)
        lines += guard.stdout.read().decode().splitlines()
    else:
        lines.append(guard.stdout.readline().decode().strip())
        guard.stdout.close()
    if parent is not None and parent.poll() is None:
        parent.kill()
        parent.wait()
    stops = sender.stops_s[own_stops:]
    print(
        json.dumps(
            {
                "stops": len(stops),
                "stop_after_s": stops[0] - last_s if stops else None,
                "quiet_s": QUIET_S,
                "guard_lines": lines,
                "guard_rc": rc,  # quiet: it outlives this process; the test sees it end
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main(sys.argv[1])
