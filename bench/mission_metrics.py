"""The cost of a mission's ground-truth figures over a long trace.

Builds a synthetic record of ``--bots`` bots in the corridor (the channel SimWorld makes
for ``--seed``) with ``--samples`` trace samples 0.5 s apart, in which one walker at a time
is always moving (east at 4 cm/s, its heading a random walk) and every other bot
stands still, then times :func:`swarm.experiments.mission_metrics.connection_fractions`
and the whole :func:`~swarm.experiments.mission_metrics.mission_metrics` (which adds the
spread area on the 0.25 m grid). Prints one JSON object.

Run: ``.venv/bin/python bench/mission_metrics.py [--bots 4] [--samples 14400] [--seed 1]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from swarm.experiments.mission_metrics import connection_fractions, mission_metrics
from swarm.experiments.mission_record import MissionRecord
from swarm.sim.channel import Channel
from swarm.sim.scene import named_scene


def _record(bots: int, samples: int, seed: int) -> MissionRecord:
    base = named_scene("corridor")
    scene = base.with_robots(base.robots[:bots])
    rng = np.random.default_rng(seed)
    times = np.arange(samples) * 0.5
    pos = np.broadcast_to(
        np.array([[r.x_m, r.y_m] for r in scene.robots]), (samples, bots, 2)
    ).copy()
    head = np.zeros((samples, bots))
    share = samples // max(bots - 1, 1)
    for walker in range(1, bots):
        at = slice((walker - 1) * share, samples if walker == bots - 1 else walker * share)
        steps = np.arange(samples)[at].size
        heading = np.cumsum(rng.normal(0.0, 0.05, steps))
        step = 0.02 * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        path = pos[at.start, walker] + np.cumsum(step, axis=0)
        path[:, 1] = np.clip(path[:, 1], 0.3, 1.7)
        pos[at, walker] = path
        pos[at.stop :, walker] = path[-1]
        head[at, walker] = heading
        head[at.stop :, walker] = heading[-1]
    _, channel_seq, _ = np.random.SeedSequence(seed).spawn(3)
    return MissionRecord(
        scene=scene,
        channel=Channel(bots, None, seed=channel_seq),
        radio_channel=0x0E,
        names=tuple(r.name for r in scene.robots),
        addresses=tuple(range(1, bots + 1)),
        anchor=scene.robots[0].name,
        base_m=(scene.robots[0].x_m, scene.robots[0].y_m),
        trace_times_s=times,
        trace_positions_m=pos,
        trace_headings_rad=head,
        final_positions_m=pos[-1].copy(),
        final_headings_rad=head[-1].copy(),
        end_s=float(times[-1]) + 0.5,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bots", type=int, default=4)
    parser.add_argument("--samples", type=int, default=14_400)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    record = _record(args.bots, args.samples, args.seed)
    start = time.perf_counter()
    fractions = connection_fractions(record, -80.0)
    fractions_s = time.perf_counter() - start
    start = time.perf_counter()
    metrics = mission_metrics(record)
    metrics_s = time.perf_counter() - start
    print(
        json.dumps(
            {
                "bots": args.bots,
                "samples": args.samples,
                "connection_fractions_s": round(fractions_s, 3),
                "mission_metrics_s": round(metrics_s, 3),
                "connected_fraction": fractions[0],
                "reach_m": metrics.reach_m,
            }
        )
    )


if __name__ == "__main__":
    main()
