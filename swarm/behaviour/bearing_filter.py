"""A particle filter of where the target is, in the walker's body frame, from bearing axes.

The walker is always at the origin facing +x. A particle ``(u, v)`` is a guess of where
the target is relative to the walker's *true* pose; its weight how well it has explained
the measurements. Two operations change the belief:

- :meth:`BearingFilter.move`: the walker moved by ``(dx, dy)`` in its old body frame and
  turned by ``dth`` (dead-reckoned). Each particle moves the other way, with sampled
  noise: a heading random walk per metre driven and per radian turned, a speed and a
  turn-gain error per particle, and extra timing jitter; the motion is split into short
  sub-steps (an arc for a mixed motion). A particle the walker would have driven through
  (within ``body_radius_m`` of its path) is all but ruled out: the robots did not collide.
- :meth:`BearingFilter.bearing`: an axis measurement (a bearing known modulo pi, with a
  standard deviation): a wrapped Gaussian likelihood with a small outlier floor. The first
  one seeds the filter: two rays (front and back) at log-uniform ranges. When a measurement
  disagrees with the whole belief (mean likelihood below ``reset_below``: a bad motion
  model step, a reflection), a share of the particles is re-seeded on the measured line,
  at the believed ranges, mostly on the believed side (a *sensor reset*).

Systematic resampling with a small range-proportional jitter keeps the effective sample
size above half.

Guaranteed: weights stay normalised and finite (a belief that lost all its weight starts
again uniform); randomness comes only from the generator given. Not guaranteed: a
calibrated belief. The noise figures are the prototype's tuned values, not measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm.arrays import wrap_angle
from swarm.errors import UsageError

__all__ = ["BearingFilter", "Belief", "FilterNoise"]

Array = npt.NDArray[np.float64]


def _wrap_half(a: Array) -> Array:
    return np.asarray((a + np.pi / 2) % np.pi - np.pi / 2, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class FilterNoise:
    """The filter's size and motion noise (see the module docstring)."""

    particles: int = 3000
    range_min_m: float = 0.12
    range_max_m: float = 8.0
    heading_sd_rad_per_sqrt_m: float = 0.06
    turn_sd_rad_per_sqrt_rad: float = 0.06
    speed_sd_fraction: float = 0.02
    turn_sd_fraction: float = 0.015
    outlier_share: float = 0.005
    body_radius_m: float = 0.1
    reset_below: float = 0.02
    reset_share: float = 0.2

    def __post_init__(self) -> None:
        if not (isinstance(self.particles, int) and self.particles >= 10):
            raise UsageError(f"FilterNoise.particles must be an integer >= 10: {self.particles}")
        if not 0 < self.range_min_m < self.range_max_m:
            raise UsageError("FilterNoise needs 0 < range_min_m < range_max_m")
        for name in ("outlier_share", "reset_below", "reset_share"):
            if not 0 <= getattr(self, name) < 1:
                raise UsageError(f"FilterNoise.{name} must be within [0, 1)")
        for name in (
            "heading_sd_rad_per_sqrt_m",
            "turn_sd_rad_per_sqrt_rad",
            "speed_sd_fraction",
            "turn_sd_fraction",
            "body_radius_m",
        ):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise UsageError(f"FilterNoise.{name} must be finite and >= 0")


@dataclass(frozen=True, slots=True)
class Belief:
    """A summary of the belief (body frame; the dominant side only, but ``minority``)."""

    x_m: float
    y_m: float
    """The weighted mean of the particles on the dominant side."""
    minority: float
    """The weight on the other side of the walker (the mod-pi ambiguity not yet resolved)."""
    error90_m: float
    """90 % of the dominant side's weight lies within this distance of the mean."""
    range_median_m: float
    range10_m: float
    range90_m: float
    """Quantiles of the particles' range (dominant side)."""
    effective_size: float

    @property
    def range_m(self) -> float:
        return math.hypot(self.x_m, self.y_m)

    @property
    def bearing_rad(self) -> float:
        return math.atan2(self.y_m, self.x_m)


