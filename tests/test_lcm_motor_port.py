"""The LCM motor port beyond the shared contract: its wire messages, its errors, its loop hook.

Everything runs on ``memq://`` (in process); no multicast is sent.
"""

from __future__ import annotations

import asyncio
import re

import lcm
import pytest

from swarm.errors import LinkError
from swarm.lcm_motor_port import LcmMotorPort
from swarm.lcmtypes.fearing import base_cmd, carrier_state, header


def test_a_url_lcm_cannot_open_is_a_link_error_naming_it() -> None:
    with pytest.raises(LinkError, match=re.escape("udpm://300.1.1.1:7667")):
        LcmMotorPort.open("udpm://300.1.1.1:7667", "01")


@pytest.mark.asyncio
async def test_commands_carry_a_rising_seq_and_the_send_time() -> None:
    lc = lcm.LCM("memq://")
    heard: list[base_cmd] = []
    lc.subscribe("07/base_cmd", lambda channel, data: heard.append(base_cmd.decode(data)))
    times = iter([10.0, 10.5, 11.0])
    port = LcmMotorPort(lc, "07", clock=lambda: next(times))
    await port.set_pwm(0.3, -0.1)
    await port.set_pwm(0.3, -0.1)
    await port.close()
    port.handle_pending()
    assert [m.header.seq for m in heard] == [0, 1, 2]
    assert [m.header.time for m in heard] == [10.0, 10.5, 11.0]
    assert (heard[-1].left_cmd, heard[-1].right_cmd) == (0.0, 0.0)
    assert heard[0].left_cmd == pytest.approx(0.3)


def test_a_carrier_state_that_does_not_decode_is_counted_and_ignored() -> None:
    lc = lcm.LCM("memq://")
    port = LcmMotorPort(lc, "01")
    lc.publish("01/carrier_state", b"not a carrier_state")
    port.handle_pending()
    assert port.battery_voltage() is None
    assert port.bad_messages == 1


@pytest.mark.asyncio
async def test_opened_under_a_loop_it_takes_battery_reports_as_they_come() -> None:
    port = LcmMotorPort.open("memq://", "01")
    state = carrier_state()
    state.header = header()
    state.battery_voltage = 7.75
    port._lc.publish("01/carrier_state", state.encode())
    for _ in range(20):
        if port.battery_voltage() is not None:
            break
        await asyncio.sleep(0.01)
    assert port.battery_voltage() == pytest.approx(7.75)
    await port.close()


@pytest.mark.asyncio
async def test_a_bot_spec_s_memq_motor_url_opens_an_lcm_port_on_its_label() -> None:
    from swarm.bot import BotSpec, Site, _motor_port

    port = _motor_port(BotSpec(3, "net://", motor_url="memq://", name="zumy3"), Site())
    assert isinstance(port, LcmMotorPort)
    assert port.channel == "zumy3/base_cmd"
    await port.close()


def test_a_bad_lcm_motor_url_is_a_config_error() -> None:
    from swarm.bot import BotSpec, Site, _motor_port
    from swarm.errors import ConfigError

    with pytest.raises(ConfigError, match="cannot open LCM"):
        _motor_port(BotSpec(3, "net://", motor_url="udpm://300.1.1.1:7667"), Site())


def _namespace_works() -> bool:
    import shutil
    import subprocess

    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, check=False)
    return probe.returncode == 0


@pytest.mark.skipif(not _namespace_works(), reason="needs unshare -n (a network namespace)")
def test_the_port_over_udp_multicast_in_a_namespace_of_its_own() -> None:
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    script = (
        "ip link set lo up && ip route add 224.0.0.0/4 dev lo && "
        f"{sys.executable} -m tests.helpers.udpm_motor"
    )
    done = subprocess.run(
        ["unshare", "-n", "sh", "-c", script],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["heard"][0] == [0.25, -0.25]
    assert result["heard"][-1] == [0.0, 0.0]
    assert result["voltage"] == pytest.approx(7.5)
