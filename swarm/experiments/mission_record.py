"""What a simulated mission leaves behind: the record its summary, pictures and log are made from.

A :class:`MissionRecord` is filled while :mod:`swarm.experiments.mission` runs a mission
and is read only afterwards. It holds two kinds of facts, kept apart:

- **what the bots did and heard** (their state changes, every frame's RSSI as each bot's
  radio reported it, every motor command they sent, the battery reports their motors gave
  them), exactly what a log of a real run would hold;
- **the judge's ground truth** (the world's poses every ``trace_period_s``, the scene, the
  channel), which no bot can read.

Times are seconds since the mission started (the world's clock at the start is
``clock_offset_s``). Guaranteed: every list is in time order. Not guaranteed: that the
trace has a sample at the very end (the summary takes the final poses separately).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarm.sim.channel import Channel
from swarm.sim.scene import Scene

__all__ = [
    "BatteryReport",
    "MissionRecord",
    "MotorCommandSent",
    "Reading",
    "StateChange",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class StateChange:
    """Bot ``bot``'s machine ``machine`` moved from ``source`` to ``dest`` on ``trigger``."""

    time_s: float
    bot: str
    machine: str
    source: str
    dest: str
    trigger: str


@dataclass(frozen=True, slots=True)
class Reading:
    """Bot ``bot`` received a frame from address ``sender`` at ``rssi_dbm``."""

    time_s: float
    bot: str
    sender: int
    rssi_dbm: float


@dataclass(frozen=True, slots=True)
class MotorCommandSent:
    """Bot ``bot`` sent wheel duties (a ``base_cmd``)."""

    time_s: float
    bot: str
    left: float
    right: float


@dataclass(frozen=True, slots=True)
class BatteryReport:
    """Bot ``bot``'s motor board reported its battery (a ``carrier_state``)."""

    time_s: float
    bot: str
    voltage_v: float


@dataclass(slots=True)
class MissionRecord:
    """A mission's record; see the module docstring."""

    scene: Scene
    channel: Channel
    radio_channel: int
    """The XBee channel the bots ran on (the static field depends on it)."""
    names: tuple[str, ...]
    """The robots' names in the scene, in the world's order (the trace's columns)."""
    addresses: tuple[int, ...]
    """Each robot's bot address, in the same order."""
    anchor: str
    base_m: tuple[float, float]
    clock_offset_s: float = 0.0
    trace_times_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    """(T,) times of the ground-truth samples."""
    trace_positions_m: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """(T, N, 2) true positions."""
    trace_headings_rad: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    """(T, N) true headings."""
    final_positions_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    final_headings_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    states: list[StateChange] = field(default_factory=list)
    readings: list[Reading] = field(default_factory=list)
    motor_commands: list[MotorCommandSent] = field(default_factory=list)
    battery: list[BatteryReport] = field(default_factory=list)
    end_s: float = 0.0
    """How long the mission ran."""

    def label(self, address: int) -> str:
        """The robot name of bot ``address``."""
        return self.names[self.addresses.index(address)]
