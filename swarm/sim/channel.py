"""The simulated 2.4 GHz RSSI channel between XBee Series 1 radios on Zumy robots.

Theory of operation. The power a receiver ``b`` sees from a transmitter ``a`` is, in dB,

    P = P_tx + G_a + G_b + mean(d) + S(a, b) + 20·log10|√(1−β)·h(a, b, f) + √β·Z_ab,f(t)|
        + noise,

- ``mean(d)``: two-ray ground reflection (default) or log-distance
  (:mod:`swarm.sim.pathloss`); ``G``: each antenna's gain toward the other, which
  depends on the robot's heading; ``P_tx`` follows the XBee ``PL`` setting.
- ``S``: spatially correlated log-normal shadowing (Gudmundson).
- ``h``: the static standing-wave field, Rician with factor K: a line-of-sight wave
  plus a diffuse plane-wave field (:mod:`swarm.sim.fields`). It decorrelates within
  λ/2 ≈ 6 cm and is nearly independent between XBee channels 25 MHz apart.
- ``Z``: the scattered wave of moving people and objects, a smooth complex process per
  link and channel (:mod:`swarm.sim.fading`), sampled lazily at any time. ``β`` is its
  share of the power, a log-normal spatial field (some places are busier than others).
  Where the static field sits in a destructive node, ``Z`` dominates: readings swing
  and occasionally fall 10–20 dB for a few readings, as in the real data.
- noise: a small white measurement error, plus a larger white jitter while either
  robot moves (antenna wobble).

The receiver then applies the XBee's behaviour: packets below ``sensitivity_dbm`` are
lost, the packet error rate rises smoothly above it, readings above
``saturation_knee_dbm`` are compressed (slope ``saturation_slope``) up to
``rssi_ceiling_dbm``, and every reading is a whole dBm.

Guaranteed: one seed fixes every static field and, with the same sequence of calls,
every reading. The static part is reciprocal (A→B equals B→A before noise). Every
parameter, its default and its source are in :class:`ChannelParams` and docs/channel.md.
Not guaranteed: agreement with any particular room. The defaults are calibrated
against 700 windows of real XBee readings (docs/channel.md) for *stationary* pairs; the
absolute level and the behaviour while moving are estimates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from swarm.arrays import BoolArray, FloatArray, IntArray
from swarm.errors import UsageError
from swarm.sim.fading import TemporalScatter
from swarm.sim.fields import MultipathField, ScalarField, ShadowingField
from swarm.sim.pathloss import (
    PathLossModel,
    antenna_gain_db,
    channel_frequency_hz,
    log_distance_dbm,
    two_ray_dbm,
)

__all__ = [
    "Channel",
    "ChannelParams",
    "Reception",
    "packet_error_rate",
    "reported_rssi_dbm",
    "stationary_windows",
]


@dataclass(frozen=True, slots=True)
class ChannelParams:
    """Every setting of the simulated channel; defaults and sources in docs/channel.md §3."""

    path_loss_model: PathLossModel = PathLossModel.TWO_RAY
    antenna_height_m: float = 0.10
    reflection_coefficient: float = -1.0
    path_loss_exponent: float = 3.0
    reference_distance_m: float = 1.0
    min_distance_m: float = 0.05
    antenna_gain_dbi: float = 0.0
    antenna_null_depth_db: float = 6.0
    shadowing_sigma_db: float = 3.0
    shadowing_corr_distance_m: float = 1.0
    rician_k_db: float = 6.0
    multipath_waves: int = 48
    delay_spread_s: float = 40e-9
    scatter_share_median: float = 0.3
    scatter_share_sigma_ln: float = 1.2
    scatter_share_max: float = 0.7
    scatter_corr_distance_m: float = 1.0
    scatter_time_scale_s: float = 6.0
    measurement_noise_db: float = 0.2
    moving_jitter_db: float = 2.0
    saturation_knee_dbm: float = -40.0
    saturation_slope: float = 0.5
    rssi_ceiling_dbm: float = -23.0
    sensitivity_dbm: float = -92.0
    per_midpoint_dbm: float = -90.5
    per_width_db: float = 0.7
    field_features: int = 64

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise UsageError(f"ChannelParams.{f.name} must be finite, not {value}")
        positive = (
            "antenna_height_m", "reference_distance_m", "min_distance_m",
            "shadowing_corr_distance_m", "delay_spread_s", "scatter_corr_distance_m",
            "scatter_time_scale_s", "per_width_db", "multipath_waves", "field_features",
            "scatter_share_median",
        )  # fmt: skip
        non_negative = (
            "antenna_null_depth_db", "shadowing_sigma_db", "scatter_share_sigma_ln",
            "measurement_noise_db", "moving_jitter_db", "saturation_slope",
        )  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise UsageError(f"ChannelParams.{name} must be > 0")
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise UsageError(f"ChannelParams.{name} must be >= 0")
        if not -1.0 <= self.reflection_coefficient <= 1.0:
            raise UsageError("ChannelParams.reflection_coefficient must be in [-1, 1]")
        if not self.scatter_share_median <= self.scatter_share_max < 1.0:
            raise UsageError("need 0 < scatter_share_median <= scatter_share_max < 1")
        if not self.sensitivity_dbm < self.saturation_knee_dbm <= self.rssi_ceiling_dbm:
            raise UsageError("need sensitivity_dbm < saturation_knee_dbm <= rssi_ceiling_dbm")

    @property
    def rician_k(self) -> float:
        """The Rician K factor as a power ratio."""
        return float(10.0 ** (self.rician_k_db / 10.0))


@dataclass(frozen=True, slots=True)
class Reception:
    """One transmission as every bot heard it (arrays indexed by bot id).

    ``rssi_dbm[i]`` is the whole-dBm reading bot ``i`` reports and is defined only where
    ``delivered[i]``; it is 0 elsewhere. ``power_dbm`` is the true received power
    before the receiver (NaN for the transmitter itself), for plots and tests.
    """

    rssi_dbm: IntArray
    delivered: BoolArray
    power_dbm: FloatArray


def packet_error_rate(power_dbm: npt.ArrayLike, params: ChannelParams) -> FloatArray:
    """Probability that a packet received at ``power_dbm`` is lost (1 below sensitivity)."""
    p = np.asarray(power_dbm, dtype=np.float64)
    z = np.minimum(np.maximum((p - params.per_midpoint_dbm) / params.per_width_db, -60.0), 60.0)
    per = 1.0 / (1.0 + np.exp(z))
    return np.asarray(np.where(p < params.sensitivity_dbm, 1.0, per), dtype=np.float64)


def reported_rssi_dbm(power_dbm: npt.ArrayLike, params: ChannelParams) -> IntArray:
    """The XBee's whole-dBm reading for ``power_dbm``: compressed above the knee, clipped."""
    p = np.asarray(power_dbm, dtype=np.float64)
    knee = params.saturation_knee_dbm
    compressed = np.where(p > knee, knee + params.saturation_slope * (p - knee), p)
    clipped = np.minimum(np.maximum(compressed, params.sensitivity_dbm), params.rssi_ceiling_dbm)
    return np.floor(clipped + 0.5).astype(np.int64)


