"""Run a Python module inside a network namespace of its own, with multicast on its ``lo``.

LCM's ``udpm://`` is real UDP multicast. Tests use it only inside a namespace made here
(``unshare -n``; ``lo`` up; a route for ``224.0.0.0/4`` on ``lo``), so no datagram leaves
the test. Everything the module starts (a world, bots, guards) inherits the namespace.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

__all__ = ["LOOPBACK_LCM", "namespace_available", "needs_namespace", "run_in_namespace"]

ROOT = Path(__file__).resolve().parents[2]
LOOPBACK_LCM = "udpm://239.255.76.67:7667?ttl=0"
_SETUP = "ip link set lo up && ip route add 224.0.0.0/4 dev lo"


@cache
def namespace_available() -> bool:
    """True if this machine lets the tests make a network namespace."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "sh", "-c", _SETUP], capture_output=True, check=False)
    return probe.returncode == 0


needs_namespace = pytest.mark.skipif(
    not namespace_available(), reason="needs unshare -n (a network namespace)"
)


def run_in_namespace(
    module: str, *args: str, timeout_s: float = 120.0, real_time: bool = False
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m module args...`` in a new namespace; its output, as text.

    ``real_time``: the module runs processes against the wall clock (a live swarm), so it
    runs at a higher priority (nice -5) than the suite's other, CPU-bound workers, as a
    robot's own processes would. Making the namespace already needs root; without the
    right to raise the priority it runs at the usual one."""
    quoted = " ".join(_quote(a) for a in args)
    script = f"{_SETUP} && exec {_quote(sys.executable)} -m {module} {quoted}"
    command = ["unshare", "-n", "sh", "-c", script]
    if real_time and os.geteuid() == 0:
        command = ["nice", "-n", "-5", *command]
    return subprocess.run(
        command,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout_s,
        check=False,
    )


def _quote(text: str) -> str:
    return shlex.quote(text)
