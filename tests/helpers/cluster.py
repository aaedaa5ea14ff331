"""Trials for the executor tests: top-level, so that Dask's workers can import them."""

from __future__ import annotations

import os
import time


def exit_on_crash(setup: str) -> str:
    """``setup`` done, or the worker process ended outright when it is ``"crash"``."""
    if setup == "crash":
        os._exit(3)
    if setup == "raise":
        raise RuntimeError("boom")
    return f"done {setup}"


def failed(setup: str, error: str) -> str:
    return f"failed {setup}: {error}"


def sleep_s(setup: float) -> str:
    """Waits ``setup`` seconds of wall time (a task still running when a test ends it)."""
    time.sleep(setup)
    return f"slept {setup}"


def crash_once(marker: str) -> str:
    """Ends its worker process the first time (leaving the file ``marker``), done after."""
    if not os.path.exists(marker):
        with open(marker, "w"):
            pass
        os._exit(4)
    return f"done after a crash: {os.path.basename(marker)}"