@dataclass(frozen=True, slots=True)
class _StaticLinks:
    """The static part of one transmitter's links, for the geometry it was computed at."""

    geometry: bytes  # the positions and headings it holds for (their bytes)
    receivers: npt.NDArray[np.intp]
    pairs: npt.NDArray[np.intp]  # the links' temporal-scatter state index
    large_dbm: FloatArray  # at 0 dBm TX
    gain: npt.NDArray[np.complex128]  # static small-scale gain h
    sqrt_share: FloatArray  # √β, the scattered wave's amplitude share
    static_part: npt.NDArray[np.complex128]  # √(1−β)·h


def _child(root: np.random.SeedSequence, index: int) -> np.random.SeedSequence:
    """Child ``index`` of ``root``, without mutating ``root`` (unlike ``spawn``)."""
    return np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, index))


class Channel:
    """The radio medium's physics for ``n_bots`` bots (ids ``0..n_bots-1``).

    :meth:`receive` evaluates one transmission to every bot at once and keeps the
    per-link temporal state. :meth:`field_dbm` and :meth:`mean_dbm` evaluate the static
    field and the mean path loss at any positions, without touching that state.
    """

    def __init__(
        self,
        n_bots: int,
        params: ChannelParams | None = None,
        seed: int | np.random.SeedSequence = 0,
    ) -> None:
        if n_bots < 1:
            raise UsageError(f"a channel needs at least one bot, not {n_bots}")
        self._n = n_bots
        self._p = params if params is not None else ChannelParams()
        root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        s_shadow, s_multi, s_share, s_time, s_rx = (
            np.random.default_rng(_child(root, i)) for i in range(5)
        )
        p = self._p
        self._shadow = ShadowingField(
            s_shadow, p.shadowing_sigma_db, p.shadowing_corr_distance_m, p.field_features
        )
        self._multipath = MultipathField(s_multi, p.multipath_waves, p.delay_spread_s)
        self._share = ScalarField(s_share, p.scatter_corr_distance_m, p.field_features)
        self._scatter = TemporalScatter(n_bots, p.scatter_time_scale_s, s_time)
        self._rx_rng = s_rx
        self._cache: dict[tuple[int, int], _StaticLinks] = {}

    @property
    def params(self) -> ChannelParams:
        return self._p

    @property
    def n_bots(self) -> int:
        return self._n

    def mean_dbm(
        self, distance_m: npt.ArrayLike, radio_channel: int, tx_power_dbm: float = 0.0
    ) -> FloatArray:
        """Mean received power at ``distance_m`` by the path-loss law alone (boresight)."""
        p = self._p
        f = channel_frequency_hz(radio_channel)
        base = tx_power_dbm + 2.0 * p.antenna_gain_dbi
        if p.path_loss_model is PathLossModel.TWO_RAY:
            return two_ray_dbm(
                distance_m, f, tx_power_dbm=base, antenna_height_m=p.antenna_height_m,
                reflection_coefficient=p.reflection_coefficient, min_distance_m=p.min_distance_m,
            )  # fmt: skip
        return log_distance_dbm(
            distance_m, f, tx_power_dbm=base, exponent=p.path_loss_exponent,
            reference_distance_m=p.reference_distance_m, min_distance_m=p.min_distance_m,
        )  # fmt: skip

    def _static(
        self,
        a: FloatArray,
        heading_a: FloatArray,
        b: FloatArray,
        heading_b: FloatArray,
        radio_channel: int,
        tx_power_dbm: float,
        shadowing: bool = True,
    ) -> tuple[FloatArray, npt.NDArray[np.complex128]]:
        """Large-scale power (dBm) and static small-scale complex gain for links a→b."""
        p = self._p
        f = channel_frequency_hz(radio_channel)
        delta = b - a
        d = np.hypot(delta[..., 0], delta[..., 1])
        bearing = np.arctan2(delta[..., 1], delta[..., 0])
        nulls = p.antenna_null_depth_db
        gains = antenna_gain_db(bearing - heading_a, nulls) + antenna_gain_db(
            bearing + np.pi - heading_b, nulls
        )
        large = self.mean_dbm(d, radio_channel, tx_power_dbm) + gains
        if shadowing:
            large = large + self._shadow(a, b)
        k = p.rician_k
        los = np.exp(-2j * np.pi * f * d / 2.99792458e8)
        h = np.sqrt(k / (k + 1.0)) * los + np.sqrt(1.0 / (k + 1.0)) * self._multipath(a, b, f)
        return np.asarray(large, dtype=np.float64), h

    def field_dbm(
        self,
        tx_position_m: npt.ArrayLike,
        tx_heading_rad: npt.ArrayLike,
        rx_positions_m: npt.ArrayLike,
        radio_channel: int,
        tx_power_dbm: float = 0.0,
        *,
        rx_heading_rad: npt.ArrayLike | None = None,
        shadowing: bool = True,
        multipath: bool = True,
    ) -> FloatArray:
        """Static received power (dBm) at ``rx_positions_m`` (shape ``(..., 2)``).

        Mean path loss + antennas + shadowing + the standing-wave field ``|h|²``, without
        temporal scatter, noise or receiver effects. ``rx_heading_rad`` defaults to each
        receiver facing the transmitter. Result shape ``(...)``. Uses no randomness.
        ``tx_position_m`` and ``tx_heading_rad`` broadcast against the receivers, so one
        call may evaluate many links of many transmitters.
        """
        b = np.asarray(rx_positions_m, dtype=np.float64)
        a = np.broadcast_to(np.asarray(tx_position_m, dtype=np.float64), b.shape)
        delta = a - b
        if rx_heading_rad is None:
            heading_b = np.arctan2(delta[..., 1], delta[..., 0])
        else:
            heading_b = np.broadcast_to(np.asarray(rx_heading_rad, dtype=np.float64), b.shape[:-1])
        heading_a = np.broadcast_to(np.asarray(tx_heading_rad, dtype=np.float64), b.shape[:-1])
        large, h = self._static(a, heading_a, b, heading_b, radio_channel, tx_power_dbm, shadowing)
        if not multipath:
            return large
        return np.asarray(large + 20.0 * np.log10(np.abs(h) + 1e-12), dtype=np.float64)

    def _check(
        self, tx: int, positions: FloatArray, headings: FloatArray, moving: BoolArray
    ) -> None:
        n = self._n
        if not 0 <= tx < n:
            raise UsageError(f"transmitter id {tx} outside 0..{n - 1}")
        if positions.shape != (n, 2) or headings.shape != (n,) or moving.shape != (n,):
            raise UsageError(
                f"expected positions ({n}, 2), headings ({n},), moving ({n},); got "
                f"{positions.shape}, {headings.shape}, {moving.shape}"
            )

    def _static_links(
        self, tx: int, pos: FloatArray, head: FloatArray, radio_channel: int
    ) -> _StaticLinks:
        """The static part of tx's links, cached per (transmitter, channel).

        The entry is reused while no bot moves or turns: the static part is a pure
        function of the geometry, so the cache changes no result.
        """
        geometry = pos.tobytes() + head.tobytes()
        hit = self._cache.get((tx, radio_channel))
        if hit is not None and hit.geometry == geometry:
            return hit
        p = self._p
        rx = np.flatnonzero(np.arange(self._n) != tx)
        a = np.broadcast_to(pos[tx], (rx.size, 2))
        large, h = self._static(
            a, np.full(rx.size, head[tx]), pos[rx], head[rx], radio_channel, 0.0
        )
        share = self._share(0.5 * (a + pos[rx]))
        beta = np.minimum(
            p.scatter_share_median * np.exp(p.scatter_share_sigma_ln * share),
            p.scatter_share_max,
        )
        sqrt_beta = np.sqrt(beta)
        entry = _StaticLinks(
            geometry,
            rx,
            self._scatter.pair_index(tx, rx),
            large,
            h,
            sqrt_beta,
            np.sqrt(1.0 - sqrt_beta**2) * h,
        )
        self._cache[(tx, radio_channel)] = entry
        return entry

    def receive(
        self,
        now_s: float,
        tx: int,
        positions_m: npt.ArrayLike,
        headings_rad: npt.ArrayLike,
        moving: npt.ArrayLike,
        radio_channel: int,
        tx_power_dbm: float,
    ) -> Reception:
        """Evaluate one transmission by bot ``tx`` at ``now_s`` to every other bot.

        ``positions_m`` is ``(n_bots, 2)`` in metres, ``headings_rad`` ``(n_bots,)``
        (counter-clockwise from +x), ``moving`` ``(n_bots,)`` booleans. ``now_s`` must
        not go backwards for any link. The transmitter never receives itself.
        """
        pos = np.asarray(positions_m, dtype=np.float64)
        head = np.asarray(headings_rad, dtype=np.float64)
        mov = np.asarray(moving, dtype=np.bool_)
        self._check(tx, pos, head, mov)
        p = self._p
        links = self._static_links(tx, pos, head, radio_channel)
        rx = links.receivers
        m = rx.size
        z = self._scatter.sample(now_s, tx, rx, radio_channel, links.pairs)
        amplitude = np.abs(links.static_part + links.sqrt_share * z)
        rng = self._rx_rng
        normals = rng.standard_normal(2 * m)  # measurement noise, then motion jitter
        noise_db = p.measurement_noise_db * normals[:m]
        if np.count_nonzero(mov):  # (adding still links' zero jitter would change nothing)
            shaken = mov[rx] | mov[tx]
            noise_db += np.where(shaken, p.moving_jitter_db, 0.0) * normals[m:]
        power = tx_power_dbm + links.large_dbm + 20.0 * np.log10(amplitude + 1e-12) + noise_db
        ok = rng.random(m) >= packet_error_rate(power, p)
        rssi = np.zeros(self._n, dtype=np.int64)
        delivered = np.zeros(self._n, dtype=np.bool_)
        power_all = np.full(self._n, np.nan)
        rssi[rx] = np.where(ok, reported_rssi_dbm(power, p), 0)
        delivered[rx] = ok
        power_all[rx] = power
        return Reception(rssi_dbm=rssi, delivered=delivered, power_dbm=power_all)


