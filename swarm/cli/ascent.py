"""``python -m swarm ascent``: how well, and how fast, one bot finds another by RSSI."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from swarm.behaviour.algorithms import Algorithm
from swarm.cli.argtypes import MAX_SEED, integer_in, non_empty_path, positive_float, real_in, seed
from swarm.cli.console import Column, Table, print_table, progress
from swarm.cli.outputs import check_writable
from swarm.errors import ConfigError, UsageError
from swarm.experiments.ascent import AscentConfig, AscentSetup, failed_run, run_trial
from swarm.experiments.ascent_plot import plot_ascent
from swarm.experiments.ascent_results import TrialResult, summarize, write_results
from swarm.experiments.trials import default_jobs, run_trials
from swarm.sim.simworld import Fidelity

__all__ = ["register", "run"]

_DESCRIPTION = """\
Run N seeded trials of one bot (the walker) finding another (the target, which
beacons when asked) by RSSI alone, in the calibrated simulated world, on virtual time.
Each trial is a fresh world of seed S+k: an empty arena, the target at a random place,
the walker D metres away at a random bearing with a random heading, its motors
calibrated first. Both run their whole bot stack (emulated XBee radio, protocol,
sampler, motor actor; the walker's behaviour asks the target to beacon, navigates with
the chosen algorithm, and reports arrival). A trial ends at the walker's finish or at
the timeout; it is judged by the true distance, never by the walker's RSSI test:
success means it reported arrival and ended within 0.3 m of the target; a false
arrival, that it reported arrival farther away.

