"""The ascent of each :class:`~swarm.behaviour.algorithms.Algorithm`, by name: one place to pick.

:func:`ascent_navigator` makes the navigator (the paper's
:class:`~swarm.behaviour.paper.PaperAscent` or our
:class:`~swarm.behaviour.ours.OursAscent`); :func:`ascent_approach` wraps it in an
:class:`~swarm.behaviour.approach.Approach` that asks the target for the beacon period
the algorithm needs (10 Hz for the paper's, :data:`PAPER_BEACON_PERIOD_S`; 100 Hz for
ours). ``seed``
seeds our filter's generator; the paper's ascent uses no randomness and ignores it.
"""

from __future__ import annotations

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.approach import Approach
from swarm.behaviour.io import Behaviour
from swarm.behaviour.ours import OURS_BEACON_PERIOD_S, ours_ascent
from swarm.behaviour.paper import PaperAscent

__all__ = ["PAPER_BEACON_PERIOD_S", "ascent_approach", "ascent_navigator", "beacon_period_s"]

PAPER_BEACON_PERIOD_S = 0.1
"""The paper's target beacons at 10 Hz: the lower of the rates its authors' code asks for
(docs/hardware.md §4.3), so one window of 30 readings takes about 3 s."""


def ascent_navigator(algorithm: Algorithm, target: int, *, seed: int = 0) -> Behaviour:
    """The ascent navigator of ``algorithm`` toward ``target``, with its defaults."""
    if algorithm is Algorithm.OURS:
        return ours_ascent(target, seed)
    return PaperAscent(target)


def beacon_period_s(algorithm: Algorithm) -> float:
    """The beacon period the algorithm asks its target for."""
    return OURS_BEACON_PERIOD_S if algorithm is Algorithm.OURS else PAPER_BEACON_PERIOD_S


def ascent_approach(algorithm: Algorithm, target: int, *, seed: int = 0) -> Approach:
    """The approach of ``target`` with ``algorithm``'s navigator and beacon period."""
    return Approach(
        target,
        ascent_navigator(algorithm, target, seed=seed),
        beacon_period_s=beacon_period_s(algorithm),
    )
