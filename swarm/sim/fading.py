"""Temporal fading: one smooth complex Gauss–Markov process per link and radio channel.

Theory of operation. People and objects moving in the room add a time-varying scattered
wave ``Z(t)`` to the static field of a link. ``Z`` is a complex Gaussian process with
``E|Z|² = 1`` whose real and imaginary parts are independent Matérn-3/2 processes with
time scale ``ℓ``: correlation ``(1 + √3·Δt/ℓ)·exp(−√3·Δt/ℓ)``. A Matérn-3/2 process is
the smoothest Gauss–Markov process with a two-number state (value and slope), so it can
be advanced *exactly* over any gap Δt: :func:`matern32_transition` gives the transition
matrix Φ(Δt) and the Cholesky factor of the innovation covariance Q(Δt). (An
Ornstein–Uhlenbeck process has the same property, but its paths are rough: at the
real data's lag-1 correlation it changes the whole-dBm reading far too often; see
docs/channel.md.)

State is kept per unordered pair of bots and per XBee channel, created on first use
from the stationary distribution and advanced lazily, only when that link is sampled.
So beacons may arrive at arbitrary, irregular times, and the statistics do not depend on
how often a link is sampled.

Guaranteed: the same construction seed and the same sequence of calls give the same
values; ``sample`` for a link at ``t`` never changes what the fields of
:mod:`swarm.sim.fields` return. The process is reciprocal: A→B and B→A share it.
Not guaranteed: values for a call sequence other than the one made (sampling a link in
between changes the random draws, not the statistics). Time must not go backwards for a
link: that is a :class:`~swarm.errors.ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm.errors import ConfigError

__all__ = ["TemporalScatter", "matern32_transition"]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
IntArray = npt.NDArray[np.intp]


def matern32_transition(
    dt_s: npt.ArrayLike, time_scale_s: float, variance: float
) -> tuple[FloatArray, FloatArray]:
    """Exact transition of a Matérn-3/2 process over gaps ``dt_s`` (shape ``(...)``).

    Returns ``(phi, chol)``, each of shape ``(..., 2, 2)``: the state ``[x, x']`` moves
    to ``phi @ state + chol @ w`` with ``w`` standard normal. ``chol`` is the lower
    Cholesky factor of ``Q = P∞ − Φ·P∞·Φᵀ``, ``P∞ = diag(σ², λ²σ²)``, ``λ = √3/ℓ``.
    """
    dt = np.asarray(dt_s, dtype=np.float64)
    lam = np.sqrt(3.0) / time_scale_s
    e = np.exp(-lam * dt)
    ld = lam * dt
    phi = np.empty((*dt.shape, 2, 2))
    phi[..., 0, 0] = e * (1.0 + ld)
    phi[..., 0, 1] = e * dt
    phi[..., 1, 0] = -e * lam * lam * dt
    phi[..., 1, 1] = e * (1.0 - ld)
    e2 = e * e
    q11 = variance * (1.0 - e2 * ((1.0 + ld) ** 2 + ld * ld))
    q12 = 2.0 * variance * lam * ld * ld * e2
    q22 = variance * lam * lam * (1.0 - e2 * (ld * ld + (1.0 - ld) ** 2))
    c11 = np.sqrt(np.maximum(q11, 0.0))
    safe = np.where(c11 > 0.0, c11, 1.0)
    c21 = np.where(c11 > 0.0, q12 / safe, 0.0)
    c22 = np.sqrt(np.maximum(q22 - c21 * c21, 0.0))
    chol = np.zeros((*dt.shape, 2, 2))
    chol[..., 0, 0] = c11
    chol[..., 1, 0] = c21
    chol[..., 1, 1] = c22
    return phi, chol


@dataclass(slots=True)
class _LinkStates:
    """Per-pair state of one radio channel, indexed ``[low id, high id]``."""

    time_s: FloatArray
    value: ComplexArray
    slope: ComplexArray


class TemporalScatter:
    """The scattered wave ``Z(t)`` of every link, per XBee channel, advanced lazily."""

    _VARIANCE = 0.5  # per real component, so that E|Z|² = 1

    def __init__(self, n_bots: int, time_scale_s: float, rng: np.random.Generator) -> None:
        self._n = n_bots
        self._time_scale_s = time_scale_s
        self._rng = rng
        self._channels: dict[int, _LinkStates] = {}

    def _states(self, radio_channel: int) -> _LinkStates:
        states = self._channels.get(radio_channel)
        if states is None:
            shape = (self._n, self._n)
            states = _LinkStates(
                time_s=np.full(shape, np.nan),
                value=np.zeros(shape, dtype=np.complex128),
                slope=np.zeros(shape, dtype=np.complex128),
            )
            self._channels[radio_channel] = states
        return states

    def _normal(self, n: int) -> ComplexArray:
        return np.asarray(
            self._rng.standard_normal(n) + 1j * self._rng.standard_normal(n),
            dtype=np.complex128,
        )

    def sample(self, now_s: float, a: int, others: IntArray, radio_channel: int) -> ComplexArray:
        """``Z(now_s)`` of the links ``(a, others[i])`` on ``radio_channel``."""
        st = self._states(radio_channel)
        lo, hi = np.minimum(a, others), np.maximum(a, others)
        last = st.time_s[lo, hi]
        fresh = np.isnan(last)
        dt = np.where(fresh, 0.0, now_s - np.where(fresh, now_s, last))
        if np.any(dt < 0.0):
            raise ConfigError(f"time went backwards for a link of bot {a} (now {now_s} s)")
        n = others.shape[0]
        sd = np.sqrt(self._VARIANCE)
        lam = np.sqrt(3.0) / self._time_scale_s
        x = np.where(fresh, sd * self._normal(n), st.value[lo, hi])
        v = np.where(fresh, sd * lam * self._normal(n), st.slope[lo, hi])
        phi, chol = matern32_transition(dt, self._time_scale_s, self._VARIANCE)
        w1, w2 = self._normal(n), self._normal(n)
        x_new = phi[:, 0, 0] * x + phi[:, 0, 1] * v + chol[:, 0, 0] * w1
        v_new = phi[:, 1, 0] * x + phi[:, 1, 1] * v + chol[:, 1, 0] * w1 + chol[:, 1, 1] * w2
        st.time_s[lo, hi] = now_s
        st.value[lo, hi] = x_new
        st.slope[lo, hi] = v_new
        return np.asarray(x_new, dtype=np.complex128)