Writes DIR/results.csv (one row per trial) and DIR/ascent.png (the distribution of
the times and a few paths over the RSSI field), prints the summary (--json: one JSON
object: algorithm, trials, distance_m, median_s, p90_s, median_reported_s,
reported_rate, success_rate, false_arrival_rate, timeout_rate, wall_s, ...). median_s
and p90_s time true success, a trial that did not succeed counting as the timeout;
median_reported_s times the walker's own report (what the seed paper measured).
The same options give the same results, whatever --jobs. Progress goes to stderr.
"""

MAX_TRIALS = 10_000
TRACED_TRIALS = 3

_SUMMARY_ROWS: tuple[tuple[str, str], ...] = (
    ("success_rate", "true success (reported, within 0.3 m)"),
    ("false_arrival_rate", "false arrivals (reported, farther)"),
    ("timeout_rate", "no report before the timeout"),
    ("median_s", "median time to true success (s)"),
    ("p90_s", "90th percentile time to true success (s)"),
    ("median_reported_s", "median time to the walker's report (s)"),
    ("median_final_distance_m", "median final distance (m)"),
    ("errors", "trials that failed to run"),
    ("wall_s", "wall-clock time (s)"),
)


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "ascent",
        help="measure one bot finding another by RSSI, over seeded simulated trials",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    default = AscentConfig()
    add(
        "--algorithm",
        choices=[a.value for a in Algorithm],
        default=Algorithm.OURS.value,
        help="paper: the seed paper's gradient ascent, as its authors' code ran it; "
        "ours: this project's (default: %(default)s)",
    )
    add("--trials", type=integer_in(1, MAX_TRIALS), default=50, help="trials (default: 50)")
    add(
        "--distance",
        type=real_in(0.2, default.arena_m - 4.0, unit=" m"),
        default=default.distance_m,
        metavar="D",
        help=f"start distance between the robots' centres, 0.2..{default.arena_m - 4:g} m "
        "(default: %(default)s)",
    )
    add("--seed", type=seed, default=1, help="seed of trial 0; trial k uses S+k (default: 1)")
    add(
        "--timeout-s",
        type=positive_float,
        default=default.timeout_s,
        help="virtual seconds a trial may run (default: %(default)s)",
    )
    add(
        "--jobs",
        type=integer_in(1, 512),
        default=None,
        help="worker processes (default: one per core)",
    )
    add(
        "--antenna-gain-dbi",
        type=real_in(-20.0, 10.0, unit=" dBi"),
        default=default.antenna_gain_dbi,
        help="each antenna's gain: shifts every reading by twice this; the real robots' "
        "data read about -6 dBi (default: %(default)s)",
    )
    add(
        "--antenna-null-db",
        type=real_in(0.0, 20.0, unit=" dB"),
        default=default.antenna_null_db,
        help="how much weaker each antenna receives to its sides than ahead, the "
        "simulator's estimate of the Zumy's pattern; our ascent takes its bearings from it "
        "(default: %(default)s)",
    )
    add(
        "--fidelity",
        choices=[f.value for f in Fidelity],
        default=default.fidelity.value,
        help="how the radios are simulated: frames (frames on the shared medium, no bytes; "
        "faster) or bytes (emulated XBee firmware under the real radio actor, the reference); "
        "equivalent for this experiment (default: %(default)s)",
    )
    add(
        "--out",
        type=non_empty_path,
        default=Path("out/ascent"),
        metavar="DIR",
        help="output directory (default: out/ascent)",
    )
    add("--json", action="store_true", help="print the summary as one JSON object")
    parser.set_defaults(func=run)


def _setups(args: argparse.Namespace, config: AscentConfig) -> list[AscentSetup]:
    if args.seed + args.trials - 1 > MAX_SEED:
        raise ConfigError(f"--seed {args.seed} with --trials {args.trials} runs past {MAX_SEED}")
    return [
        AscentSetup(k, args.seed + k, config, trace=k < TRACED_TRIALS) for k in range(args.trials)
    ]


def _note(result: TrialResult) -> str:
    if result.error:
        return f"trial {result.trial} failed: {result.error}"
    if result.success:
        return f"trial {result.trial}: arrived in {result.duration_s:.0f} s"
    if result.false_arrival:
        return f"trial {result.trial}: false arrival, {result.final_distance_m:.2f} m away"
    return f"trial {result.trial}: no report, {result.final_distance_m:.2f} m away"


def run(args: argparse.Namespace) -> int:
    try:
        config = AscentConfig(
            Algorithm(args.algorithm),
            distance_m=args.distance,
            timeout_s=args.timeout_s,
            antenna_gain_dbi=args.antenna_gain_dbi,
            antenna_null_db=args.antenna_null_db,
            fidelity=Fidelity(args.fidelity),
        )
    except UsageError as exc:
        raise ConfigError(str(exc)) from exc
    out: Path = args.out
    check_writable("--out", [out / "results.csv", out / "ascent.png"])
    setups = _setups(args, config)
    jobs = args.jobs if args.jobs is not None else default_jobs()
    started = time.perf_counter()
    with progress(f"ascent ({config.algorithm.value}): trials", len(setups)) as bar:
        runs = run_trials(
            run_trial,
            setups,
            jobs=jobs,
            on_error=failed_run,
            progress=lambda done, run: bar.update(done, _note(run.result)),
        )
    wall_s = time.perf_counter() - started
    results = [r.result for r in runs]
    summary = summarize(
        results, timeout_s=config.timeout_s, distance_m=config.distance_m, wall_s=wall_s
    )
    summary["antenna_gain_dbi"] = config.antenna_gain_dbi
    summary["antenna_null_db"] = config.antenna_null_db
    summary["seed"] = args.seed
    csv_path = write_results(out, results)
    last = args.seed + len(results) - 1
    title = (
        f"ascent, {config.algorithm.value}: {len(results)} trials from {config.distance_m:g} m, "
        f"antennas {config.antenna_gain_dbi:g} dBi (null {config.antenna_null_db:g} dB), "
        f"seeds {args.seed}..{last}"
    )
    plot_ascent(out / "ascent.png", runs, title=title, timeout_s=config.timeout_s)
    if args.json:
        print(json.dumps(summary))
    else:
        print_table(_table(summary))
        print(f"wrote {csv_path} and {out / 'ascent.png'}")
    return 0


def _table(summary: dict[str, object]) -> Table:
    rows = [(label, _shown(summary[key], key.endswith("_rate"))) for key, label in _SUMMARY_ROWS]
    title = (
        f"ascent, {summary['algorithm']}: {summary['trials']} trials from {summary['distance_m']} m"
    )
    return Table((Column("measure", "left"), Column("value")), tuple(rows), title=title)


def _shown(value: object, share: bool = False) -> str:
    if value is None:
        return "n/a"
    if share and isinstance(value, float):
        return f"{value:.0%}"
    if isinstance(value, float):
        return f"{value:.3g}" if value < 10 else f"{value:.0f}"
    return str(value)
