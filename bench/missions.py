"""Whole missions over seeds: what `python -m swarm sim` achieves, as medians.

For each seed in ``--seeds`` (``--seed``, ``--seed + 1``, ...), one mission exactly as
``python -m swarm sim`` runs it (:func:`swarm.experiments.mission.run_mission` with the same
options), on a process pool of ``--jobs``. Prints one JSON line per seed (its summary's
scalar fields) as it finishes, then one JSON line with the medians and the count of missions
completed. Deterministic for the options (``wall_s`` aside).

Run: ``.venv/bin/python bench/missions.py --scene corridor --bots 4 --mission explore
--algorithm ours --seed 1 --seeds 10 --jobs 2 [--link-dbm -80] [--until 7200] [--hop-m 1]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.missions import Mission
from swarm.experiments.mission import MissionConfig, run_mission
from swarm.experiments.mission_summary import summary
from swarm.experiments.trials import run_trials
from swarm.sim.simworld import Fidelity

SCALARS = (
    "completed",
    "sim_time_s",
    "wall_s",
    "reach_m",
    "ideal_reach_m",
    "coverage_ratio",
    "connected_fraction",
    "swarm_connected_fraction",
    "spread_area_m2",
    "collisions",
    "commands_submitted",
    "commands_failed",
)


def one(config: MissionConfig) -> dict[str, Any]:
    data = summary(run_mission(config))
    row = {key: data[key] for key in SCALARS}
    row["seed"] = config.seed
    row["violations"] = len(data["violations"])
    row["ascents"] = len(data["ascents"])
    row["ascents_ok"] = sum(1 for a in data["ascents"] if a["success"])
    row["final_positions"] = data["final_positions"]
    return row


def failed(config: MissionConfig, error: str) -> dict[str, Any]:
    return {"seed": config.seed, "error": error}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--scene", default="corridor")
    add("--bots", type=int, default=4)
    add("--mission", choices=[m.value for m in Mission], default="explore")
    add("--algorithm", choices=[a.value for a in Algorithm], default="ours")
    add("--seed", type=int, default=1)
    add("--seeds", type=int, default=10)
    add("--jobs", type=int, default=2)
    add("--link-dbm", type=float, default=-80.0)
    add("--until", type=float, default=7200.0)
    add("--hop-m", type=float, default=1.0)
    add("--fidelity", choices=[f.value for f in Fidelity], default="frames")
    args = parser.parse_args()
    configs = [
        MissionConfig(
            scene=args.scene,
            bots=args.bots,
            mission=Mission(args.mission),
            algorithm=Algorithm(args.algorithm),
            seed=args.seed + k,
            link_dbm=args.link_dbm,
            until_s=args.until,
            hop_m=args.hop_m,
            fidelity=Fidelity(args.fidelity),
        )
        for k in range(args.seeds)
    ]

    def shown(done: int, row: dict[str, Any]) -> None:
        print(json.dumps(row), flush=True)
        print(f"{done}/{len(configs)} done", file=sys.stderr, flush=True)

    rows = run_trials(one, configs, jobs=args.jobs, on_error=failed, progress=shown)
    ok = [r for r in rows if "error" not in r]
    medians = {key: statistics.median(float(r[key]) for r in ok) for key in SCALARS if ok}
    print(
        json.dumps(
            {
                "scene": args.scene,
                "bots": args.bots,
                "mission": args.mission,
                "algorithm": args.algorithm,
                "seeds": [c.seed for c in configs],
                "completed": sum(1 for r in ok if r["completed"]),
                "errors": len(rows) - len(ok),
                "median": medians,
            }
        )
    )


if __name__ == "__main__":
    main()
