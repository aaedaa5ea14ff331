"""``python -m swarm replay LOG… --out DIR``: draw what one or more LCM event logs hold."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm.cli.argtypes import non_empty_path
from swarm.cli.console import Column, Table, print_table, progress
from swarm.cli.outputs import check_writable
from swarm.experiments.log_read import Replay, check_logs, read_logs
from swarm.experiments.mission_log import LOG_SUFFIXES
from swarm.experiments.replay_plot import (
    plot_replay_rssi,
    plot_replay_trajectories,
    plot_timeline,
    sender_names,
)

__all__ = ["OUTPUT_FILES", "register", "run"]

OUTPUT_FILES = ("trajectories.png", "rssi.png", "timeline.png", "replay.json")

_DESCRIPTION = """\
Draw what the swarm's LCM event logs hold: where the bots went, what they heard, and what
each of them did when.

LOG is any LCM event log whose channels are <bot>/base_cmd (fearing.base_cmd),
<bot>/carrier_state (fearing.carrier_state), <bot>/xbee (fearing.xbee), <bot>/state
(swarm_msgs.state_change) and <bot>/pose (swarm_msgs.pose):
  - sim's DIR/run.lcmlog (times from 0; it has poses, the simulator's ground truth);
  - a bot's own log, from `run --bot N --log FILE` (wall-clock times, as lcm-logger
    writes them; no poses);
  - world's log (wall-clock times: the poses at 10 Hz, the motor commands, the battery).
Several logs of one run are merged on their common clock; times are shown from the
earliest event. A message that two logs both hold (a bot's log and the world's both carry
<bot>/base_cmd) is drawn once: copies are recognised by the sender's header (seq, time).
Other channels are counted, not drawn; events that do not decode and unreadable stretches
of a file are counted and skipped.

Writes DIR/trajectories.png (the poses as paths coloured by chain phase; skipped, and said,
when no log has poses), DIR/rssi.png (per bot, every reading by sender, with its chain's
state changes), DIR/timeline.png (per bot: left and right motor duty, and each machine's
states as labelled spans) and DIR/replay.json (the logs, channels and event counts, bots,
span, and the unknown, undecodable, corrupt and duplicate counts). Each file is written
whole or not at all. Progress goes to stderr, a table of counts to stdout.
"""


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "replay",
        help="draw trajectories, RSSI and a timeline of commands and states from LCM logs",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add("logs", nargs="+", type=non_empty_path, metavar="LOG", help="LCM event logs")
    add(
        "--out",
        type=non_empty_path,
        default=Path("out/replay"),
        metavar="DIR",
        help="output directory (default: out/replay)",
    )
    add(
        "--config",
        type=non_empty_path,
        metavar="SWARM_TOML",
        help="a swarm file, to name the senders of frames by its bots' addresses "
        "(default: a bot named 01 or bot1 is address 1)",
    )
    add("--json", action="store_true", help="print replay.json's content as one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    check_logs(args.logs)
    known = _known_senders(args.config)
    check_writable("--out", [out / name for name in OUTPUT_FILES])
    size = sum(p.stat().st_size for p in args.logs if p.is_file())
    with progress(f"reading {len(args.logs)} log(s)", max(size, 1), plain_lines=10) as bar:
        replay = read_logs(args.logs, lambda done, _total: bar.update(done))
    data, written = write_replay(replay, out, sender_names(replay.bots, known))
    if args.json:
        print(json.dumps(data))
        return 0
    print_table(_table(replay))
    if "trajectories.png" not in data["outputs"]:
        print("no poses in the logs: trajectories.png not drawn")
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _known_senders(config: Path | None) -> dict[int, str]:
    if config is None:
        return {}
    from swarm.swarm_file import load_swarm_file

    swarm = load_swarm_file(config)
    return {bot.address: bot.label for bot in swarm.bots}


def write_replay(
    replay: Replay, out: Path, senders: dict[int, str]
) -> tuple[dict[str, Any], list[Path]]:
    """Write the outputs into ``out``; return ``replay.json``'s content and the paths."""
    out.mkdir(parents=True, exist_ok=True)
    drawers: list[tuple[str, Callable[[Path], Path]]] = []
    if replay.poses:
        drawers.append(("trajectories.png", lambda p: plot_replay_trajectories(replay, p)))
    if replay.readings or replay.states:
        drawers.append(("rssi.png", lambda p: plot_replay_rssi(replay, p, senders)))
    drawers.append(("timeline.png", lambda p: plot_timeline(replay, p)))
    written = [_atomically(out / name, draw) for name, draw in drawers]
    data = replay.as_json()
    data["senders"] = {str(k): v for k, v in senders.items()}
    data["outputs"] = [p.name for p in written] + ["replay.json"]
    written.append(
        _atomically(out / "replay.json", lambda p: _write_text(p, json.dumps(data, indent=2)))
    )
    return data, written


def _write_text(path: Path, text: str) -> Path:
    path.write_text(text + "\n")
    return path


def _atomically(path: Path, write: Callable[[Path], Path]) -> Path:
    """``write`` to a sibling with the same suffix, then rename it over ``path``."""
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        write(partial)
        os.replace(partial, path)
    finally:
        with contextlib.suppress(OSError):
            partial.unlink()
    return path


def _table(replay: Replay) -> Table:
    columns = (Column("bot", "left"), *(Column(s) for s in LOG_SUFFIXES))
    rows = tuple(
        (bot, *(str(replay.channels.get(f"{bot}/{s}", 0)) for s in LOG_SUFFIXES))
        for bot in replay.bots
    )
    info = replay.as_json()
    notes = [
        f"{len(replay.logs)} log(s), {info['events']} events over {replay.end_s:.1f} s "
        f"({'wall clock' if replay.wall_clock else 'clock from 0'})",
        f"unknown channels: {info['unknown']} events, undecodable: {info['undecodable']}, "
        f"unreadable stretches: {info['corrupt']}, duplicates dropped: {info['duplicates']}",
        *replay.warnings,
    ]
    return Table(columns, rows, title="events kept, per bot and channel", notes=tuple(notes))
