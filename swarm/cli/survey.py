"""``python -m swarm survey``: the paper's RSSI-versus-distance experiment (Fig. 3).

Guaranteed: every option is checked, and ``--out`` is tried, before the first stop;
the data of every stop made is written, even when the fit cannot be computed (it is
then reported as unavailable) and when the run ends early (Ctrl-C, closed standard
input, a radio that fails), in which case the stops done so far are written and the
error is reported as usual.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from swarm.actors import vtime
from swarm.cli.argtypes import (
    address,
    beacon_period,
    integer_in,
    non_empty_path,
    port_url,
    positive_float,
    seed,
)
from swarm.cli.console import Column, Progress, Table, print_table, progress
from swarm.cli.outputs import check_writable
from swarm.cli.prompt import Prompter
from swarm.errors import ConfigError
from swarm.sim.simworld import Fidelity
from swarm.survey import (
    MAX_SAMPLES,
    SPLIT_M,
    STATISTICS,
    StopResult,
    SurveyPlan,
    linearity,
    output_paths,
    write_outputs,
)
from swarm.survey_stations import RX_ADDRESS, TX_ADDRESS, simulated_range_m
from swarm.transport import parse_port_url

__all__ = ["register", "stop_table"]

_NEAR_M, _FAR_M = simulated_range_m()
_DESCRIPTION = f"""\
Reproduce the seed paper's RSSI survey (§III.A, Fig. 3). One transmitter beacons;
the receiver stops at each distance, first stepping toward the transmitter and then
away, and takes N consecutive readings from that sender through the real radio actor
and RSSI sampler. Without --port it runs in the simulated world (emulated XBees on the
calibrated channel, in virtual time, deterministic for a seed), a 6 m x 4 m room where
the robots can be {_NEAR_M:g} to {_FAR_M:g} m apart. With --port it runs on
real radios and asks you to move the robot to each distance (Ctrl-C stops at once and
keeps the stops done).

