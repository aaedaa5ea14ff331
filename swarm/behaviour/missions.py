"""The two missions of the chain, as plans every bot of a swarm holds alike.

A :class:`ChainPlan` is what every bot knows before the mission starts, from its
configuration: the mission, the *roster* (the bots' addresses, in mission order), the
algorithm and the link level. It knows nothing of where anyone is. From it, each bot's
chain machine (:mod:`swarm.behaviour.chain`) works out, by pure functions of this module,
how it starts and which order it sends on when its own part is done:

- **explore** (seed paper §I). ``roster[0]`` is the anchor at the base, a sentry from the
  start; the others wait at the base. The anchor sends ASCEND_START to ``roster[1]`` with
  the chain ``(roster[0],)``. Walker ``roster[k]`` ascends to each sentry of its chain in
  turn, then descends away from the last two until its link to the last one reaches the
  minimal-connection level, and becomes the chain's new end; it then sends ASCEND_START
  with the chain ``roster[:k + 1]`` to ``roster[k + 1]``, relayed back along the chain
  and through the anchor. The mission is complete when the last bot is a sentry.
- **leapfrog** (§IV.C). The bots stand as a chain, ``roster[0]`` at the back and
  ``roster[-1]`` at the front. ``roster[0]`` ascends along the chain to the front and
  stays there, a sentry; it sends ASCEND_START to the new back, ``roster[1]``, relayed
  back along the chain; and so on until ``roster[:-1]`` have all gathered at the front
  (``roster[-1]``, the hub). Then ``roster[0]``, ``roster[1]``, ... descend one by one
  away from all the others, keeping their link to the hub, each sending DESCEND_START to
  the next when it is done. The mission is complete when the last of them has descended.

Guaranteed (tests/behaviour/test_missions.py): every bot but the mission's last gets
exactly one order that makes it walk; every order's route ends at the bot it is for and
passes only through bots that are sentries when it is sent. Not guaranteed: that a route's
hops hear each other (the relay skips a hop that fails).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.chain_orders import MAX_HOPS, Order
from swarm.behaviour.descent_config import DEFAULT_LINK_DBM, DescentConfig
from swarm.errors import UsageError
from swarm.protocol.message import MAX_ADDRESS, Kind

__all__ = ["ChainPlan", "Dispatch", "Mission"]


class Mission(enum.StrEnum):
    """What the swarm does (see the module docstring)."""

    EXPLORE = "explore"
    LEAPFROG = "leapfrog"


@dataclass(frozen=True, slots=True)
class Dispatch:
    """An order to send: ``kind`` along ``route`` (its last hop the bot it is for)."""

    kind: Kind
    route: tuple[int, ...]
    chain: tuple[int, ...]

    @property
    def first_hop(self) -> int:
        return self.route[0]

    def order(self, hop: int = 0) -> Order:
        """The order as the route's hop ``hop`` receives it."""
        return Order(self.route[hop + 1 :], self.chain)


