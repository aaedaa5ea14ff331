"""The parameters of our ascent (:mod:`swarm.behaviour.ours`), with the prototype's tuned values.

:mod:`swarm.behaviour.ours` explains every rule; this module holds the numbers, each
with its unit in its name. Values are checked at construction
(:class:`~swarm.errors.UsageError`). The defaults were tuned in the calibrated simulated
world through the real radio stack (docs/behaviour.md, "Our ascent").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from swarm.behaviour.bearing_filter import FilterNoise
from swarm.errors import UsageError

__all__ = ["OURS_BEACON_PERIOD_S", "OURS_CONFIG", "OursConfig"]

OURS_BEACON_PERIOD_S = 0.01
"""The beacon period our ascent asks the target for (TRANSMIT_START's payload): a
half-turn spin at 6 rad/s then hears about 50 readings."""

_POSITIVE = (
    "spin_angle_rad",
    "spin_rate_rad_s",
    "turn_rate_rad_s",
    "speed_m_s",
    "spin_tail_s",
    "goal_m",
    "near_m",
    "far_m",
    "arrive_high_m",
    "spread_max",
    "waypoint_share",
    "waypoint_min_m",
    "step_share",
    "step_min_m",
    "step_max_m",
    "clearance_m",
    "sigma_floor_rad",
    "motion_margin_s",
    "halt_wait_s",
    "answer_margin_s",
    "min_significance",
)
_NON_NEGATIVE = (
    "spin_answer_s",
    "move_answer_s",
    "arrive_low_m",
    "spin_extra_sd_rad",
    "motor_lag_s",
    "reading_latency_s",
    "command_jitter_s",
    "safety_share",
    "waypoint_rotation_rad",
    "min_turn_rad",
    "diagonal_rad",
)
_SHARES = ("p_report", "minority_max", "p_hit_max")
_COUNTS = ("max_spins", "max_motion_faults", "max_blind_spins", "min_readings")


@dataclass(frozen=True, slots=True)
class OursConfig:
    """Our ascent's parameters; see :mod:`swarm.behaviour.ours` for each rule."""

    # Spinning and moving.
    spin_angle_rad: float = math.pi
    """Each spin turns this far, alternately left and right."""
    spin_rate_rad_s: float = 6.0
    turn_rate_rad_s: float = 7.0
    speed_m_s: float = 0.4
    spin_tail_s: float = 0.2
    """The spin's window lasts the spin's planned time plus this (the coast)."""
    spin_answer_s: float = 0.15
    move_answer_s: float = 0.1
    """How soon after a spin's (a turn's, a leg's) stop the motor actor answers it
    (``answer_after_s``): ours reads while moving and its dead reckoning carries the
    coast, so it need not wait for the robot to be at rest (the prototype's values)."""
    min_turn_rad: float = math.radians(2.0)
    """A leg whose heading is within this of the walker's drives without a turn first."""
    # The fit.
    min_readings: int = 15
    min_significance: float = 2.5
    """A fit counts when its amplitude is this many standard errors."""
    sigma_floor_rad: float = math.radians(3.0)
    spin_extra_sd_rad: float = math.radians(3.0)
    """Added (in quadrature) to every bearing's standard error (heading errors)."""
    motor_lag_s: float = 0.08
    """The motors' first-order lag (the simulated robot's), for headings during a spin."""
    reading_latency_s: float = 0.003
    """How long after its frame left the target a reading is stamped."""
    command_jitter_s: float = 0.006
    """The timing error of a motion's start and stop, as the filter's extra noise."""
    filter: FilterNoise = field(default_factory=FilterNoise)
    # Deciding.
    goal_m: float = 0.2
    near_m: float = 0.33
    far_m: float = 0.7
    p_report: float = 0.9
    """Arrival is reported when the belief puts this much weight in the arrival band."""
    arrive_low_m: float = 0.12
    arrive_high_m: float = 0.27
    """The arrival band (centre to centre; success is within 0.3 m)."""
    spread_max: float = 1.8
    """While searching, a range spread (90th over 10th percentile) above this asks for
    a diagonal step."""
    minority_max: float = 0.2
    """While searching, this much weight on the walker's other side asks for a sideways step."""
    diagonal_rad: float = math.radians(60.0)
    """A diagonal step's angle off the line of sight."""
    waypoint_rotation_rad: float = math.radians(35.0)
    waypoint_share: float = 0.5
    waypoint_min_m: float = 0.45
    step_share: float = 0.5
    step_min_m: float = 0.3
    step_max_m: float = 1.0
    safety_share: float = 1.0
    """A waypoint is never nearer the estimate than 0.1 m plus this times its error90."""
    clearance_m: float = 0.12
    p_hit_max: float = 0.01
    """A leg may pass within ``clearance_m`` of at most this much of the belief."""
    # Budgets and deadlines.
    max_spins: int = 80
    max_motion_faults: int = 5
    max_blind_spins: int = 8
    """Spins in a row without a usable fit (a silent target, no pattern) before giving up."""
    motion_margin_s: float = 5.0
    halt_wait_s: float = 5.0
    answer_margin_s: float = 5.0
    """How late a spin's window may come before it counts as lost."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _POSITIVE and not (_real(value) and value > 0):
                raise UsageError(f"OursConfig.{f.name} must be > 0, got {value!r}")
            if f.name in _NON_NEGATIVE and not (_real(value) and value >= 0):
                raise UsageError(f"OursConfig.{f.name} must be >= 0, got {value!r}")
            if f.name in _SHARES and not (_real(value) and 0 <= value <= 1):
                raise UsageError(f"OursConfig.{f.name} must be within 0..1, got {value!r}")
            if f.name in _COUNTS and not (isinstance(value, int) and value >= 1):
                raise UsageError(f"OursConfig.{f.name} must be an integer >= 1, got {value!r}")
        if self.min_readings < 6:
            raise UsageError("OursConfig.min_readings must be >= 6 (the fit has 5 terms)")
        if not self.arrive_low_m < self.goal_m < self.arrive_high_m:
            raise UsageError("OursConfig needs arrive_low_m < goal_m < arrive_high_m")
        if not self.goal_m < self.near_m < self.far_m:
            raise UsageError("OursConfig needs goal_m < near_m < far_m")
        if not self.step_min_m <= self.step_max_m:
            raise UsageError("OursConfig needs step_min_m <= step_max_m")

    @property
    def spin_s(self) -> float:
        """A spin's planned time."""
        return self.spin_angle_rad / self.spin_rate_rad_s


def _real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


OURS_CONFIG = OursConfig()
"""The prototype's tuned values."""
