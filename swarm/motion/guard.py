"""The motor guard's core: when a robot's commands go quiet while it drives, say "stop".

A ``zumy_lcm_node`` runs the last ``base_cmd`` it heard until it hears another; it has no
watchdog (docs/hardware.md §2.2). If the process that sends the commands dies, the robot
drives on. The guard is a separate process that hears every command on ``<bot>/base_cmd``
and stops the robot once they have gone quiet. This module is its decision, without I/O::

    STILL --command (moving)--> DRIVING --command (stop)--> STILL
    DRIVING --poll (quiet for quiet_s)--> STILL   and the guard publishes a stop

- :meth:`MotorGuardCore.command` is told each command seen (left and right duty, ``now``);
  :meth:`MotorGuardCore.poll` is asked at ``now`` and returns a :class:`StopNeeded` when the
  last command was not a stop and none has been seen for ``quiet_s`` (default 0.5 s,
  issue 9 §2), else None. :meth:`MotorGuardCore.next_deadline` is when to ask next.

Guaranteed: a stop is asked for only after ``quiet_s`` of quiet following a moving
command, and once per such quiet spell: after it, the core stays quiet until a new
moving command (the guard's own stop, heard back, changes nothing). A robot that has
never been commanded, or whose last command was a stop, is :attr:`~MotorGuardCore.still`.

Not guaranteed: that the stop reaches the robot (the shell publishes a few copies of it on
UDP multicast, with no acknowledgement), nor anything about the robot between its last
command and the stop: up to ``quiet_s`` plus the shell's latency, it runs that command.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from swarm.errors import UsageError
from swarm.machines import Row, TableMachine
from swarm.motors import MotorCommand

__all__ = [
    "DEFAULT_QUIET_S",
    "GUARD_TRANSITIONS",
    "GuardState",
    "GuardTrigger",
    "MotorGuardCore",
    "StopNeeded",
]

DEFAULT_QUIET_S = 0.5
"""How long commands may be quiet while the robot drives before the guard stops it."""


class GuardState(enum.Enum):
    STILL = "still"
    """Never commanded, or the last command was a stop (the sender's or the guard's)."""
    DRIVING = "driving"
    """The last command seen was not a stop."""


class GuardTrigger(enum.StrEnum):
    COMMAND = "command"
    POLL = "poll"


@dataclass(frozen=True, slots=True)
class Seen:
    """A command seen on ``<bot>/base_cmd``."""

    command: MotorCommand
    now: float


@dataclass(frozen=True, slots=True)
class Poll:
    now: float


@dataclass(frozen=True, slots=True)
class StopNeeded:
    """Publish a stop: commands have been quiet for ``quiet_s`` after ``last``."""

    quiet_s: float
    last: MotorCommand


GuardInput = Seen | Poll


class _Guard(TableMachine[GuardState, GuardTrigger, GuardInput]):
    def __init__(self, quiet_s: float) -> None:
        self.quiet_s = quiet_s
        self.last_s: float | None = None
        self.last = MotorCommand(0.0, 0.0)
        self.stop: StopNeeded | None = None
        super().__init__(GuardState, [row.config(self) for row in GUARD_TRANSITIONS])

    def moving(self, inp: GuardInput) -> bool:
        return isinstance(inp, Seen) and not inp.command.is_stop

    def quiet(self, inp: GuardInput) -> bool:
        return self.last_s is not None and inp.now - self.last_s >= self.quiet_s

    def note(self, inp: GuardInput) -> None:
        assert isinstance(inp, Seen)
        self.last, self.last_s = inp.command, inp.now

    def ask_stop(self, inp: GuardInput) -> None:
        assert self.last_s is not None
        self.stop = StopNeeded(inp.now - self.last_s, self.last)


_S, _T = GuardState, GuardTrigger
GUARD_TRANSITIONS: list[Row[GuardState, GuardTrigger, _Guard, GuardInput]] = [
    Row(_T.COMMAND, (_S.STILL, _S.DRIVING), _S.DRIVING, when=_Guard.moving, then=_Guard.note),
    Row(_T.COMMAND, (_S.STILL, _S.DRIVING), _S.STILL, unless=_Guard.moving, then=_Guard.note),
    Row(_T.POLL, (_S.DRIVING,), _S.STILL, when=_Guard.quiet, then=_Guard.ask_stop),
    Row(_T.POLL, (_S.DRIVING,), None, unless=_Guard.quiet),
    Row(_T.POLL, (_S.STILL,), None),
]
"""Every move of the guard: a moving command drives, a stop stills, quiet stops."""


class MotorGuardCore:
    """The guard's decision for one robot; see the module docstring."""

    def __init__(self, quiet_s: float = DEFAULT_QUIET_S) -> None:
        if not quiet_s > 0:
            raise UsageError(f"quiet_s must be positive, got {quiet_s}")
        self._machine = _Guard(quiet_s)

    @property
    def quiet_s(self) -> float:
        return self._machine.quiet_s

    @property
    def state(self) -> GuardState:
        return self._machine.state

    @property
    def still(self) -> bool:
        """True if the robot needs no stop: never commanded, or last told to stop."""
        return self._machine.state is GuardState.STILL

    def command(self, left: float, right: float, now: float) -> None:
        """A command was seen on ``<bot>/base_cmd`` at ``now``."""
        self._machine.fire(_T.COMMAND, Seen(MotorCommand(left, right), now))

    def poll(self, now: float) -> StopNeeded | None:
        """Whether to publish a stop at ``now``."""
        self._machine.stop = None
        self._machine.fire(_T.POLL, Poll(now))
        return self._machine.stop

    def next_deadline(self) -> float | None:
        """When :meth:`poll` may next ask for a stop (None: not until a moving command)."""
        machine = self._machine
        if machine.state is GuardState.STILL or machine.last_s is None:
            return None
        return machine.last_s + machine.quiet_s