def stationary_windows(
    n_windows: int,
    *,
    seed: int,
    params: ChannelParams | None = None,
    distance_range_m: tuple[float, float] = (1.0, 3.0),
    readings: int = 30,
    period_s: float = 0.3,
    receivers_per_scene: int = 20,
    radio_channel: int = 0x0E,
) -> IntArray:
    """Windows of ``readings`` delivered readings from stationary pairs (the calibration scene).

    Each scene is an independent channel with one transmitter at the origin and
    ``receivers_per_scene`` receivers at uniform random distances in
    ``distance_range_m``, random bearings and random headings. Every bot stays put; the
    transmitter sends every ``period_s`` and each receiver keeps its first ``readings``
    delivered readings, like the real recordings. Returns ``(n_windows, readings)``.
    """
    root = np.random.SeedSequence(seed)
    out: list[IntArray] = []
    scene = 0
    max_scenes = 4 * (n_windows // receivers_per_scene + 1)
    while len(out) < n_windows:
        if scene >= max_scenes:
            raise UsageError(f"only {len(out)} complete windows in {scene} scenes: out of range?")
        scene_seed = _child(root, scene)
        scene += 1
        rng = np.random.default_rng(_child(scene_seed, 1000))
        n = receivers_per_scene + 1
        dist = rng.uniform(*distance_range_m, receivers_per_scene)
        bearing = rng.uniform(0.0, 2.0 * np.pi, receivers_per_scene)
        pos = np.zeros((n, 2))
        pos[1:] = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], axis=1)
        head = rng.uniform(0.0, 2.0 * np.pi, n)
        still = np.zeros(n, dtype=np.bool_)
        channel = Channel(n, params, scene_seed)
        got: list[list[int]] = [[] for _ in range(n)]
        for step in range(4 * readings):
            rec = channel.receive(step * period_s, 0, pos, head, still, radio_channel, 0.0)
            for i in np.flatnonzero(rec.delivered):
                if len(got[i]) < readings:
                    got[i].append(int(rec.rssi_dbm[i]))
            if all(len(g) == readings for g in got[1:]):
                break
        out.extend(np.asarray(g, dtype=np.int64) for g in got[1:] if len(g) == readings)
    return np.stack(out[:n_windows])