Writes DIR/survey.csv (one row per stop), DIR/readings.csv (every reading) and
DIR/survey.png (the --plot-stats statistics against distance, with the {SPLIT_M:g} m split
and the line fitted to the maxima; with --stationary, the readings against time and
their histogram)."""

_SWEEP = {"from_m": 0.2, "to_m": 2.0, "step_m": 0.2}
_SWEEP_OPTIONS = {"from_m": "--from", "to_m": "--to", "step_m": "--step"}
_DEFAULT_WINDOWS = 10
_DEFAULT_SEED = 1


def statistics(text: str) -> tuple[str, ...]:
    """A comma-separated list of the statistics in :data:`swarm.survey.STATISTICS`."""
    names = tuple(name.strip() for name in text.split(","))
    unknown = [name for name in names if name not in STATISTICS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown statistic {', '.join(map(repr, unknown))}; choose from "
            + ",".join(STATISTICS)
        )
    return tuple(dict.fromkeys(names))


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "survey",
        help="RSSI against distance, as in the paper's Fig. 3 (simulated or real radios)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    distance = positive_float
    p.add_argument(
        "--from",
        dest="from_m",
        type=distance,
        help=f"nearest distance in m (0.2; simulated: at least {_NEAR_M:g})",
    )
    p.add_argument(
        "--to",
        dest="to_m",
        type=distance,
        help=f"farthest distance in m (2.0; simulated: at most {_FAR_M:g})",
    )
    p.add_argument(
        "--step", dest="step_m", type=distance, help="step in m, at most --to minus --from (0.2)"
    )
    p.add_argument(
        "--samples",
        type=integer_in(1, MAX_SAMPLES),
        default=30,
        help=f"readings per stop, 1..{MAX_SAMPLES} (30, as in the paper)",
    )
    p.add_argument(
        "--beacon-period-s",
        type=beacon_period,
        default=None,
        help="transmitter beacon period, 0.01..10 s; default: the radio's (0.05 s)",
    )
    p.add_argument(
        "--seed", type=seed, default=None, help="seed of the simulated world (1); not with --port"
    )
    p.add_argument(
        "--fidelity",
        choices=[f.value for f in Fidelity],
        default=None,
        help="how the simulated radios are modelled: bytes (emulated XBee firmware, the "
        "real radio actor) or frames (the same air without bytes) (bytes); not with --port",
    )
    p.add_argument(
        "--out",
        type=non_empty_path,
        default=Path("out/survey"),
        help="output directory (out/survey)",
    )
    p.add_argument(
        "--plot-stats",
        type=statistics,
        default=STATISTICS,
        metavar="LIST",
        help=f"statistics the sweep's plot draws, comma-separated ({','.join(STATISTICS)})",
    )
    p.add_argument(
        "--stationary",
        dest="stationary_m",
        type=distance,
        default=None,
        metavar="D",
        help="instead of a sweep, record --windows windows at the fixed distance D (calibration)",
    )
    p.add_argument(
        "--windows",
        type=integer_in(1, MAX_SAMPLES),
        default=None,
        help=f"windows for --stationary ({_DEFAULT_WINDOWS})",
    )
    p.add_argument(
        "--tx-address",
        type=address,
        default=TX_ADDRESS,
        help=f"transmitter's bot address, any base ({TX_ADDRESS})",
    )
    p.add_argument(
        "--address",
        type=address,
        default=RX_ADDRESS,
        help=f"receiver's bot address, any base ({RX_ADDRESS})",
    )
    hw = p.add_argument_group("real radios")
    hw.add_argument(
        "--port",
        type=port_url,
        default=None,
        help="receiver's port URL, e.g. serial:///dev/ttyUSB0?baud=57600",
    )
    hw.add_argument(
        "--tx-port",
        type=port_url,
        default=None,
        help="transmitter's port URL, if it is on this machine (needs --port)",
    )
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if args.stationary_m is not None:
        sweep = [option for name, option in _SWEEP_OPTIONS.items() if getattr(args, name)]
        if sweep:
            raise ConfigError(f"{', '.join(sweep)}: a sweep option, not for --stationary")
        if args.plot_stats != STATISTICS:
            raise ConfigError("--plot-stats: --stationary plots the readings, not statistics")
    elif args.windows is not None:
        raise ConfigError("--windows counts the windows of --stationary; it needs --stationary")
    if args.address == args.tx_address:
        raise ConfigError(
            f"--address and --tx-address are both {args.address}: "
            "the receiver and the transmitter need different addresses"
        )
    if args.port is None:
        if args.tx_port is not None:
            raise ConfigError("--tx-port needs --port (the receiver's port)")
        return
    if args.seed is not None:
        raise ConfigError("--seed seeds the simulated world; it does nothing with --port")
    if args.fidelity is not None:
        raise ConfigError("--fidelity is how the simulated radios are modelled; not with --port")
    if args.tx_port is not None and _device(args.tx_port) == _device(args.port):
        raise ConfigError(f"--port and --tx-port both name {_device(args.port)}")


def _device(url: str) -> Path:
    return Path(parse_port_url(url).path).resolve()


def _plan(args: argparse.Namespace) -> SurveyPlan:
    sweep = {
        name: default if getattr(args, name) is None else getattr(args, name)
        for name, default in _SWEEP.items()
    }
    windows = _DEFAULT_WINDOWS if args.windows is None else args.windows
    plan = SurveyPlan(
        samples=args.samples, stationary_m=args.stationary_m, windows=windows, **sweep
    )
    if args.port is None:
        stationary = args.stationary_m is not None
        if plan.nearest_m < _NEAR_M:
            option = "--stationary" if stationary else "--from"
            raise ConfigError(
                f"{option} {plan.nearest_m:g}: the simulated robots are discs "
                f"{_NEAR_M:g} m wide; their centres are at least {_NEAR_M:g} m apart"
            )
        if plan.farthest_m > _FAR_M:
            option = "--stationary" if stationary else "--to"
            raise ConfigError(
                f"{option} {plan.farthest_m:g}: the simulated room allows at most "
                f"{_FAR_M:g} m between the robots"
            )
    return plan


def _stop_line(done: int, total: int, result: StopResult) -> str:
    s = result.stats
    what = "no readings" if s is None else f"max {s.max} mean {s.mean:.1f} min {s.min}"
    flag = "" if result.window.complete else " (timed out)"
    stop = result.stop
    return f"[{done}/{total}] {stop.distance_m:.2f} m {stop.direction.value}: {what}{flag}"


def _reporter(bar: Progress, results: list[StopResult]) -> Callable[[int, int, StopResult], None]:
    def report(done: int, total: int, result: StopResult) -> None:
        results.append(result)
        bar.log(_stop_line(done, total, result))
        bar.update(done)

    return report


def run(args: argparse.Namespace) -> int:
    _check(args)
    plan = _plan(args)
    check_writable("--out", output_paths(args.out))
    results: list[StopResult] = []
    try:
        with progress("survey: stops", len(plan.stops()), plain_lines=0) as bar:
            _survey(args, plan, bar, _reporter(bar, results))
    except (Exception, KeyboardInterrupt):
        if results:
            print(
                f"stopped after {len(results)} of {len(plan.stops())} stops; writing those",
                file=sys.stderr,
            )
            _report(args, results)
        raise
    _report(args, results)
    return 0 if all(r.window.complete for r in results) else 1


def _survey(
    args: argparse.Namespace,
    plan: SurveyPlan,
    bar: Progress,
    report: Callable[[int, int, StopResult], None],
) -> None:
    from swarm.survey_stations import hardware_survey, simulated_survey

    if args.port is None:
        seed_ = _DEFAULT_SEED if args.seed is None else args.seed
        vtime.run(
            simulated_survey(
                plan,
                seed=seed_,
                fidelity=Fidelity(args.fidelity or Fidelity.BYTES.value),
                tx_address=args.tx_address,
                rx_address=args.address,
                beacon_period_s=args.beacon_period_s,
                progress=report,
            )
        )
        return
    prompter = Prompter()

    async def prompt(text: str) -> None:
        with bar.paused():
            await prompter.ask(text)

    asyncio.run(
        hardware_survey(
            plan,
            rx_url=args.port,
            tx_url=args.tx_port,
            tx_address=args.tx_address,
            rx_address=args.address,
            beacon_period_s=args.beacon_period_s,
            prompt=prompt,
            progress=report,
        )
    )


def _report(args: argparse.Namespace, results: list[StopResult]) -> None:
    """Write the files first: printing can fail (a closed pipe) and must not lose them."""
    paths = write_outputs(args.out, results, args.plot_stats)
    print_table(stop_table(results))
    if args.stationary_m is None:
        print(_fit_line(results, args.samples))
    for path in paths:
        print(path)


def _fit_line(results: Sequence[StopResult], samples: int) -> str:
    fit = linearity(results)
    if fit is None:
        heard = sum(1 for r in results if r.stats is not None)
        why = (
            "the transmitter was not heard at any stop"
            if heard == 0
            else f"it needs readings at three or more stops up to {SPLIT_M:g} m"
        )
        return f"fit of the max of {samples} against distance: unavailable ({why})"
    beyond = (
        "no stops"
        if math.isnan(fit.residual_std_far_db)
        else f"residual {fit.residual_std_far_db:.1f} dB"
    )
    return (
        f"max of {samples} vs distance up to {fit.split_m:g} m: slope "
        f"{fit.slope_db_per_m:.1f} dB/m, R^2 {fit.r_squared_near:.2f}, residual "
        f"{fit.residual_std_near_db:.1f} dB; beyond: {beyond}"
    )


_COLUMNS = (
    Column("distance"),
    Column("direction"),
    Column("max"),
    Column("min"),
    Column("mean"),
    Column("median"),
    Column("mode"),
    Column("std"),
    Column("n"),
    Column("", "left"),
)


def stop_table(results: Sequence[StopResult]) -> Table:
    """One row per stop: its statistics, and whether its window timed out."""
    rows: list[tuple[str, ...]] = []
    styles: list[str] = []
    for r in results:
        head = (f"{r.stop.distance_m:.2f}m", r.stop.direction.value)
        s = r.stats
        if s is None:
            rows.append((*head, "", "", "", "", "", "", "0", "no readings: not heard"))
            styles.append("red")
            continue
        flag = "" if r.window.complete else "timed out"
        rows.append(
            (
                *head,
                str(s.max),
                str(s.min),
                f"{s.mean:.1f}",
                f"{s.median:.1f}",
                str(s.mode),
                f"{s.std:.2f}",
                str(s.count),
                flag,
            )
        )
        styles.append("yellow" if flag else "")
    return Table(_COLUMNS, tuple(rows), styles=tuple(styles))
