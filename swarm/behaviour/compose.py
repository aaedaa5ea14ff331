"""Composition: a behaviour run as a part of another one.

A composed machine (the approach, the chain to come) runs other behaviours as its
:class:`Part` s. It gives a part its inputs and passes the part's actions on as its own,
so the behaviour actor sees one behaviour. The rule that keeps parts apart is the tag:

- every tagged action of a part (:class:`~swarm.behaviour.io.Measure`,
  :class:`~swarm.behaviour.io.Move`, :class:`~swarm.behaviour.io.Send`) leaves the part
  with its tag wrapped in a :class:`Scoped` naming the part, so no two parts, and no part
  and its composite, can ever share a tag;
- an answer (:class:`~swarm.rssi.readings.WindowResult`,
  :class:`~swarm.motion.commands.MotionDone`,
  :class:`~swarm.protocol.events.CommandResult`) whose tag is scoped with a part's name is
  that part's: :meth:`Part.handle` unwraps the tag and gives the part the answer as it
  was asked for. Untagged inputs (other bots' commands, protocol events) are anyone's,
  and the composite decides who hears them;
- a part's :class:`~swarm.behaviour.io.Finish` does not leave the part: it is kept in
  :attr:`Part.result` for the composite to act on. Its other actions (``Halt``,
  ``Beacons``, ``Report``) pass unchanged.

Guaranteed: a part is started once (:meth:`Part.start` gives it
:class:`~swarm.behaviour.io.Start`); after its finish it is given nothing more and
returns nothing. Not guaranteed: that a composite forwards the timer; it must call
:meth:`Part.handle_timer` when :meth:`Part.next_deadline` has passed, as the actor shell
does for the composite itself.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

from swarm.behaviour.io import Action, Behaviour, Finish, Input, Measure, Move, Send, Start
from swarm.errors import UsageError
from swarm.motion.commands import MotionDone
from swarm.protocol.events import CommandResult
from swarm.rssi.readings import WindowResult

__all__ = ["Part", "Scoped"]


@dataclass(frozen=True, slots=True)
class Scoped:
    """The tag of part ``part``'s action, as its composite sends it on."""

    part: str
    tag: Hashable


Answer = WindowResult | MotionDone | CommandResult


class Part:
    """Behaviour ``core`` running inside a composite under the name ``name``."""

    def __init__(self, name: str, core: Behaviour) -> None:
        if not name:
            raise UsageError("a part needs a name")
        self.name = name
        self.core = core
        self.result: Finish | None = None
        self._started = False

    @property
    def started(self) -> bool:
        return self._started

    @property
    def finished(self) -> bool:
        return self.result is not None

    def start(self, *, now: float) -> list[Action]:
        """Give the part its :class:`~swarm.behaviour.io.Start`; its actions, scoped."""
        if self._started:
            raise UsageError(f"part {self.name!r} started twice")
        self._started = True
        return self._lift(self.core.handle(Start(), now=now))

    def owns(self, item: Input) -> bool:
        """True for an answer to one of this part's actions."""
        tag = item.tag if isinstance(item, Answer) else None
        return isinstance(tag, Scoped) and tag.part == self.name

    def wants(self, item: Input) -> bool:
        """True for what the part may be given: its own answers and untagged inputs."""
        if not self._started or self.finished or isinstance(item, Start):
            return False
        return self.owns(item) or not isinstance(item, Answer)

    def handle(self, item: Input, *, now: float) -> list[Action]:
        """Give the part one input (see :meth:`wants`); its actions, scoped."""
        if not self.wants(item):
            raise UsageError(f"part {self.name!r} is not waiting for {item!r}")
        if isinstance(item, Answer):
            assert isinstance(item.tag, Scoped)  # see owns
            item = dataclasses.replace(item, tag=item.tag.tag)
        return self._lift(self.core.handle(item, now=now))

    def handle_timer(self, *, now: float) -> list[Action]:
        if not self._started or self.finished:
            return []
        return self._lift(self.core.handle_timer(now=now))

    def next_deadline(self) -> float | None:
        if not self._started or self.finished:
            return None
        return self.core.next_deadline()

    def _lift(self, actions: Sequence[Action]) -> list[Action]:
        out: list[Action] = []
        for action in actions:
            if self.finished:
                raise UsageError(f"part {self.name!r} acted after it finished: {action!r}")
            if isinstance(action, Finish):
                self.result = action
            elif isinstance(action, Measure | Move | Send):
                out.append(dataclasses.replace(action, tag=Scoped(self.name, action.tag)))
            else:
                out.append(action)
        return out