@dataclass(frozen=True, slots=True)
class ChainPlan:
    """The mission every bot of a swarm knows; see the module docstring."""

    mission: Mission
    roster: tuple[int, ...]
    algorithm: Algorithm = Algorithm.OURS
    link_dbm: float = DEFAULT_LINK_DBM
    descent: DescentConfig = field(default_factory=DescentConfig)
    """Our descent's parameters (its ``link_dbm`` is replaced by the plan's)."""
    command_attempts: int = 3
    """Sends of one command (each with the protocol's own retry budget) before it failed."""
    command_timeout_s: float = 30.0
    """How long a command may go without a result before it counts as failed."""
    descent_attempts: int = 3
    """Descents a walker runs, each turned a right angle from the last, while they stall."""

    def __post_init__(self) -> None:
        if not 2 <= len(self.roster) <= MAX_HOPS:
            raise UsageError(f"a chain needs 2..{MAX_HOPS} bots, got {len(self.roster)}")
        if self.mission is Mission.LEAPFROG and len(self.roster) < 3:
            raise UsageError(f"leapfrog needs at least 3 bots, got {len(self.roster)}")
        if len(set(self.roster)) != len(self.roster):
            raise UsageError(f"a roster names each bot once, got {list(self.roster)}")
        for address in self.roster:
            if not 1 <= address <= MAX_ADDRESS:
                raise UsageError(f"roster address {address} is out of range")
        if not math.isfinite(self.link_dbm):
            raise UsageError(f"link_dbm must be finite, got {self.link_dbm}")
        if not (isinstance(self.command_attempts, int) and self.command_attempts >= 1):
            raise UsageError(f"command_attempts must be >= 1, got {self.command_attempts!r}")
        if not (isinstance(self.descent_attempts, int) and self.descent_attempts >= 1):
            raise UsageError(f"descent_attempts must be >= 1, got {self.descent_attempts!r}")
        if not (math.isfinite(self.command_timeout_s) and self.command_timeout_s > 0):
            raise UsageError(f"command_timeout_s must be > 0, got {self.command_timeout_s}")

    @property
    def hub(self) -> int:
        """Where the swarm gathers: the anchor (explore) or the front of the chain (leapfrog)."""
        return self.roster[0] if self.mission is Mission.EXPLORE else self.roster[-1]

    @property
    def last(self) -> int:
        """The bot whose finished part completes the mission."""
        return self.roster[-1] if self.mission is Mission.EXPLORE else self.roster[-2]

    def index(self, me: int) -> int:
        if me not in self.roster:
            raise UsageError(f"bot {me} is not on the roster {list(self.roster)}")
        return self.roster.index(me)

    def waits(self, me: int) -> bool:
        """True for a bot that starts outside the chain (explore's bots but the anchor)."""
        return self.mission is Mission.EXPLORE and self.index(me) > 0

    def start(self, me: int) -> Dispatch | tuple[int, ...] | None:
        """What ``me`` does at the start: send an order, walk a chain, or nothing."""
        i, r = self.index(me), self.roster
        if self.mission is Mission.EXPLORE:
            return Dispatch(Kind.ASCEND_START, (r[1],), (r[0],)) if i == 0 else None
        return r[1:] if i == 0 else None

    def descends_after_walk(self) -> bool:
        """True when a walker descends at the end of its walk (explore)."""
        return self.mission is Mission.EXPLORE

    def neighbours(self, me: int, chain: tuple[int, ...]) -> tuple[int, ...]:
        """The reference first, then the bots to spread from, for ``me`` at ``chain``'s end
        (explore) or as ordered by a DESCEND_START's chain (leapfrog)."""
        if self.mission is Mission.EXPLORE:
            return tuple(reversed(chain[-2:]))
        return tuple(b for b in chain if b != me)

    def after_walk(self, me: int) -> Dispatch | None:
        """The order ``me`` sends once its walk (and, in explore, its descent) is done."""
        i, r = self.index(me), self.roster
        if self.mission is Mission.EXPLORE:
            if i + 1 >= len(r):
                return None
            return Dispatch(Kind.ASCEND_START, (*reversed(r[:i]), r[i + 1]), r[: i + 1])
        if i + 1 <= len(r) - 2:
            chain = (*r[i + 2 :], *r[: i + 1])
            return Dispatch(Kind.ASCEND_START, (*reversed(r[:i]), *reversed(r[i + 1 :])), chain)
        return self._descend_order(0)

    def after_descent(self, me: int) -> Dispatch | None:
        """The order ``me`` sends once its descent is done (leapfrog's next descender)."""
        if self.mission is Mission.EXPLORE:
            return None
        i = self.index(me)
        return self._descend_order(i + 1) if i + 1 <= len(self.roster) - 2 else None

    def _descend_order(self, j: int) -> Dispatch:
        r = self.roster
        return Dispatch(Kind.DESCEND_START, (r[j],), (self.hub, *r[:-1]))
