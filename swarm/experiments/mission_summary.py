"""A finished mission's outputs: ``summary.json``, the two pictures and the LCM log.

:func:`summary` gathers :class:`~swarm.experiments.mission.MissionRun`'s counts and
:func:`~swarm.experiments.mission_metrics.mission_metrics`' ground-truth figures under the
keys of issue 8 (``completed``, ``sim_time_s``, ``wall_s``, ``bots``, ``reach_m``,
``ideal_reach_m``, ``coverage_ratio``, ``connected_fraction``, ``spread_area_m2``,
``swarm_connected_fraction``, ``collisions``, ``commands_submitted``, ``commands_failed``,
``violations``, ``ascents``, ``final_positions``, ``base``), plus what the run was
(``scene``, ``mission``, ``algorithm``, ``seed``, ``link_dbm``, ``fidelity``,
``final_states``). :func:`write_outputs` writes ``DIR/summary.json``,
``DIR/trajectories.png``, ``DIR/rssi.png`` and ``DIR/run.lcmlog``.

Guaranteed: the summary is a pure function of the run, so the same config gives the same
``summary.json`` but for ``wall_s``; floats are rounded (to the micro-unit) so the file
reads well. Not guaranteed: anything about the pictures beyond that they are drawn.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm.experiments.mission import MissionRun
from swarm.experiments.mission_log import write_lcm_log
from swarm.experiments.mission_metrics import mission_metrics
from swarm.experiments.mission_plot import plot_rssi, plot_trajectories

__all__ = ["OUTPUT_FILES", "summary", "write_outputs"]

OUTPUT_FILES = ("summary.json", "trajectories.png", "rssi.png", "run.lcmlog")


def _rounded(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 6)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def summary(run: MissionRun) -> dict[str, Any]:
    """The run's ``summary.json``, as a dict (see the module docstring)."""
    config = run.config
    metrics = mission_metrics(run.record, config.link_dbm).as_json()
    out: dict[str, Any] = {
        "completed": run.completed,
        "sim_time_s": run.record.end_s,
        "wall_s": run.wall_s,
        "bots": config.bots,
        "scene": config.scene,
        "mission": config.mission.value,
        "algorithm": config.algorithm.value,
        "seed": config.seed,
        "fidelity": config.fidelity.value,
    }
    out.update(metrics)
    out.update(
        {
            "collisions": run.collisions,
            "commands_submitted": run.commands_submitted,
            "commands_failed": run.commands_failed,
            "violations": list(run.violations),
            "ascents": [
                {
                    "bot": a.bot,
                    "target": a.target,
                    "duration_s": a.duration_s,
                    "final_distance_m": a.final_distance_m,
                    "outcome": a.outcome,
                    "success": a.success,
                }
                for a in run.ascents
            ],
            "final_states": dict(run.final_states),
        }
    )
    return dict(_rounded(out))


def write_outputs(run: MissionRun, out_dir: Path) -> tuple[dict[str, Any], list[Path]]:
    """Write the four outputs into ``out_dir``; return the summary and the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    data = summary(run)
    paths = [out_dir / name for name in OUTPUT_FILES]
    paths[0].write_text(json.dumps(data, indent=2) + "\n")
    plot_trajectories(run.record, paths[1], run.config.link_dbm)
    plot_rssi(run.record, paths[2])
    write_lcm_log(run.record, paths[3])
    return data, paths