class BearingFilter:
    """See the module docstring."""

    def __init__(self, rng: np.random.Generator, noise: FilterNoise | None = None) -> None:
        self.rng = rng
        self.noise = noise if noise is not None else FilterNoise()
        self.n = self.noise.particles
        self.p: Array = np.zeros((0, 2))
        self.w: Array = np.zeros(0)
        self.resets = 0

    @property
    def ready(self) -> bool:
        """True once a first bearing has seeded it."""
        return len(self.w) > 0

    def _seed(self, beta: float, sigma: float) -> None:
        rng, nz = self.rng, self.noise
        b = beta + sigma * rng.standard_normal(self.n) + np.pi * (rng.random(self.n) < 0.5)
        r = np.exp(rng.uniform(math.log(nz.range_min_m), math.log(nz.range_max_m), self.n))
        self.p = np.column_stack([r * np.cos(b), r * np.sin(b)])
        self.w = np.full(self.n, 1.0 / self.n)

    # Motion.

    def move(
        self,
        dx: float,
        dy: float,
        dth: float,
        *,
        extra_turn_sd_rad: float = 0.0,
        extra_along_sd_m: float = 0.0,
    ) -> None:
        """The walker moved by (dx, dy) in its old body frame and turned by ``dth``."""
        if not self.ready:
            return
        rng, nz, n = self.rng, self.noise, self.n
        ds = math.hypot(dx, dy)
        steps = max(1, math.ceil(max(ds / 0.1, abs(dth) / 0.5)))
        s_scale = 1.0 + nz.speed_sd_fraction * rng.standard_normal(n)
        if ds > 0 and extra_along_sd_m > 0:
            s_scale = s_scale + extra_along_sd_m / ds * rng.standard_normal(n)
        t_scale = 1.0 + nz.turn_sd_fraction * rng.standard_normal(n)
        turn0 = extra_turn_sd_rad * rng.standard_normal(n) if extra_turn_sd_rad > 0 else 0.0
        sub_d = ds / steps
        base_dir = math.atan2(dy, dx) if ds > 0 else 0.0
        heading = 0.0
        for k in range(steps):
            a = dth / steps * t_scale + (turn0 if k == steps - 1 else 0.0)
            sd = math.sqrt(
                nz.heading_sd_rad_per_sqrt_m**2 * sub_d
                + nz.turn_sd_rad_per_sqrt_rad**2 * abs(dth / steps)
            )
            a = a + sd * rng.standard_normal(n)
            rel = base_dir - heading
            s = sub_d * s_scale
            x = self.p[:, 0] - s * math.cos(rel)
            y = self.p[:, 1] - s * math.sin(rel)
            c, sn = np.cos(-a), np.sin(-a)
            self.p = np.column_stack([c * x - sn * y, sn * x + c * y])
            heading += dth / steps
            if sub_d > 0.0:
                d = np.hypot(self.p[:, 0], self.p[:, 1])
                self.w = self.w * np.where(d < nz.body_radius_m, 1e-3, 1.0)
        self._normalise()

    # Measurement.

    def bearing(self, beta: float, sigma: float) -> float:
        """An axis measurement (body frame, modulo pi); the belief's mean likelihood of it."""
        if not (math.isfinite(beta) and math.isfinite(sigma) and sigma > 0):
            raise UsageError(f"a bearing needs a finite angle and sigma > 0, got {beta}, {sigma}")
        if not self.ready:
            self._seed(beta, sigma)
            return 1.0
        like = self._likelihood(beta, sigma)
        mean = float(np.sum(self.w * like))
        if mean < self.noise.reset_below:
            self._sensor_reset(beta, sigma)
            like = self._likelihood(beta, sigma)
        self.w = self.w * like
        self._normalise()
        self._resample_if_needed()
        return mean

    def _likelihood(self, beta: float, sigma: float) -> Array:
        e = _wrap_half(np.arctan2(self.p[:, 1], self.p[:, 0]) - beta)
        out = self.noise.outlier_share
        return np.asarray((1 - out) * np.exp(-0.5 * (e / sigma) ** 2) + out, dtype=np.float64)

    def _sensor_reset(self, beta: float, sigma: float) -> None:
        rng, nz = self.rng, self.noise
        k = int(nz.reset_share * self.n)
        idx = rng.choice(self.n, size=k, replace=False)
        r = np.hypot(self.p[:, 0], self.p[:, 1])
        rr = rng.choice(r, size=k, p=self.w) * np.exp(0.4 * rng.standard_normal(k))
        rr = np.clip(rr, nz.range_min_m, nz.range_max_m)
        mb = math.atan2(float(np.sum(self.w * self.p[:, 1])), float(np.sum(self.w * self.p[:, 0])))
        side = beta if abs(wrap_angle(np.array([beta - mb]))[0]) < np.pi / 2 else beta + np.pi
        bb = side + sigma * rng.standard_normal(k) + np.pi * (rng.random(k) < 0.1)
        self.p[idx] = np.column_stack([rr * np.cos(bb), rr * np.sin(bb)])
        self.w[idx] = np.median(self.w)
        self._normalise()
        self.resets += 1

    def _normalise(self) -> None:
        total = float(self.w.sum())
        if not math.isfinite(total) or total <= 0:
            self.w = np.full(self.n, 1.0 / self.n)
        else:
            self.w = self.w / total

    def effective_size(self) -> float:
        return float(1.0 / np.sum(self.w**2))

    def _resample_if_needed(self, share: float = 0.5) -> None:
        if self.effective_size() >= share * self.n:
            return
        u = (self.rng.random() + np.arange(self.n)) / self.n
        idx = np.minimum(np.searchsorted(np.cumsum(self.w), u), self.n - 1)
        p = self.p[idx]
        r = np.hypot(p[:, 0], p[:, 1])
        self.p = p + (0.004 + 0.01 * r)[:, None] * self.rng.standard_normal((self.n, 2))
        self.w = np.full(self.n, 1.0 / self.n)

    # Questions.

    def belief(self) -> Belief:
        """The summary of the belief (needs :attr:`ready`)."""
        if not self.ready:
            raise UsageError("a bearing filter has no belief before its first bearing")
        p, w = self.p, self.w
        b = np.arctan2(p[:, 1], p[:, 0])
        r = np.hypot(p[:, 0], p[:, 1])
        cm = float(np.angle(np.sum(w * np.exp(1j * b))))
        same = np.abs(wrap_angle(b - cm)) < np.pi / 2
        ws = w * same
        ws = ws / ws.sum() if ws.sum() > 0 else w
        mean = (ws[:, None] * p).sum(axis=0)
        err = np.hypot(p[:, 0] - mean[0], p[:, 1] - mean[1])
        return Belief(
            x_m=float(mean[0]),
            y_m=float(mean[1]),
            minority=float(np.sum(w[~same])),
            error90_m=_quantile(err, ws, 0.9),
            range_median_m=_quantile(r, ws, 0.5),
            range10_m=_quantile(r, ws, 0.1),
            range90_m=_quantile(r, ws, 0.9),
            effective_size=self.effective_size(),
        )

    def prob_hit(self, x_m: float, y_m: float, clearance_m: float) -> float:
        """The weight of targets that a straight leg from here to (x_m, y_m) would pass
        within ``clearance_m`` of (centres), counting only legs that bring the walker
        nearer than it is now."""
        length2 = x_m * x_m + y_m * y_m
        if length2 <= 0:
            return 0.0
        t = np.clip((self.p[:, 0] * x_m + self.p[:, 1] * y_m) / length2, 0.0, 1.0)
        d = np.hypot(self.p[:, 0] - t * x_m, self.p[:, 1] - t * y_m)
        r_now = np.hypot(self.p[:, 0], self.p[:, 1])
        return float(np.sum(self.w * (d < np.minimum(clearance_m, r_now - 0.01))))

    def prob_range(self, low_m: float, high_m: float) -> float:
        """The weight of targets between ``low_m`` and ``high_m`` away."""
        r = np.hypot(self.p[:, 0], self.p[:, 1])
        return float(np.sum(self.w * ((r >= low_m) & (r <= high_m))))


def _quantile(values: Array, weights: Array, q: float) -> float:
    order = np.argsort(values)
    cw = np.cumsum(weights[order])
    return float(values[order][min(int(np.searchsorted(cw, q)), len(values) - 1)])
