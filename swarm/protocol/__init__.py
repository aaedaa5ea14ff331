"""Sans-I/O protocol logic: messages, their codec, the command cycles, XBee frames.

Nothing in this package reads a clock, sleeps, draws random numbers or does I/O:
time comes in as ``now`` and output goes out as returned messages and events.
``tests/protocol/test_purity.py`` checks that no module here imports asyncio,
serial, lcm, time or random.
"""

from swarm.protocol.codec import SwarmKey, decode, encode
from swarm.protocol.config import CycleConfig
from swarm.protocol.cycle import InitiatorState, ResponderState
from swarm.protocol.endpoint import Endpoint, EndpointStats
from swarm.protocol.events import Completed, Delivered, Event, Failed
from swarm.protocol.message import BROADCAST, COMMAND_KINDS, Kind, Message

__all__ = [
    "BROADCAST",
    "COMMAND_KINDS",
    "Completed",
    "CycleConfig",
    "Delivered",
    "Endpoint",
    "EndpointStats",
    "Event",
    "Failed",
    "InitiatorState",
    "Kind",
    "Message",
    "ResponderState",
    "SwarmKey",
    "decode",
    "encode",
]
