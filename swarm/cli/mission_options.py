"""The options that say which mission in which world: one definition for ``sim``, ``world``
and ``up`` (``--scene --bots --mission --algorithm --seed --link-dbm --margin-db --hop-m``).

Guaranteed: the three commands accept the same values with the same defaults (those of
:class:`~swarm.experiments.mission.MissionConfig`, but ``--bots``) and refuse the same
values with the same messages.
"""

from __future__ import annotations

import argparse

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.cli.argtypes import integer_in, real_in, seed
from swarm.experiments.mission import MissionConfig
from swarm.sim.scene import scene_names
from swarm.swarm_file import MissionSettings

__all__ = ["add_mission_options", "mission_settings", "world_arguments"]


def add_mission_options(parser: argparse.ArgumentParser, *, bots: int) -> None:
    """Add the options to ``parser``; ``bots`` is the default of ``--bots``."""
    add = parser.add_argument
    default = MissionConfig()
    add(
        "--scene",
        default=default.scene,
        metavar="NAME|FILE",
        help=f"a shipped scene ({', '.join(scene_names())}) or a scene file "
        "(docs/scenes.md; default: %(default)s)",
    )
    add(
        "--bots",
        type=integer_in(2, 32),
        default=bots,
        help="bots in the swarm, 2..32 (leapfrog: 3 or more; default: %(default)s)",
    )
    add(
        "--mission",
        choices=[m.value for m in Mission],
        default=default.mission.value,
        help="what the swarm does (default: %(default)s)",
    )
    add(
        "--algorithm",
        choices=[a.value for a in Algorithm],
        default=default.algorithm.value,
        help="whose gradient ascent and descent (default: %(default)s)",
    )
    add("--seed", type=seed, default=default.seed, help="the world's seed (default: 1)")
    add(
        "--link-dbm",
        type=real_in(-100.0, -30.0, unit=" dBm"),
        default=default.link_dbm,
        help="the minimal-connection level: where ours stops descending, and what the "
        "metrics count as an up link (default: %(default)s)",
    )
    add(
        "--margin-db",
        type=real_in(0.0, 20.0, unit=" dB"),
        default=default.margin_db,
        help="ours: where the descent stops, this far above --link-dbm (a check at rest "
        "confirms each stop at 2 dB above it, or less if the margin is less; "
        "default: %(default)s)",
    )
    add(
        "--hop-m",
        type=real_in(0.3, 20.0, unit=" m"),
        default=default.hop_m,
        help="leapfrog: the spacing of the starting chain (default: %(default)s)",
    )


def mission_settings(args: argparse.Namespace) -> MissionSettings:
    """What every bot of the swarm is told, from the parsed options."""
    return MissionSettings(
        Mission(args.mission), Algorithm(args.algorithm), args.link_dbm, args.margin_db
    )


def world_arguments(args: argparse.Namespace) -> list[str]:
    """The parsed options but ``--scene`` and ``--bots`` (which the launcher passes itself),
    again as ``world``'s command line (for ``up``)."""
    return [
        "--mission", args.mission,
        "--algorithm", args.algorithm, "--seed", str(args.seed),
        "--link-dbm", repr(args.link_dbm), "--margin-db", repr(args.margin_db),
        "--hop-m", repr(args.hop_m),
    ]  # fmt: skip
