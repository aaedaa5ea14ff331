"""LCM message types: the Zumy's own (``fearing``) and the project's (``swarm_msgs``),
generated from swarm/lcmtypes/schema/.

``swarm.lcmtypes.fearing.base_cmd``, ``carrier_state``, ``header`` and ``xbee`` are the
robot's types (docs/hardware.md §2), with the robot's fingerprints, so a program that
publishes them drives a real Zumy and reads its logs. The Python modules are written by
``lcm-gen`` (``scripts/lcm_gen.py``); do not edit them by hand. They import nothing beyond
the standard library.

``swarm_msgs.pose`` (a robot's ground-truth pose, for viewers and logs, never for bots) and
``swarm_msgs.state_change`` (one transition of one of a bot's machines) are the project's own.
"""

from typing import Any

__all__ = ["new_message"]


def new_message(kind: type[Any]) -> Any:
    """A new message of ``kind`` (lcm-gen's classes are untyped)."""
    return kind()
