"""How long ``replay`` takes over a large log: a synthetic mission of ``--hours`` on ``--bots``.

Writes one sim-style LCM log (times from 0, the channel table of
:mod:`swarm.experiments.mission_log`) at the rates a real run logs: per bot, ``--rssi-hz``
frames heard (``<bot>/xbee``, from every other bot in turn), motor commands at 10 Hz (the
motor actor's lease renewals; half of the time a stop), the world's poses at 10 Hz, the
battery at 2 Hz and a chain state change every 5 s. Then it times
:func:`swarm.experiments.log_read.read_logs` and
:func:`swarm.cli.replay.write_replay` (the three pictures and ``replay.json``), and prints
one JSON object: the events and bytes, ``write_s`` (making the log, not part of replay),
``read_s``, ``draw_s``, ``events_per_s`` (read), and ``peak_rss_mb`` (the whole process).
Deterministic for the options, times aside.

Run: ``.venv/bin/python bench/replay.py [--bots 4] [--hours 2] [--rssi-hz 20]``.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import tempfile
import time
from pathlib import Path

import lcm

from swarm.cli.replay import write_replay
from swarm.experiments.log_read import read_logs
from swarm.experiments.replay_plot import sender_names
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import base_cmd, carrier_state, xbee
from swarm.lcmtypes.swarm_msgs import pose, state_change

STATES = ("WAITING", "ASCENDING", "DESCENDING", "RELEASING", "STANDING")


def _messages(bot: int, bots: int, k: int, rssi_hz: int) -> list[tuple[str, object]]:
    """Bot ``bot``'s messages in tick ``k`` of ``rssi_hz`` ticks per second."""
    name = f"{bot:02d}"
    out: list[tuple[str, object]] = []
    frame = new_message(xbee)
    frame.addr = (bot + k % (bots - 1)) % bots + 1
    frame.rssi = -45 - (k * 7 + bot) % 40
    out.append((f"{name}/xbee", frame))
    per_tenth = max(1, rssi_hz // 10)
    if k % per_tenth == 0:
        cmd = new_message(base_cmd)
        moving = (k // (rssi_hz * 30)) % 2 == 0
        cmd.left_cmd, cmd.right_cmd = (0.4, 0.38) if moving else (0.0, 0.0)
        where = new_message(pose)
        where.bot, where.x_m, where.y_m = name, 0.01 * k / rssi_hz, math.sin(k / 500)
        out += [(f"{name}/base_cmd", cmd), (f"{name}/pose", where)]
    if k % (rssi_hz // 2 or 1) == 0:
        out.append((f"{name}/carrier_state", new_message(carrier_state)))
    if k % (rssi_hz * 5) == 0:
        change = new_message(state_change)
        step = k // (rssi_hz * 5)
        change.bot, change.machine, change.trigger = name, "chain", "go"
        change.source, change.dest = STATES[step % 5], STATES[(step + 1) % 5]
        out.append((f"{name}/state", change))
    return out


def write_log(path: Path, bots: int, hours: float, rssi_hz: int) -> int:
    log = lcm.EventLog(str(path), "w", overwrite=True)
    seqs: dict[str, int] = {}
    events = 0
    try:
        for k in range(int(hours * 3600 * rssi_hz)):
            time_s = k / rssi_hz
            for bot in range(1, bots + 1):
                for channel, message in _messages(bot, bots, k, rssi_hz):
                    message.header.seq = seqs.get(channel, 0)  # type: ignore[attr-defined]
                    message.header.time = time_s  # type: ignore[attr-defined]
                    seqs[channel] = message.header.seq + 1  # type: ignore[attr-defined]
                    log.write_event(round(time_s * 1e6), channel, message.encode())  # type: ignore[attr-defined]
                    events += 1
    finally:
        log.close()
    return events


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bots", type=int, default=4)
    parser.add_argument("--hours", type=float, default=2.0)
    parser.add_argument("--rssi-hz", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.lcmlog"
        start = time.perf_counter()
        events = write_log(path, args.bots, args.hours, args.rssi_hz)
        write_s = time.perf_counter() - start
        start = time.perf_counter()
        replay = read_logs([path])
        read_s = time.perf_counter() - start
        start = time.perf_counter()
        write_replay(replay, Path(tmp) / "out", sender_names(replay.bots))
        draw_s = time.perf_counter() - start
        size = path.stat().st_size
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    result = {
        "bots": args.bots,
        "hours": args.hours,
        "rssi_hz": args.rssi_hz,
        "events": events,
        "log_mb": round(size / 1e6, 1),
        "write_s": round(write_s, 2),
        "read_s": round(read_s, 2),
        "draw_s": round(draw_s, 2),
        "events_per_s": round(events / read_s),
        "peak_rss_mb": round(peak_kb / 1024),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
