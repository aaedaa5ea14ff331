"""Live swarm figures: the stop time after SIGKILL, the reconnect time after an unplug, and
the end-to-end time of a whole mission, across processes in real time, with the original
system's behaviour (no guard) side by side.

Each trial is a scenario of ``tests/helpers/live_faults.py`` in a network namespace of its
own (``unshare -n``; multicast on its ``lo`` only):

- ``guard``: bot 02 is SIGKILLed 0.2 s into a drive; the stop its guard publishes, as the
  world heard it, minus the kill time. ``unguarded`` is the same without the guard, as the
  original system ran (its ``zumy_lcm_node`` has no watchdog): no stop, and how far the
  robot went in the 2 s after the kill;
- ``kill``: the world unplugs 02's radio for 2 s; how long 02's link was down (from the
  radio's own "link up again after" line), and that minus the 2 s unplugged;
- ``chain``: ``explore`` of 3 bots in the corridor at -50 dBm; from the anchor's start to
  the last walker's ``mission_complete``.

Prints one JSON line per trial and a last line with the medians. Needs ``unshare -n``
(root, or user namespaces).

    .venv/bin/python bench/live.py --repeats 3 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.helpers.netns import namespace_available, run_in_namespace  # noqa: E402

UNPLUGGED_S = 2.0


def _trial(scenario: str, out: Path) -> dict[str, Any]:
    started = time.perf_counter()
    done = run_in_namespace("tests.helpers.live_faults", scenario, str(out), timeout_s=420)
    row: dict[str, Any] = {"scenario": scenario, "wall_s": round(time.perf_counter() - started, 1)}
    if done.returncode != 0:
        row["error"] = done.stderr.strip().splitlines()[-1:]
        return row
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if scenario in ("guard", "unguarded"):
        row.update(_stop(result))
    elif scenario == "kill":
        down = result["reconnects_s"]
        row["link_down_s"] = down[0] if down else None
        row["reconnect_after_replug_s"] = round(down[0] - UNPLUGGED_S, 3) if down else None
    elif scenario == "chain":
        row["mission_s"] = round(result["mission_s"], 1)
    return row


def _stop(result: dict[str, Any]) -> dict[str, Any]:
    killed = result["killed_at"]
    stop = result["guard_stop"]
    stop_at = stop[0] if stop else math.inf
    before = [c for c in result["commands_02"] if c[0] < stop_at]
    return {
        "guarded": result["guarded"],
        "driving_when_killed": abs(before[-1][1]) + abs(before[-1][2]) > 0,
        "stop_after_kill_s": round(stop_at - killed, 3) if stop else None,
        "stop_after_last_command_s": round(stop_at - before[-1][0], 3) if stop else None,
        "moved_after_kill_m": round(result["moved_after_kill_m"], 3),
    }


def _median(rows: list[dict[str, Any]], scenario: str, key: str) -> float | None:
    values = [r[key] for r in rows if r["scenario"] == scenario and r.get(key) is not None]
    return round(statistics.median(values), 3) if values else None


SCENARIOS = ("guard", "unguarded", "kill", "chain")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="trials per scenario (default 3)")
    parser.add_argument("--jobs", type=int, default=2, help="scenarios at once (default 2)")
    parser.add_argument(
        "--scenarios",
        nargs="+",
        choices=SCENARIOS,
        default=list(SCENARIOS),
        help="guard: SIGKILL while driving under run's guard; unguarded: the same without it, "
        "as the original system ran; kill: kill mid-cycle and unplug (reconnect time); "
        "chain: the whole explore mission, end to end (default: all four)",
    )
    args = parser.parse_args()
    if not namespace_available():
        print("bench/live.py: needs unshare -n (a network namespace)", file=sys.stderr)
        return 2
    trials = [(s, k) for k in range(args.repeats) for s in args.scenarios]
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(_trial, s, Path(tmp) / f"{s}-{k}") for s, k in trials]
        for future in futures:
            row = future.result()
            rows.append(row)
            print(json.dumps(row), flush=True)
    summary = {
        "ours_stop_after_kill_s": _median(rows, "guard", "stop_after_kill_s"),
        "ours_stop_after_last_command_s": _median(rows, "guard", "stop_after_last_command_s"),
        "ours_moved_after_kill_m": _median(rows, "guard", "moved_after_kill_m"),
        "reference_stop_after_kill_s": _median(rows, "unguarded", "stop_after_kill_s"),
        "reference_moved_after_kill_m": _median(rows, "unguarded", "moved_after_kill_m"),
        "link_down_s": _median(rows, "kill", "link_down_s"),
        "reconnect_after_replug_s": _median(rows, "kill", "reconnect_after_replug_s"),
        "mission_s": _median(rows, "chain", "mission_s"),
        "trials": len(rows),
        "errors": sum(1 for r in rows if "error" in r),
    }
    print(json.dumps({"summary": summary}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
