"""The parameters of our gradient descent (:mod:`swarm.behaviour.descent`).

One frozen dataclass, :class:`DescentConfig`, every field with its unit in its name and
checked at construction (:class:`~swarm.errors.UsageError`). docs/behaviour.md gives the
reasons for the defaults; in short:

- ``link_dbm`` (−80 dBm) is the minimal-connection level of the chain (issue 8's
  ``--link-dbm``); the descent stops where its estimate of the reference's level falls to
  ``link_dbm + margin_db`` and steps back if the estimate falls below ``link_dbm``;
- a leg is ``leg_m`` (0.5 m, about 8 multipath cycles of the 12.3 cm wavelength) at
  ``speed_m_s``; at the default 20 Hz beacons it brings about 65 readings per sender;
- estimates use every reading within ``fit_radius_m`` of where the bot believes it is
  (dead reckoning), so they average over many multipath cycles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarm.errors import UsageError

__all__ = ["DEFAULT_LINK_DBM", "DescentConfig"]

DEFAULT_LINK_DBM = -80.0
"""The minimal-connection level (issue 8's ``--link-dbm`` default)."""


@dataclass(frozen=True, slots=True)
class DescentConfig:
    """Our descent's parameters; see the module docstring and docs/behaviour.md."""

    link_dbm: float = DEFAULT_LINK_DBM
    """The minimal-connection level of the link to the reference."""
    margin_db: float = 6.0
    """Stop where the estimated link level falls to ``link_dbm + margin_db``."""
    confirm_db: float = 2.0
    """The stop is confirmed when the reference's median at rest is >= ``link_dbm + confirm_db``."""
    leg_m: float = 0.5
    """The length of one straight leg."""
    speed_m_s: float = 0.2
    turn_rate_rad_s: float = math.radians(164.0)
    fit_radius_m: float = 0.6
    """Readings this close to the current position make the link estimate."""
    gradient_radius_m: float = 1.0
    """Readings this close to the current position make the neighbours' gradient."""
    min_fit_readings: int = 30
    """Fewer readings in the radius give no estimate (no decision on the link)."""
    min_leg_readings: int = 5
    """A leg with fewer readings of the reference is a blind leg."""
    max_blind_legs: int = 2
    """Consecutive blind legs before going back the last leg and checking."""
    keep_slope_db_m: float = -0.5
    """Keep the heading while the neighbours' gradient along it is below this."""
    progress_db: float = 0.5
    """A leg makes progress when the neighbours' level falls this far below its lowest yet."""
    max_stalled_legs: int = 16
    """Consecutive legs without progress before stopping where it is (``stalled``)."""
    max_legs: int = 80
    nudge_m: float = 0.15
    """How far back to go when a check at the stop fails."""
    max_nudges: int = 4
    """Failed checks (each followed by a nudge back) before finishing ``weak_link``."""
    check_readings: int = 30
    """Readings of the reference in a check at rest."""
    min_check_readings: int = 20
    """Fewest at-rest readings a check window needs to count."""
    check_timeout_s: float = 10.0
    max_failed_windows: int = 3
    """Failed check windows asked for again; one more finishes ``lost_reference``."""
    settle_s: float = 0.4
    """A leg's windows last the motion's planned time plus this."""
    answer_margin_s: float = 3.0
    """How late a window's answer may be before it counts as lost."""
    motion_margin_s: float = 5.0
    """How long past its planned time a motion's answer may take before it overran."""
    halt_wait_s: float = 5.0
    max_motion_faults: int = 5
    """Motion faults (any end but DONE, or an overrun) before finishing ``gave_up``."""
    max_readings_kept: int = 4000
    """Readings kept per sender (the oldest go first)."""

    def __post_init__(self) -> None:
        for name in ("link_dbm", "margin_db", "confirm_db", "keep_slope_db_m", "progress_db"):
            if not math.isfinite(getattr(self, name)):
                raise UsageError(
                    f"DescentConfig.{name} must be finite, got {getattr(self, name)!r}"
                )
        if not 0 <= self.confirm_db <= self.margin_db:
            raise UsageError(
                f"DescentConfig needs 0 <= confirm_db <= margin_db, "
                f"got {self.confirm_db!r} and {self.margin_db!r}"
            )
        positive = (
            "leg_m",
            "speed_m_s",
            "turn_rate_rad_s",
            "fit_radius_m",
            "gradient_radius_m",
            "nudge_m",
            "check_timeout_s",
            "settle_s",
            "answer_margin_s",
            "motion_margin_s",
            "halt_wait_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UsageError(f"DescentConfig.{name} must be > 0, got {value!r}")
        for name in ("min_fit_readings", "min_leg_readings", "max_blind_legs", "max_stalled_legs"):
            _at_least(name, 1, getattr(self, name))
        for name in ("max_legs", "check_readings", "min_check_readings", "max_readings_kept"):
            _at_least(name, 1, getattr(self, name))
        for name in ("max_nudges", "max_failed_windows", "max_motion_faults"):
            _at_least(name, 0, getattr(self, name))
        if self.min_check_readings > self.check_readings:
            raise UsageError("DescentConfig.min_check_readings must be <= check_readings")

    @property
    def stop_dbm(self) -> float:
        """The link level the descent stops at."""
        return self.link_dbm + self.margin_db

    @property
    def confirm_dbm(self) -> float:
        """The level a check at rest must reach."""
        return self.link_dbm + self.confirm_db


def _at_least(name: str, least: int, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise UsageError(f"DescentConfig.{name} must be an integer >= {least}, got {value!r}")
