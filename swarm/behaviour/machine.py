"""The common frame of every behaviour machine: a table machine that is a :class:`Behaviour`.

A :class:`MachineBehaviour` is a :class:`~swarm.machines.TableMachine` (its moves a
typed table) wearing the :class:`~swarm.behaviour.io.Behaviour` interface. A subclass
says three things, and the table does the rest:

- :meth:`~MachineBehaviour._route`: which trigger an input pulls, with which typed input
  object (an answer to one of its own requests, by its tag); inputs that are no answer
  it waits for (stale answers, other bots' commands) pull nothing;
- :meth:`~MachineBehaviour._expire`: what its own deadline passing pulls;
- :meth:`~MachineBehaviour._deadline`: when that is.

Effects emit actions with :meth:`~MachineBehaviour._emit`; :meth:`handle` and
:meth:`handle_timer` return what one input or one timer emitted, in order. Each move into
a new state is preceded by a ``Report(STATE)`` naming the machine, the state entered, the
state left (``source``) and the trigger,
so a log reads as the diagram.

Guaranteed: nothing is emitted after a :class:`~swarm.behaviour.io.Finish` (a machine
that tries raises :class:`~swarm.errors.UsageError`), and a finished machine ignores
every input, has no deadline and returns nothing. :meth:`handle_timer` before the
deadline returns nothing and changes nothing.

Not guaranteed by this frame: that the subclass always keeps a deadline while it runs,
or that a timer moves it. Each machine states and tests that of itself.
"""

from __future__ import annotations

import enum
from collections.abc import Hashable, Sequence
from typing import TYPE_CHECKING, TypeVar

from swarm.behaviour.io import Action, Finish, Input, Report, ReportKind
from swarm.errors import UsageError
from swarm.machines import States, TableMachine

if TYPE_CHECKING:
    from transitions.core import TransitionConfigDict

__all__ = ["MachineBehaviour"]

S = TypeVar("S", bound=enum.Enum)
T = TypeVar("T", bound=enum.StrEnum)
In = TypeVar("In")


class MachineBehaviour(TableMachine[S, T, In]):
    """A behaviour built from a table; see the module docstring."""

    name: str = "behaviour"

    def __init__(
        self,
        states: States,
        rows: Sequence[TransitionConfigDict],
        *,
        initial: S | None = None,
    ) -> None:
        super().__init__(states, rows, initial=initial)
        self._out: list[Action] = []
        self._serial = 0
        self.result: Finish | None = None
        """The machine's :class:`Finish`, once it has finished."""

    @property
    def finished(self) -> bool:
        return self.result is not None

    def handle(self, item: Input, *, now: float) -> list[Action]:
        if self.finished:
            return []
        self._route(item, now)
        return self._drain()

    def handle_timer(self, *, now: float) -> list[Action]:
        deadline = self.next_deadline()
        if deadline is None or now < deadline:
            return []
        self._expire(now)
        return self._drain()

    def next_deadline(self) -> float | None:
        return None if self.finished else self._deadline()

    def fire(self, trigger: T, inp: In) -> None:
        """The table's move for ``trigger``; a move into a new state is reported first."""
        mark, before = len(self._out), self.state
        super().fire(trigger, inp)
        if self.state is not before:
            report = Report.of(
                ReportKind.STATE,
                machine=self.name,
                state=self.state.name,
                source=before.name,
                trigger=trigger.value,
            )
            self._out.insert(mark, report)

    # What a subclass provides.

    def _route(self, item: Input, now: float) -> None:
        raise NotImplementedError

    def _expire(self, now: float) -> None:
        raise NotImplementedError

    def _deadline(self) -> float | None:
        raise NotImplementedError

    # For effects.

    def _emit(self, *actions: Action) -> None:
        for action in actions:
            if self.result is not None:
                raise UsageError(f"{self.name} emitted {action!r} after it finished")
            self._out.append(action)
            if isinstance(action, Finish):
                self.result = action

    def _tag(self, kind: str) -> Hashable:
        """A tag no earlier request of this machine had."""
        self._serial += 1
        return (kind, self._serial)

    def _drain(self) -> list[Action]:
        out, self._out = self._out, []
        return out
