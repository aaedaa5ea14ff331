"""Motor calibration before and after, over simulated robots with their built-in mismatch.

For each of ``--robots`` robots (bots 1..N of ``--seed``, each drawn by
:func:`swarm.calibrate_stations.simulated_robot`: motor strength, left/right mismatch,
turn slip, deadband, battery charge), alone in the default room:

1. calibrate it (:func:`swarm.calibrate.calibrate`, the default plan: straight legs at
   duty 0.2 and 0.5 and 720° spins each way, twice each), measured by the simulated
   station (ground truth, the experimenter's);
2. drive ``--checks`` times a 1 m straight at 0.15 m/s and a 90° left turn through the
   motor actor, first with the nominal calibration, then with the fitted one, and
   measure each from the truth.

Prints one JSON object: per calibration (``before``: nominal, ``after``: fitted), for each
error (``distance_cm``: path length minus 1 m; ``lateral_cm``: how far left of the line
the drive ended; ``heading_deg``: its heading change; ``turn_deg``: the angle turned minus
90°) the ``rms`` over every check, the largest ``max_abs``, and ``bias_rms``, the rms over
robots of each robot's mean error (the systematic part, which calibration can remove; the
rest is the floor's random heading walk, 2.9° per metre and 3.6° per 90° turn,
:class:`swarm.sim.scene.Floor`). ``--floor clean`` removes that noise, to show what is
left of the model itself. Deterministic for the options (``wall_s`` aside).

Run: ``.venv/bin/python bench/calibration.py [--robots 10] [--checks 5] [--seed 1]
[--floor default|clean] [--jobs 2]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from statistics import fmean

from swarm.actors import vtime
from swarm.calibrate import CheckResult, calibrate, check
from swarm.calibrate_stations import simulated_station
from swarm.motion.calibration import Calibration
from swarm.sim.scene import Floor

ERRORS = {
    "distance_cm": lambda r: 100 * r.distance_error_m,
    "lateral_cm": lambda r: 100 * r.lateral_m,
    "heading_deg": lambda r: math.degrees(r.heading_error_rad),
    "turn_deg": lambda r: math.degrees(r.turn_error_rad),
}


def one_robot(seed: int, bot: int, checks: int, clean: bool) -> dict[str, object]:
    async def main() -> tuple[Calibration, list[CheckResult], list[CheckResult]]:
        station = simulated_station(seed, bot, floor=Floor(0.0, 0.0) if clean else None)
        calibration, _ = await calibrate(station)
        before = await check(station, Calibration(), checks)
        after = await check(station, calibration, checks)
        return calibration, before, after

    calibration, before, after = vtime.run(main())
    return {
        "bot": bot,
        "trim": round(calibration.trim, 4),
        "turn_track_m": round(calibration.turn_track_m, 4),
        "before": [[f(r) for f in ERRORS.values()] for r in before],
        "after": [[f(r) for f in ERRORS.values()] for r in after],
    }


def summary(robots: list[dict[str, object]], key: str) -> dict[str, dict[str, float]]:
    out = {}
    for i, name in enumerate(ERRORS):
        per_robot = [[row[i] for row in r[key]] for r in robots]  # type: ignore[attr-defined]
        every = [v for values in per_robot for v in values]
        out[name] = {
            "rms": round(math.sqrt(fmean(v * v for v in every)), 2),
            "max_abs": round(max(abs(v) for v in every), 2),
            "bias_rms": round(math.sqrt(fmean(fmean(vs) ** 2 for vs in per_robot)), 2),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--checks", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--floor", choices=("default", "clean"), default="default")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    started = time.perf_counter()
    bots = range(1, args.robots + 1)
    clean = args.floor == "clean"
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        robots = list(
            pool.map(
                one_robot,
                [args.seed] * len(bots),
                bots,
                [args.checks] * len(bots),
                [clean] * len(bots),
            )
        )
    result = {
        "robots": args.robots,
        "checks_per_robot": args.checks,
        "seed": args.seed,
        "floor": args.floor,
        "before": summary(robots, "before"),
        "after": summary(robots, "after"),
        "trims": [r["trim"] for r in robots],
        "wall_s": round(time.perf_counter() - started, 1),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
