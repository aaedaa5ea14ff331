"""Benchmark: how long after a robot's last command the motor guard's stop is heard.

Over real LCM (``memq://``, one instance, on the ordinary asyncio loop): per trial, a sender
publishes five drives on ``01/base_cmd`` 20 ms apart and goes quiet; a
:class:`swarm.motor_guard.MotorGuard` with ``quiet_s`` publishes its stop; the time from the
last drive to the stop being heard on the same channel is one sample. Prints one JSON object:
quiet_s, trials, and the median, p90 and max of the stop time and of its excess over quiet_s.
It measures the guard's own latency (loop wake-up, LCM), not a network's.

Run: ``.venv/bin/python bench/motor_guard.py [--trials 20] [--quiet-s 0.5]``
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
from typing import Any

import lcm

from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, header
from swarm.motor_guard import MotorGuard


async def _trial(quiet_s: float) -> float:
    lc = lcm.LCM("memq://")
    loop = asyncio.get_running_loop()
    stop_heard: asyncio.Future[float] = loop.create_future()

    def on(channel: str, data: bytes) -> None:
        msg = base_cmd.decode(data)
        if msg.left_cmd == msg.right_cmd == 0.0 and not stop_heard.done():
            stop_heard.set_result(loop.time())

    lc.subscribe("01/base_cmd", on)
    guard = MotorGuard(lc, "01", quiet_s=quiet_s)
    task = asyncio.ensure_future(guard.run())
    await asyncio.sleep(0)
    last_s = 0.0
    for seq in range(5):
        msg: Any = new_message(base_cmd)
        msg.header = new_message(header)
        msg.header.seq = seq
        msg.left_cmd = msg.right_cmd = 0.5
        lc.publish("01/base_cmd", msg.encode())
        last_s = loop.time()
        await asyncio.sleep(0.02)
    heard_s = await asyncio.wait_for(stop_heard, 10 * quiet_s + 5)
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
    return heard_s - last_s


def _summary(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return {
        "median_s": round(statistics.median(ordered), 4),
        "p90_s": round(p90, 4),
        "max_s": round(ordered[-1], 4),
    }


async def main(trials: int, quiet_s: float) -> None:
    samples = [await _trial(quiet_s) for _ in range(trials)]
    print(
        json.dumps(
            {
                "transport": "memq://",
                "quiet_s": quiet_s,
                "trials": trials,
                "stop_after_last_command": _summary(samples),
                "excess_over_quiet": _summary([s - quiet_s for s in samples]),
            }
        )
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--quiet-s", type=float, default=0.5)
    options = parser.parse_args()
    asyncio.run(main(options.trials, options.quiet_s))
