"""``python -m swarm soak``: many command cycles over a hostile simulated link."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from swarm.errors import ConfigError
from swarm.soak import SoakConfig, SoakReport, run_soak

__all__ = ["register", "run"]

_DESCRIPTION = """\
Run the command protocol of several bots (addresses 1..N), each a ProtocolActor
on an in-memory radio medium that loses, duplicates, delays and (with --reorder)
reorders messages, on a virtual-time event loop: link time runs as fast as the CPU
allows. Commands are submitted between random pairs, some of them crossing (A->B and
B->A at once). Every submission, delivery and state is checked by the invariant
oracle (atomicity, order, at-most-once, completed-implies-delivered); at the end the
link is healed and every bot must complete one more command.

Prints the commands submitted, completed and failed, duplicates suppressed,
retransmissions, cycle latency p50/p99 in link time, and the number of invariant
violations, which must be 0 (the exit status is 1 otherwise). The same options and
seed always give the same output. Progress goes to stderr.
"""


def _probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} is not a probability within 0..1")
    return value


def register(sub: Any) -> None:
    parser: argparse.ArgumentParser = sub.add_parser(
        "soak",
        help="soak-test the command protocol over a lossy simulated link",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    default = SoakConfig()
    add = parser.add_argument
    add("--bots", type=int, default=default.bots, help="number of bots (default: %(default)s)")
    add("--commands", type=int, default=default.commands, help="submissions (default: %(default)s)")
    add(
        "--loss",
        type=_probability,
        default=default.loss,
        help="probability that one copy is lost (default: %(default)s)",
    )
    add(
        "--duplicate",
        type=_probability,
        default=default.duplicate,
        help="probability that a copy arrives twice (default: %(default)s)",
    )
    add("--reorder", action="store_true", help="let copies overtake each other")
    add(
        "--min-delay-s",
        type=float,
        default=default.min_delay_s,
        help="shortest link delay in seconds (default: %(default)s)",
    )
    add(
        "--max-delay-s",
        type=float,
        default=default.max_delay_s,
        help="longest link delay in seconds (default: %(default)s)",
    )
    add(
        "--gap-s",
        type=float,
        default=default.gap_s,
        help="mean time between two submissions of one bot (default: %(default)s)",
    )
    add(
        "--crossing",
        type=_probability,
        default=default.crossing,
        help="probability that a submission comes with its reverse (default: %(default)s)",
    )
    add(
        "--authenticated",
        action="store_true",
        help="authenticate every message with a swarm key (HMAC and replay windows)",
    )
    add(
        "--no-codec",
        action="store_true",
        help="pass Message objects instead of encoded bytes through the medium",
    )
    add("--seed", type=int, default=default.seed, help="random seed (default: %(default)s)")
    add("--json", action="store_true", help="print one JSON object instead of a table")
    add("--quiet", action="store_true", help="no progress on stderr")
    parser.set_defaults(func=run)


def config_from(args: argparse.Namespace) -> SoakConfig:
    return SoakConfig(
        bots=args.bots,
        commands=args.commands,
        loss=args.loss,
        duplicate=args.duplicate,
        reorder=args.reorder,
        min_delay_s=args.min_delay_s,
        max_delay_s=args.max_delay_s,
        gap_s=args.gap_s,
        crossing=args.crossing,
        seed=args.seed,
        use_codec=not args.no_codec,
        authenticated=args.authenticated,
    )


class _Progress:
    """Prints a line to stderr at every tenth of the submissions that ended."""

    def __init__(self) -> None:
        self._next_tenth = 1

    def __call__(self, ended: int, total: int, now: float) -> None:
        if total and ended * 10 >= self._next_tenth * total:
            self._next_tenth = ended * 10 // total + 1
            print(f"soak: {ended}/{total} commands ended, link time {now:.1f} s", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    config = config_from(args)
    if config.use_codec is False and config.authenticated:
        raise ConfigError("--authenticated needs the codec (drop --no-codec)")
    report = run_soak(config, progress=None if args.quiet else _Progress())
    if args.json:
        print(json.dumps(report.as_dict()))
    else:
        print(format_report(config, report))
    return 0 if report.violations == 0 else 1


def format_report(config: SoakConfig, report: SoakReport) -> str:
    head = (
        f"soak: {config.bots} bots, loss {config.loss:g}, duplicate {config.duplicate:g}, "
        f"delay {config.min_delay_s:g}..{config.max_delay_s:g} s, "
        f"reorder {'on' if config.reorder else 'off'}, seed {config.seed}"
    )
    rows = [
        ("commands submitted", f"{report.submitted} ({report.crossing_pairs} crossing pairs)"),
        ("completed", str(report.completed)),
        ("failed", str(report.failed)),
        ("duplicates suppressed", str(report.duplicates_suppressed)),
        ("retransmissions", str(report.retransmissions)),
        ("yields", str(report.yields)),
        ("messages sent / lost", f"{report.link_sent} / {report.link_lost}"),
        ("cycle latency p50", f"{report.latency_p50_s:.3f} s (link time)"),
        ("cycle latency p99", f"{report.latency_p99_s:.3f} s (link time)"),
        (
            "command latency p50/p99",
            (
                f"{report.command_latency_p50_s:.3f} / {report.command_latency_p99_s:.3f} s"
                " (with queueing)"
            ),
        ),
        ("link time", f"{report.virtual_duration_s:.1f} s"),
        ("invariant violations", str(report.violations)),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [head, *(f"  {name:<{width}}  {value}" for name, value in rows)]
    lines += [f"  violation: {text}" for text in report.violation_samples]
    return "\n".join(lines)
