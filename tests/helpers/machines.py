"""Checks every typed-table machine (:mod:`swarm.machines`) must pass, shared by the
protocol's cycle tests and the behaviours' table tests."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import Any

from swarm.machines import Row


def check_table_names(
    machine: Any,
    states: type[enum.Enum],
    triggers: type[enum.Enum],
    table: Sequence[Row[Any, Any, Any, Any]],
) -> None:
    """The table names only the enums' states and triggers, the built machine has exactly
    those states, starts in the first, and uses every trigger."""
    for row in table:
        for source in row.source:
            assert isinstance(source, states), row
        assert row.dest is None or isinstance(row.dest, states), row
        assert isinstance(row.trigger, triggers), row
    assert set(machine._machine.states) == {s.name for s in states}
    assert machine.state is next(iter(states))
    assert {row.trigger for row in table} == set(triggers)
