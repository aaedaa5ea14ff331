"""``python -m swarm sim``: a whole mission of the swarm in the simulated world."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.cli.argtypes import non_empty_path, positive_float
from swarm.cli.console import Column, Table, print_table, progress
from swarm.cli.mission_options import add_mission_options
from swarm.cli.outputs import check_writable
from swarm.errors import ConfigError, UsageError
from swarm.experiments.mission import MissionConfig, MissionRun, run_mission
from swarm.experiments.mission_summary import OUTPUT_FILES, write_outputs
from swarm.sim.simworld import Fidelity

__all__ = ["register", "run"]

_DESCRIPTION = """\
Run one mission of the whole swarm in the calibrated simulated world, on virtual time:
every bot runs its full stack (radio, protocol, RSSI sampler, beacon controller, motor
actor on its simulated robot, and the chain behaviour), and they coordinate only through
the protocol's commands.

Missions:
  explore   bot 01 is the anchor at the base; the others enter one at a time, ascend
            to each sentry of the chain in turn, then descend until their link to the
            last sentry reaches the minimal-connection level (--link-dbm), and become
            the chain's new end (seed paper, section I).
  leapfrog  the bots start as a chain, --hop-m apart from the base; the one at the back
            ascends along the chain to the front, then the next, until all gathered at
            the front; then they descend one by one to spread (section IV.C).

Algorithms: paper (the seed paper's gradient ascent and descent, with its -38 dBm arrival
and -50 dBm spread thresholds) or ours (this project's, stopping at --link-dbm).

Writes DIR/summary.json (what was achieved, judged from the world's ground truth: reach,
coverage, connectivity over time, spread area, commands, collisions, each ascent),
DIR/trajectories.png (paths coloured by phase, the final chain and its links),
DIR/rssi.png (each bot's readings over time with its state changes) and DIR/run.lcmlog
(an LCM event log: <bot>/base_cmd, <bot>/carrier_state, <bot>/xbee, <bot>/state,
<bot>/pose; read it with lcm-logplayer or lcm.EventLog). The same options give the same
summary.json, wall_s aside. Progress goes to stderr.
"""


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "sim",
        help="run a whole mission of the swarm in the simulated world",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    default = MissionConfig()
    add_mission_options(parser, bots=default.bots)
    add(
        "--out",
        type=non_empty_path,
        default=Path("out/sim"),
        metavar="DIR",
        help="output directory (default: out/sim)",
    )
    add(
        "--until",
        type=positive_float,
        default=default.until_s,
        metavar="SIM_S",
        help="stop after this much sim time if the mission has not completed "
        "(default: %(default)s)",
    )
    add(
        "--fidelity",
        choices=[f.value for f in Fidelity],
        default=default.fidelity.value,
        help="how the radios are simulated: frames (faster) or bytes (emulated XBee "
        "firmware under the real radio actor) (default: %(default)s)",
    )
    add("--json", action="store_true", help="print the summary as one JSON object")
    parser.set_defaults(func=run)


def _config(args: argparse.Namespace) -> MissionConfig:
    try:
        return MissionConfig(
            scene=args.scene,
            bots=args.bots,
            mission=Mission(args.mission),
            algorithm=Algorithm(args.algorithm),
            seed=args.seed,
            link_dbm=args.link_dbm,
            until_s=args.until,
            fidelity=Fidelity(args.fidelity),
            hop_m=args.hop_m,
            margin_db=args.margin_db,
        )
    except UsageError as exc:
        raise ConfigError(str(exc)) from exc


def run(args: argparse.Namespace) -> int:
    config = _config(args)
    out: Path = args.out
    check_writable("--out", [out / name for name in OUTPUT_FILES])
    total = int(config.until_s)
    title = f"sim {config.mission.value} ({config.algorithm.value}, {config.bots} bots)"
    with progress(title, total, plain_lines=20) as bar:

        def show(sim_s: float, phase: str, states: dict[str, str]) -> None:
            shown = " ".join(f"{bot}:{state.lower()}" for bot, state in states.items())
            bar.update(min(total, int(sim_s)), f"t={sim_s:.0f} s, {phase} | {shown}")

        mission = run_mission(config, show)
        bar.update(total, "done" if mission.completed else "stopped at --until")
    data, paths = write_outputs(mission, out)
    if args.json:
        print(json.dumps(data))
    else:
        print_table(_table(mission, data))
        print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


_ROWS: tuple[tuple[str, str], ...] = (
    ("completed", "completed"),
    ("sim_time_s", "sim time (s)"),
    ("reach_m", "reach from the base (m)"),
    ("ideal_reach_m", "ideal reach (m)"),
    ("coverage_ratio", "coverage ratio"),
    ("connected_fraction", "time all joined to the anchor"),
    ("swarm_connected_fraction", "time the swarm was one group"),
    ("spread_area_m2", "area within the link level (m²)"),
    ("collisions", "collisions"),
    ("commands_submitted", "commands submitted"),
    ("commands_failed", "commands failed"),
    ("wall_s", "wall-clock time (s)"),
)


def _table(mission: MissionRun, data: dict[str, object]) -> Table:
    rows = [(label, _shown(data[key])) for key, label in _ROWS]
    rows.append(("protocol violations", str(len(mission.violations))))
    ok = sum(1 for a in mission.ascents if a.success)
    rows.append(("ascents within 0.3 m", f"{ok} of {len(mission.ascents)}"))
    c = mission.config
    title = f"{c.mission.value}, {c.algorithm.value}: {c.bots} bots in {c.scene}, seed {c.seed}"
    return Table((Column("measure", "left"), Column("value")), tuple(rows), title=title)


def _shown(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
    return str(value)
