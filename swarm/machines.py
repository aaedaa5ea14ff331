"""State machines built from typed tables: the one way swarm builds a ``transitions`` machine.

A machine's moves are a table of :class:`Row` s: trigger, sources, destination (None: stay),
a guard (``when``/``unless``) and an effect (``then``), each a method of the machine's
facade taking one typed input object. :class:`TableMachine` builds a
``transitions.Machine`` from the rows (``auto_transitions`` off, states an ``Enum``,
triggers a ``StrEnum``), binds the model's triggers to a private object, never to the
facade, and is pulled only through :meth:`TableMachine.fire`. The same rows, unbound,
are what :mod:`swarm.diagrams` draws, so a diagram cannot disagree with the code.

Guaranteed: a trigger with no enabled move from the current state, or that lacks what
it needs (:meth:`TableMachine._lacks`), raises the facade's ``error`` (a
:class:`~swarm.errors.UsageError`; the protocol uses ``LocalProtocolError``) and changes
nothing. Rows of one trigger and source are tried in table order; the first enabled one
moves. Callbacks run synchronously inside :meth:`~TableMachine.fire`: no I/O, no awaiting.

A machine with refined states (a state that holds states of its own, as the chain's
sentry and walker do) passes :class:`Nested` parents with its states: it is then built as a
``transitions`` ``HierarchicalMachine``, and :attr:`TableMachine.state` is the innermost
state (an enum member of the parent's own ``Enum``). Rows name innermost states; a history
is a row per state it may return to, under guards, so the diagram shows it.

Not guaranteed: re-entrancy. An effect must not call :meth:`~TableMachine.fire` on its own
machine (``transitions`` would queue or nest the call); a composed machine forwards inputs
to its parts from its own effects, which is fine, since the parts are other machines.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from transitions import Machine, MachineError
from transitions.extensions import HierarchicalMachine

from swarm.errors import UsageError

if TYPE_CHECKING:
    from transitions.core import TransitionConfigDict

__all__ = ["Nested", "Row", "States", "TableMachine", "state_config", "state_paths"]

S = TypeVar("S", bound=enum.Enum)
T = TypeVar("T", bound=enum.StrEnum)
M = TypeVar("M")
In = TypeVar("In")


@dataclass(frozen=True, slots=True)
class Row(Generic[S, T, M, In]):
    """One move of a machine: ``trigger`` takes ``source`` to ``dest`` (None: stays), if
    ``when`` holds and ``unless`` does not, then runs ``then``."""

    trigger: T
    source: tuple[S, ...]
    dest: S | None
    when: Callable[[M, In], bool] | None = None
    unless: Callable[[M, In], bool] | None = None
    then: Callable[[M, In], None] | None = None

    def config(self, machine: M | None = None) -> TransitionConfigDict:
        """The row as ``transitions`` takes it: its guard and effect bound to ``machine``, or,
        without one, named (which is all a diagram draws)."""
        config: TransitionConfigDict = {
            "trigger": self.trigger.value,
            "source": list(self.source),
            "dest": self.dest,
        }
        if self.when is not None:
            config["conditions"] = _callback(self.when, machine)
        if self.unless is not None:
            config["unless"] = _callback(self.unless, machine)
        if self.then is not None:
            config["after"] = _callback(self.then, machine)
        return config


def _callback(
    method: Callable[[M, In], bool | None], machine: M | None
) -> str | Callable[[In], bool | None]:
    return method.__name__ if machine is None else partial(method, machine)


@dataclass(frozen=True, slots=True)
class Nested:
    """A refined state: ``parent`` holds the states of ``children``, entered at ``initial``."""

    parent: enum.Enum
    children: type[enum.Enum]
    initial: enum.Enum

    def config(self) -> dict[str, Any]:
        return {"name": self.parent, "children": self.children, "initial": self.initial}


States = type[enum.Enum] | Sequence["enum.Enum | Nested"]
"""A machine's states: one ``Enum``, or top-level states and :class:`Nested` parents."""


def state_config(states: States) -> list[enum.Enum | dict[str, Any]] | type[enum.Enum]:
    """``states`` as ``transitions`` takes them."""
    if isinstance(states, type):
        return states
    return [s.config() if isinstance(s, Nested) else s for s in states]


def state_paths(states: States) -> dict[enum.Enum, str]:
    """Each innermost state's name in a hierarchical machine (``PARENT_CHILD``)."""
    if isinstance(states, type):
        return {s: s.name for s in states}
    paths: dict[enum.Enum, str] = {}
    for s in states:
        if isinstance(s, Nested):
            paths.update({c: f"{s.parent.name}_{c.name}" for c in s.children})
        else:
            paths[s] = s.name
    return paths


class _Model(Generic[S]):
    """The object ``transitions`` drives: it holds the state (and the triggers it binds)."""

    state: S


class TableMachine(Generic[S, T, In]):
    """A ``transitions.Machine`` built from one table of rows, pulled by :meth:`fire`."""

    error: type[UsageError] = UsageError
    """What :meth:`fire` raises for a move the table does not have."""

    def __init__(
        self,
        states: States,
        rows: Sequence[Row[S, T, object, In]] | Sequence[TransitionConfigDict],
        *,
        initial: S | None = None,
    ) -> None:
        table = [row.config(self) if isinstance(row, Row) else row for row in rows]
        self._model: _Model[S] = _Model()
        self._nested = not isinstance(states, type)
        self._paths = state_paths(states)
        first = next(iter(states))
        start = initial if initial is not None else first
        factory = HierarchicalMachine if self._nested else Machine
        self._machine = factory(
            model=self._model,
            states=state_config(states),
            transitions=table,
            initial=start.parent if isinstance(start, Nested) else start,
            auto_transitions=False,
        )
        if self._nested and not isinstance(start, Nested):
            # transitions sets a nested Enum initial as its bare name: enter it by path.
            self._machine.set_state(self._paths[start], model=self._model)

    @property
    def state(self) -> S:
        return self._model.state

    def fire(self, trigger: T, inp: In) -> None:
        """Make the table's move for ``trigger``, or raise :attr:`error` and change nothing."""
        lack = self._lacks(trigger, inp)
        if lack is not None:
            raise self.error(f"{self._name(trigger)} needs {lack}")
        try:
            if self._nested:
                moved = self._machine.trigger_event(self._model, trigger.value, inp)
            else:
                moved = self._machine.events[trigger].trigger(self._model, inp)
        except MachineError as exc:
            raise self.error(f"{self._name(trigger)} has no move from {self.state.name}") from exc
        if not moved:
            raise self.error(f"{self._name(trigger)} has no enabled move from {self.state.name}")

    def can(self, trigger: T) -> bool:
        """True if the table has a row for ``trigger`` from the current state."""
        return trigger.value in self.triggers()

    def triggers(self) -> list[str]:
        """Triggers that have a move from the current state."""
        return sorted(set(self._machine.get_triggers(self._paths[self.state])))

    def _name(self, trigger: T) -> str:
        return f"{type(self).__name__}: '{trigger.value}'"

    def _lacks(self, trigger: T, inp: In) -> str | None:
        """What ``trigger`` needs and ``inp`` (or the machine) lacks, whatever the state."""
        return None
