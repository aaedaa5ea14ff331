"""``python -m swarm calibrate``: measure a bot's motors and write its calibration.

Guaranteed: the options, the calibration file (when it exists) and ``--out`` are all
checked before the robot moves; the file is written only when every leg was measured,
and only the bot's own section changes.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm.actors import vtime
from swarm.calibrate import CalibrationPlan, CheckResult, LegResult, calibrate, check
from swarm.cli.argtypes import address, integer_in, non_empty_path, seed
from swarm.cli.console import Column, Progress, Table, print_table, progress
from swarm.cli.outputs import check_writable
from swarm.motion.calibration import FIELD_UNITS, Calibration
from swarm.motion.calibration_file import load_calibrations, update_calibration

__all__ = ["check_table", "register"]

_DESCRIPTION = """\
Calibrate one bot's motors (seed paper §II.C): drive test patterns with raw duties,
measure where the robot went, and fit its model: the left/right trim, the wheel speed
against duty (measured at two duties, the curve saturates), the turn track (how fast
it spins) and the battery voltage the figures hold at. The legs: straight runs of
about 1 m at duty 0.2 and 0.5 and spins of 720 degrees left and right at duty 0.18,
--repeats times each.

Then it checks the calibration as a behaviour would use it: a 1 m straight drive at
0.15 m/s and a 90 degree turn, --checks times with the bot's previous calibration
(nominal if the file has none) and with the new one, and prints the errors.

It writes (or updates) the bot's section [bot.N] of the calibration file --out; other
bots' sections are kept.

Today it runs in the simulated world: bot N of --seed S is a robot drawn with its own
motor mismatch, alone in a 6 m x 4 m room, measured by the experimenter's ground truth
(which bot code never sees). On a real robot the same procedure asks the operator for
the distances and angles they measured; it needs the LCM motor port, which comes with
one process per robot."""

_DEFAULT_OUT = Path("calibration.toml")


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "calibrate",
        help="measure a bot's motor trim, speed and turn rate; write its calibration",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--bot", type=address, required=True, help="the bot's address, any base")
    p.add_argument(
        "--out",
        type=non_empty_path,
        default=_DEFAULT_OUT,
        metavar="FILE",
        help=f"calibration file to write or update ({_DEFAULT_OUT})",
    )
    p.add_argument("--seed", type=seed, default=1, help="seed of the simulated world (1)")
    p.add_argument(
        "--repeats",
        type=integer_in(1, 10),
        default=2,
        help="legs per duty and spins per direction, 1..10 (2)",
    )
    p.add_argument(
        "--checks",
        type=integer_in(0, 20),
        default=3,
        help="check drives and turns before and after, 0..20 (3)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    previous = load_calibrations(out).get(args.bot) if out.exists() else None
    check_writable("--out", [out])
    plan = CalibrationPlan(repeats=args.repeats)
    total = len(plan.legs()) + 4 * args.checks
    with progress(f"calibrate: bot {args.bot}", total, plain_lines=0) as bar:
        calibration, _legs, before, after = vtime.run(
            _simulated(args, plan, previous or Calibration(), bar)
        )
    update_calibration(out, args.bot, calibration)
    print_table(calibration_table(args.bot, calibration))
    if args.checks:
        label = "before (previous)" if previous is not None else "before (nominal)"
        print_table(check_table([(label, before), ("after", after)]))
    print(f"bot {args.bot}: calibration written to {out} [bot.{args.bot}]")
    return 0


async def _simulated(
    args: argparse.Namespace, plan: CalibrationPlan, base: Calibration, bar: Progress
) -> tuple[Calibration, list[LegResult], list[CheckResult], list[CheckResult]]:
    from swarm.calibrate_stations import simulated_station

    station = simulated_station(args.seed, args.bot)
    done = 0

    def leg_done(count: int, total: int, line: str) -> None:
        nonlocal done
        done = count
        bar.log(f"[{count}/{total}] {line}")
        bar.update(done)

    calibration, legs = await calibrate(station, plan, base=base, progress=leg_done)
    before = await check(station, base, args.checks) if args.checks else []
    bar.update(done + 2 * args.checks, "checked before")
    after = await check(station, calibration, args.checks) if args.checks else []
    bar.update(done + 4 * args.checks, "checked after")
    return calibration, legs, before, after


def calibration_table(bot: int, calibration: Calibration) -> Table:
    rows = tuple(
        (name, f"{getattr(calibration, name):.4g}", meaning)
        for name, meaning in FIELD_UNITS.items()
    )
    columns = (Column("field", "left"), Column("value"), Column("meaning", "left"))
    return Table(columns, rows, title=f"bot {bot}: calibration")


def _rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def check_table(runs: Sequence[tuple[str, Sequence[CheckResult]]]) -> Table:
    """One row per calibration: the rms errors of its 1 m drives and 90° turns."""
    rows = []
    for label, results in runs:
        rows.append(
            (
                label,
                str(len(results)),
                f"{100 * _rms([r.distance_error_m for r in results]):.1f} cm",
                f"{100 * _rms([r.lateral_m for r in results]):.1f} cm",
                f"{math.degrees(_rms([r.heading_error_rad for r in results])):.1f}°",
                f"{math.degrees(_rms([r.turn_error_rad for r in results])):.1f}°",
            )
        )
    columns = (
        Column("calibration", "left"),
        Column("runs"),
        Column("1 m: distance"),
        Column("lateral"),
        Column("heading"),
        Column("90°: angle"),
    )
    return Table(columns, tuple(rows), title="check: rms errors (true, from the simulated world)")
