"""The emulated ``zumy_lcm_node``: a simulated robot's motor board, over LCM.

On a Zumy, ``zumy_lcm_node`` applies every ``fearing.base_cmd`` it hears on
``<id>/base_cmd`` to the wheels and publishes the battery as ``fearing.carrier_state`` on
``<id>/carrier_state`` at 2 Hz (docs/hardware.md §2.2). :class:`ZumyNode` does the same for
one robot of a :class:`~swarm.sim.world.World`, and :func:`serve_nodes` serves any number
of them on one LCM instance from the asyncio loop (``loop.add_reader`` on ``lc.fileno()``,
as :mod:`swarm.lcm_motor_port` does).

Guaranteed:

- **No watchdog**, faithfully: a node keeps running the last command it heard for ever.
  (That is why ``python -m swarm motor-guard`` exists.)
- A command takes effect at the loop's time: ``before_command`` (for a
  :class:`~swarm.sim.simworld.SimWorld`, its ``sync``) brings the world up to date first.
- The duties are float32 as on the wire; a command that does not decode, or whose duties
  are not finite within -1..1, is ignored and counted in :attr:`ZumyNode.bad_messages`
  (the robot's motor board would not run it either).
- The voltage published is the robot's own last battery report (the world's low-pass
  filtered reading), or its terminal voltage before the first report.
- A publication that fails is a :class:`~swarm.errors.LinkError` naming the channel.
- ``tap(channel, data)`` sees every command heard and every state published, as sent.

Not guaranteed: the node's ``header.time`` is the wall clock (as on a robot), not the
world's; 2 Hz is kept by the loop's sleep, so reports drift with the loop's load.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import lcm

from swarm.errors import LinkError
from swarm.lcm_io import decode_duties, handle_pending
from swarm.lcmtypes import new_message
from swarm.lcmtypes.fearing import carrier_state, header
from swarm.sim.world import World

__all__ = ["REPORT_PERIOD_S", "Tap", "ZumyNode", "serve_nodes"]

REPORT_PERIOD_S = 0.5
"""``carrier_state`` every 0.5 s: the node's 2 Hz."""

Tap = Callable[[str, bytes], None]
"""Sees an LCM message the node heard or published: (channel, encoded message)."""


class ZumyNode:
    """One robot's ``zumy_lcm_node`` on ``lc``; see the module docstring."""

    def __init__(
        self,
        lc: lcm.LCM,
        world: World,
        robot: str,
        *,
        before_command: Callable[[], object] | None = None,
        tap: Tap | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self._lc = lc
        self._world = world
        self._actuator = world.actuator(robot)
        self._index = world.names.index(robot)
        self._robot = robot
        self._before_command = before_command
        self._tap = tap
        self._clock = clock
        self._seq = 0
        self.commands = 0
        """Commands applied."""
        self.bad_messages = 0
        """Commands ignored: undecodable, or duties not finite within -1..1."""
        self.last_duties: tuple[float, float] = (0.0, 0.0)
        self._subscription = lc.subscribe(f"{robot}/base_cmd", self._on_command)

    @property
    def robot(self) -> str:
        return self._robot

    def close(self) -> None:
        """Stop listening (the wheels keep their last duties)."""
        self._lc.unsubscribe(self._subscription)

    def voltage(self) -> float:
        """The voltage the next report carries."""
        reported = self._actuator.reported_voltage()
        if reported is not None:
            return reported
        return float(self._world.truth.battery_voltages()[self._index])

    def report(self) -> None:
        """Publish one ``carrier_state``."""
        msg: Any = new_message(carrier_state)
        msg.header = new_message(header)
        msg.header.seq = self._seq
        msg.header.time = self._clock()
        msg.battery_voltage = self.voltage()
        data: bytes = msg.encode()
        channel = f"{self._robot}/carrier_state"
        try:
            self._lc.publish(channel, data)
        except OSError as exc:
            raise LinkError(f"cannot publish {channel}: {exc}") from exc
        self._seq = (self._seq + 1) % 2**31
        if self._tap is not None:
            self._tap(channel, data)

    def _on_command(self, channel: str, data: bytes) -> None:
        duties = decode_duties(data)
        if duties is None:
            self.bad_messages += 1
            return
        left, right = duties
        if not all(math.isfinite(d) and -1.0 <= d <= 1.0 for d in (left, right)):
            self.bad_messages += 1
            return
        if self._tap is not None:
            self._tap(channel, data)
        if self._before_command is not None:
            self._before_command()
        self._actuator.command(left, right)
        self.last_duties = (left, right)
        self.commands += 1


async def serve_nodes(
    lc: lcm.LCM, nodes: Sequence[ZumyNode], period_s: float = REPORT_PERIOD_S
) -> None:
    """Serve ``nodes`` from the running loop until cancelled: commands as they arrive, a
    ``carrier_state`` from each every ``period_s``."""
    loop = asyncio.get_running_loop()
    loop.add_reader(lc.fileno(), handle_pending, lc)
    try:
        while True:
            for node in nodes:
                node.report()
            await asyncio.sleep(period_s)
    finally:
        loop.remove_reader(lc.fileno())
