"""The axis of a walker's antenna pattern, fitted from the RSSI it heard while spinning.

A Zumy's antenna is not isotropic: its gain toward a peer depends on the peer's bearing
relative to the robot's heading, best straight ahead and behind and worst to the sides
(the simulator's pattern is ``-null_depth_db * sin^2(bearing - heading)``,
:mod:`swarm.sim.pathloss`). Spinning on the spot sweeps that pattern past the target, so
the readings of one spin follow

    RSSI(t) = c0 + c1 * tau + c2 * tau^2 + a * cos(2 psi(t)) + b * sin(2 psi(t)) + noise

with ``psi`` the walker's (dead-reckoned) heading at each reading, ``tau`` the time from
the spin's middle (the slow drift of fading and shadowing), and
``(a, b) = A * (cos 2 beta, sin 2 beta)`` for a target at bearing ``beta``. A linear
least-squares fit gives ``beta = atan2(b, a) / 2``, the target's bearing **modulo pi**
(front and back look alike), with a standard error from the fit's covariance.

Guaranteed: :func:`fit_axis` returns None rather than an axis when there are fewer than
``min_readings`` readings or the design is singular; the axis is in the frame of the
headings given, in [-pi/2, pi/2). Not guaranteed: that the axis is right. A pattern
weaker than the noise gives a small, insignificant amplitude (the caller checks
:attr:`AxisFit.significance`), and a reflector can bend it. Pure: numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm.errors import UsageError

__all__ = ["AxisFit", "fit_axis", "wrap_half"]


def wrap_half(angle_rad: float) -> float:
    """``angle_rad`` in [-pi/2, pi/2) (an axis, known modulo pi)."""
    return (angle_rad + math.pi / 2) % math.pi - math.pi / 2


@dataclass(frozen=True, slots=True)
class AxisFit:
    """One spin's fit; angles in the frame of the headings it was given."""

    axis_rad: float
    """The target's bearing modulo pi, in [-pi/2, pi/2)."""
    axis_sd_rad: float
    """Its standard error (from the fit's covariance)."""
    amplitude_db: float
    """``hypot(a, b)``: half the pattern's depth as seen."""
    amplitude_sd_db: float
    readings: int
    residual_db: float
    """The standard deviation of what the model leaves."""
    level_dbm: float
    """``c0``: the mean level at mid-spin, pattern aside."""

    @property
    def significance(self) -> float:
        """The amplitude in standard errors: how surely there is a pattern at all."""
        return self.amplitude_db / max(self.amplitude_sd_db, 1e-12)


def fit_axis(
    times_s: npt.ArrayLike,
    rssi_dbm: npt.ArrayLike,
    headings_rad: npt.ArrayLike,
    *,
    min_readings: int = 15,
) -> AxisFit | None:
    """Fit the model of the module docstring; None with too few readings to fit."""
    if min_readings < 6:
        raise UsageError(f"an axis fit needs min_readings >= 6 (5 terms), got {min_readings}")
    t = np.asarray(times_s, dtype=np.float64)
    r = np.asarray(rssi_dbm, dtype=np.float64)
    h = np.asarray(headings_rad, dtype=np.float64)
    if not t.shape == r.shape == h.shape or t.ndim != 1:
        shapes = (t.shape, r.shape, h.shape)
        raise UsageError(f"times, readings and headings differ in shape: {shapes}")
    if len(t) < min_readings:
        return None
    tau = t - t.mean()
    design = np.column_stack([np.ones_like(t), tau, tau**2, np.cos(2 * h), np.sin(2 * h)])
    gram = design.T @ design
    if np.linalg.cond(gram) > 1e12:
        return None
    coef = np.linalg.solve(gram, design.T @ r)
    residual = r - design @ coef
    variance = float(residual @ residual) / max(len(r) - 5, 1)
    cov = variance * np.linalg.inv(gram)
    a, b = float(coef[3]), float(coef[4])
    amplitude = math.hypot(a, b)
    amplitude_sd = math.sqrt(max(0.5 * float(cov[3, 3] + cov[4, 4]), 1e-12))
    return AxisFit(
        axis_rad=wrap_half(0.5 * math.atan2(b, a)),
        axis_sd_rad=0.5 * amplitude_sd / max(amplitude, 1e-6),
        amplitude_db=amplitude,
        amplitude_sd_db=amplitude_sd,
        readings=len(r),
        residual_db=math.sqrt(variance),
        level_dbm=float(coef[0]),
    )
