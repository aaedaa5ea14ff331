"""The emulated ``zumy_lcm_node`` over ``memq://``, served from a virtual-time loop: it
applies each ``base_cmd`` to its own robot at the loop's time, reports the battery every
0.5 s, and has no watchdog."""

from __future__ import annotations

import asyncio
from typing import Any

import lcm
import pytest

from swarm.actors import vtime
from swarm.lcm_motor_port import LcmMotorPort
from swarm.lcmtypes.fearing import carrier_state
from swarm.sim.simworld import Fidelity, SimWorld
from swarm.sim.zumy_node import ZumyNode, serve_nodes


async def _scenario() -> dict[str, Any]:
    sim = SimWorld(seed=3, fidelity=Fidelity.FRAMES)
    lc = lcm.LCM("memq://")
    heard: list[tuple[str, bytes]] = []
    nodes = [
        ZumyNode(lc, sim.world, n, before_command=sim.sync, tap=lambda c, d: heard.append((c, d)))
        for n in sim.names[:2]
    ]
    reports: list[float] = []
    lc.subscribe(
        "01/carrier_state", lambda c, d: reports.append(carrier_state.decode(d).battery_voltage)
    )
    port = LcmMotorPort(lc, "01", url="memq://")
    result: dict[str, Any] = {}
    async with asyncio.TaskGroup() as tg:
        world = tg.create_task(sim.run())
        served = tg.create_task(serve_nodes(lc, nodes))
        await asyncio.sleep(1.0)
        start = sim.truth.pose("01")
        await port.set_pwm(0.4, 0.4)
        await asyncio.sleep(0.05)
        result["applied_at_s"] = sim.world.now_s
        result["commands"] = [node.commands for node in nodes]
        await asyncio.sleep(20.0)  # no watchdog: still driving 20 s later
        result["wheels"] = [tuple(float(w) for w in row) for row in sim.truth.wheel_commands()[:2]]
        end = sim.truth.pose("01")
        result["moved_m"] = ((end.x_m - start.x_m) ** 2 + (end.y_m - start.y_m) ** 2) ** 0.5
        result["other_moved"] = bool(sim.truth.moving()[1])
        result["now_s"] = sim.sync()
        result["voltage"] = port.battery_voltage()
        served.cancel()
        world.cancel()
    result["reports"] = reports
    result["heard"] = [c for c, _ in heard]
    return result


def test_the_node_applies_duties_reports_at_2_hz_and_has_no_watchdog() -> None:
    result = vtime.run(_scenario(), io_wait_s=0.001)
    assert result["commands"] == [1, 0]
    assert result["wheels"][0] == pytest.approx((0.4, 0.4), abs=1e-6)
    assert result["wheels"][1] == (0.0, 0.0)
    assert not result["other_moved"]
    assert result["moved_m"] > 0.5
    # 21.05 s served: a report at 0, 0.5, ... 21.0 s, from node 01 alone on its channel
    assert len(result["reports"]) == 43
    assert len(set(result["reports"])) > 10
    assert result["voltage"] == pytest.approx(result["reports"][-1])
    assert result["heard"].count("01/base_cmd") == 1
    assert result["heard"].count("02/carrier_state") == 43
