"""Where our ascent goes next, from the bearing filter's belief: the decision after a spin.

The planner keeps a *phase*: SEARCH (getting the target's side and range), CLOSE
(waypoints closing in), CONFIRM (the last leg went to the goal). After each spin,
:meth:`Planner.decide` returns either an arrival or the next leg, a point in the
walker's body frame:

- in CLOSE or CONFIRM, with the estimate nearer than ``near_m``: **arrive** when the
  belief puts at least ``p_report`` of its weight within the arrival band
  (``arrive_low_m .. arrive_high_m``);
- in SEARCH, with ``minority_max`` or more of the weight on the walker's other side
  (the mod-pi ambiguity): a **sideways step** (perpendicular to the line of sight,
  ``step_share`` of the median range, within ``step_min_m .. step_max_m``); with a range
  spread (90th over 10th percentile) above ``spread_max``: a **diagonal step** at
  ``diagonal_rad`` off the line of sight. Either only if the leg is unlikely to touch the
  target (at most ``p_hit_max`` of the belief within ``clearance_m`` of the leg);
- else a **waypoint** on a circle around the estimate, rotated ``waypoint_rotation_rad``
  from the walker's side (alternately left and right, so systematic turn errors cancel),
  at range ``max(waypoint_min_m, waypoint_share * r)`` when ``r > far_m``, ``near_m``
  when ``r > near_m + 0.09``, else ``goal_m`` (then CONFIRM); never nearer than
  ``0.1 m + safety_share * error90`` (the collision margin), never farther than the
  estimate. An unsafe waypoint is replaced by the nearest safe one of: the other side,
  twice the rotation, a little farther out.

Every view from a new place is a new bearing: the waypoints' rotation is the parallax
that gives the filter its range. Pure; the filter's randomness is its own generator's.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from swarm.behaviour.bearing_filter import BearingFilter, Belief
from swarm.behaviour.ours_config import OursConfig

__all__ = ["Decision", "Phase", "Planner"]

CONTACT_M = 0.1
"""Robot centres at contact (two Zumys, docs/hardware.md §2.3)."""
NEAR_BAND_M = 0.09
"""The estimate must be this much beyond ``near_m`` for a ``near_m`` waypoint."""
_SAFETY_STEPS_M = (0.0, 0.05, 0.1, 0.15, 0.25)
_FALLBACK_M = 0.3


class Phase(enum.Enum):
    SEARCH = "search"
    CLOSE = "close"
    CONFIRM = "confirm"


@dataclass(frozen=True, slots=True)
class Decision:
    """Arrive, or go to ``(x_m, y_m)`` (body frame); ``kind`` names which leg."""

    kind: str
    """``arrive``, ``step``, ``diagonal``, ``waypoint`` or ``goal``."""
    belief: Belief
    x_m: float = 0.0
    y_m: float = 0.0
    p_in_band: float | None = None

    @property
    def arrives(self) -> bool:
        return self.kind == "arrive"


class Planner:
    """The phase and side of our ascent; see the module docstring."""

    def __init__(self, config: OursConfig) -> None:
        self.config = config
        self.phase = Phase.SEARCH
        self.side = 1.0
        self.goal_legs = 0
        """Legs to the goal after which the belief was not yet in the band."""
        self._to_goal = False

    def decide(self, f: BearingFilter) -> Decision:
        c = self.config
        belief = f.belief()
        p_in: float | None = None
        if self.phase is not Phase.SEARCH and belief.range_m < c.near_m:
            p_in = f.prob_range(c.arrive_low_m, c.arrive_high_m)
            if p_in >= c.p_report:
                return Decision("arrive", belief, p_in_band=p_in)
            if self._to_goal:
                self.goal_legs += 1
        self._to_goal = False
        if self.phase is Phase.SEARCH:
            step = self._search_step(f, belief)
            if step is not None:
                return step
        return self._waypoint(f, belief, p_in)

    def _search_step(self, f: BearingFilter, belief: Belief) -> Decision | None:
        c = self.config
        length = min(max(c.step_share * belief.range_median_m, c.step_min_m), c.step_max_m)
        if belief.minority > c.minority_max:
            kind, angle = "step", belief.bearing_rad + math.pi / 2 * self.side
        elif belief.range90_m > c.spread_max * belief.range10_m:
            kind, angle = "diagonal", belief.bearing_rad + c.diagonal_rad * self.side
        else:
            return None
        x, y = length * math.cos(angle), length * math.sin(angle)
        if f.prob_hit(x, y, c.clearance_m) > c.p_hit_max:
            return None  # too risky near the target: a waypoint instead
        return Decision(kind, belief, x, y)

    def _waypoint(self, f: BearingFilter, belief: Belief, p_in: float | None) -> Decision:
        c = self.config
        r = belief.range_m
        if r > c.far_m:
            rn = max(c.waypoint_min_m, c.waypoint_share * r)
        elif r > c.near_m + NEAR_BAND_M:
            rn = c.near_m
        else:
            rn = c.goal_m
        rn = max(rn, CONTACT_M + c.safety_share * belief.error90_m)
        rn = min(rn, max(r, c.goal_m))
        to_goal = rn <= c.goal_m + 1e-9
        if to_goal:
            self.phase = Phase.CONFIRM
        elif self.phase is Phase.SEARCH:
            self.phase = Phase.CLOSE
        self.side = -self.side
        planned = _on_circle(belief, rn, self.side, c.waypoint_rotation_rad)
        x, y = self._safe(f, belief, rn)
        if (x, y) != planned:
            to_goal = False  # moved back for safety: not the goal any more
            if self.phase is Phase.CONFIRM:
                self.phase = Phase.CLOSE
        self._to_goal = to_goal
        return Decision("goal" if to_goal else "waypoint", belief, x, y, p_in)

    def _safe(self, f: BearingFilter, belief: Belief, rn: float) -> tuple[float, float]:
        c = self.config
        rot = c.waypoint_rotation_rad
        options = ((self.side, rot), (-self.side, rot), (self.side, 2 * rot), (-self.side, 2 * rot))
        for extra in _SAFETY_STEPS_M:
            for side, angle in options:
                x, y = _on_circle(belief, rn + extra, side, angle)
                if f.prob_hit(x, y, c.clearance_m) <= c.p_hit_max:
                    return x, y
        return _on_circle(belief, rn + _FALLBACK_M, self.side, rot)


def _on_circle(belief: Belief, radius_m: float, side: float, rot: float) -> tuple[float, float]:
    """The point ``radius_m`` from the estimate, ``rot`` round from the walker's side."""
    phi = math.atan2(-belief.y_m, -belief.x_m) + side * rot
    return belief.x_m + radius_m * math.cos(phi), belief.y_m + radius_m * math.sin(phi)
