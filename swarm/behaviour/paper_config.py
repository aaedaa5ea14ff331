"""The parameters of the paper's gradient ascent and descent, with its authors' values.

Each default comes from the authors' code (docs/hardware.md §2.3, §4.4, §4.5):
``GAscent_beta.py`` for the ascent, ``GDscent_multiBot.py`` for the descent, and
``LCMBot.py`` for the turn. :mod:`swarm.behaviour.paper` explains every rule; this module
holds the numbers, each with its unit in its name. Values are checked at construction
(:class:`~swarm.errors.UsageError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from swarm.behaviour.measure import WindowPolicy
from swarm.errors import UsageError
from swarm.motion.calibration import Calibration

__all__ = [
    "ASCENT_CONFIG",
    "DESCENT_CONFIG",
    "PAPER_DUTY",
    "PAPER_SPEED_M_S",
    "PAPER_TURN_S",
    "PaperConfig",
]

PAPER_DUTY = (0.22 + 0.20) / 2
"""The mean of the code's wheel duties for driving (``left_wheel``, ``right_wheel``)."""
PAPER_SPEED_M_S = Calibration().speed_at(PAPER_DUTY)
"""The ground speed of :data:`PAPER_DUTY` on the nominal robot: about 0.14 m/s."""
PAPER_TURN_S = 0.55
"""``LCMBot.turn90``: a 90° turn at ±0.18 duty for 0.55 s."""


@dataclass(frozen=True, slots=True)
class PaperConfig:
    """The paper's parameters, with the code's values; see the module docstring."""

    window: WindowPolicy = field(default_factory=WindowPolicy)
    drive_offset_db: float = 40.0
    """The drive time is ``(|RSSI| - drive_offset_db) * drive_s_per_db + drive_base_s``."""
    drive_s_per_db: float = 0.05
    drive_base_s: float = 0.2
    min_drive_s: float = 0.1
    stage_s: float = 0.3
    """Added to the drive time per navigation stage."""
    stages: int = 2
    """The stage counter cycles 0 .. stages - 1 (the code's ``counter_threshold = 1``)."""
    headings: int = 4
    speed_m_s: float = PAPER_SPEED_M_S
    turn_angle_rad: float = math.pi / 2
    turn_rate_rad_s: float = (math.pi / 2) / PAPER_TURN_S
    right_turn_refinement: bool = True
    max_legs: int = 1000
    """Forward legs (a drive from a measured start) before giving up."""
    max_motion_faults: int = 5
    """Motion faults (any end but DONE, or an overrun) before giving up."""
    motion_margin_s: float = 5.0
    """How long past its planned time a motion's answer may take before it overran."""
    halt_wait_s: float = 5.0
    """How long after a Halt the motion's answer may take before the motors count as silent."""

    def __post_init__(self) -> None:
        for name in ("drive_s_per_db", "drive_base_s", "stage_s", "drive_offset_db"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise UsageError(f"PaperConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("min_drive_s", "speed_m_s", "turn_angle_rad", "turn_rate_rad_s"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise UsageError(f"PaperConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("motion_margin_s", "halt_wait_s"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise UsageError(f"PaperConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("stages", "headings", "max_legs"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise UsageError(f"PaperConfig.{name} must be an integer >= 1")
        if not (isinstance(self.max_motion_faults, int) and self.max_motion_faults >= 0):
            raise UsageError("PaperConfig.max_motion_faults must be an integer >= 0")

    def drive_s(self, reading_dbm: float, stage: int) -> float:
        """How long to drive on each leg, from the drive time's reading and the stage."""
        base = (abs(reading_dbm) - self.drive_offset_db) * self.drive_s_per_db + self.drive_base_s
        return max(self.min_drive_s, base) + stage * self.stage_s


ASCENT_CONFIG = PaperConfig()
"""``GAscent_beta.py``."""
DESCENT_CONFIG = PaperConfig(drive_base_s=0.4, right_turn_refinement=False)
"""``GDscent_multiBot.py``: a longer drive, no right-turn refinement."""
