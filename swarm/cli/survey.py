"""``python -m swarm survey``: the paper's RSSI-versus-distance experiment (Fig. 3)."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from swarm.actors import vtime
from swarm.survey import StopResult, SurveyPlan, format_table, linearity, write_outputs

__all__ = ["register"]

_DESCRIPTION = """\
Reproduce the seed paper's RSSI survey (§III.A, Fig. 3). One transmitter beacons;
the receiver stops at each distance, first stepping toward the transmitter and then
away, and takes N consecutive readings from that sender through the real radio actor
and RSSI sampler. Without --port it runs in the simulated world (emulated XBees on the
calibrated channel, in virtual time, deterministic for a seed). With --port it runs on
real radios and asks you to move the robot to each distance.

Writes DIR/survey.csv (one row per stop), DIR/readings.csv (every reading) and
DIR/survey.png (max, mean and min against distance)."""


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "survey",
        help="RSSI against distance, as in the paper's Fig. 3 (simulated or real radios)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--from", dest="from_m", type=float, default=0.2, help="nearest distance in m (0.2)"
    )
    p.add_argument(
        "--to", dest="to_m", type=float, default=2.0, help="farthest distance in m (2.0)"
    )
    p.add_argument("--step", dest="step_m", type=float, default=0.2, help="step in m (0.2)")
    p.add_argument(
        "--samples", type=int, default=30, help="readings per stop (30, as in the paper)"
    )
    p.add_argument(
        "--beacon-period-s",
        type=float,
        default=None,
        help="transmitter beacon period; default: the radio's (0.05 s); 0.3 is the original's",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated world (1)")
    p.add_argument(
        "--out", type=Path, default=Path("out/survey"), help="output directory (out/survey)"
    )
    p.add_argument(
        "--stationary",
        dest="stationary_m",
        type=float,
        default=None,
        metavar="D",
        help="instead of a sweep, record --windows windows at the fixed distance D (calibration)",
    )
    p.add_argument("--windows", type=int, default=10, help="windows for --stationary (10)")
    hw = p.add_argument_group("real radios")
    hw.add_argument(
        "--port", default=None, help="receiver's port URL, e.g. serial:///dev/ttyUSB0?baud=57600"
    )
    hw.add_argument(
        "--tx-port", default=None, help="transmitter's port URL if it is on this machine"
    )
    hw.add_argument("--tx-address", type=int, default=1, help="transmitter's bot address (1)")
    hw.add_argument("--address", type=int, default=2, help="receiver's bot address (2)")
    p.set_defaults(func=run)


def _progress(done: int, total: int, result: StopResult) -> None:
    s = result.stats
    what = "no readings" if s is None else f"max {s.max} mean {s.mean:.1f} min {s.min}"
    flag = "" if result.window.complete else " (timed out)"
    stop = result.stop
    print(
        f"[{done}/{total}] {stop.distance_m:.2f} m {stop.direction.value}: {what}{flag}",
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    from swarm.survey_stations import hardware_survey, simulated_survey

    plan = SurveyPlan(
        args.from_m, args.to_m, args.step_m, args.samples, args.stationary_m, args.windows
    )
    if args.port is None:
        results = vtime.run(
            simulated_survey(
                plan, seed=args.seed, beacon_period_s=args.beacon_period_s, progress=_progress
            )
        )
    else:

        async def prompt(text: str) -> None:
            await asyncio.to_thread(input, text + " ")

        results = asyncio.run(
            hardware_survey(
                plan,
                rx_url=args.port,
                tx_url=args.tx_port,
                tx_address=args.tx_address,
                rx_address=args.address,
                beacon_period_s=args.beacon_period_s,
                prompt=prompt,
                progress=_progress,
            )
        )
    print(format_table(results))
    if args.stationary_m is None:
        fit = linearity(results)
        print(
            f"max of {args.samples} vs distance up to {fit.split_m} m: slope "
            f"{fit.slope_db_per_m:.1f} dB/m, R^2 {fit.r_squared_near:.2f}, residual "
            f"{fit.residual_std_near_db:.1f} dB; beyond: residual {fit.residual_std_far_db:.1f} dB"
        )
    for path in write_outputs(args.out, results):
        print(path)
    return 0 if all(r.window.complete for r in results) else 1
