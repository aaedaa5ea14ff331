"""Run inside a fresh network namespace (see tests/test_lcm_motor_port.py): the LCM motor
port over real UDP multicast on ``lo``, against a stand-in node on a second LCM instance.

Prints one JSON line: what the node heard and what the port read back.
"""

from __future__ import annotations

import asyncio
import json

import lcm

from swarm.lcm_motor_port import LcmMotorPort
from swarm.lcmtypes.fearing import base_cmd, carrier_state, header

URL = "udpm://239.255.76.67:7667?ttl=0"


async def main() -> None:
    node = lcm.LCM(URL)
    heard: list[tuple[float, float]] = []
    node.subscribe("01/base_cmd", lambda c, d: heard.append(_duties(d)))
    port = LcmMotorPort.open(URL, "01")
    await port.set_pwm(0.25, -0.25)
    for _ in range(50):
        node.handle_timeout(20)
        if heard:
            break
    state = carrier_state()
    state.header = header()
    state.battery_voltage = 7.5
    node.publish("01/carrier_state", state.encode())
    for _ in range(50):
        if port.battery_voltage() is not None:
            break
        await asyncio.sleep(0.02)
    await port.close()
    for _ in range(50):
        node.handle_timeout(20)
        if len(heard) >= 2:
            break
    print(json.dumps({"heard": heard, "voltage": port.battery_voltage()}))


def _duties(data: bytes) -> tuple[float, float]:
    msg = base_cmd.decode(data)
    return (round(float(msg.left_cmd), 4), round(float(msg.right_cmd), 4))


if __name__ == "__main__":
    asyncio.run(main())
