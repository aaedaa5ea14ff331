"""State diagrams, exported from the state machines themselves.

Every machine the project defines is registered here as a :class:`MachineSpec`:
its states (an ``Enum``, or top-level states and :class:`~swarm.machines.Nested` parents
for a hierarchical machine such as the chain), its transition table (the rows the running
machine is built from, with their guards and effects named) and its initial state.
:func:`render` hands the spec to ``transitions``' own ``GraphMachine``, or
``HierarchicalGraphMachine`` for nested states (each refined state drawn as a box holding
its children, named ``PARENT_CHILD`` as :class:`~swarm.machines.TableMachine` names
them), so a diagram can never disagree with the code. Mermaid output needs nothing
else; dot output needs the ``graphviz`` Python package and the Graphviz binaries, and
says so clearly when they are missing.

The initiator and responder cycles come first, then the behaviour machines
(:mod:`swarm.behaviour`): each behaviour is drawn once, under its own name, even where two
share a table (the paper's ascent and descent do); the chain comes last.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from swarm.errors import ConfigError
from swarm.machines import Nested, States, state_paths

if TYPE_CHECKING:
    from transitions.core import TransitionConfigDict

__all__ = ["FORMATS", "SUFFIXES", "MachineSpec", "export", "register", "registered", "render"]

FORMATS = ("mermaid", "dot")
SUFFIXES = {"mermaid": ".mmd", "dot": ".dot"}
"""The file name ending of each format."""


@dataclass(frozen=True, slots=True)
class MachineSpec:
    """What it takes to draw one machine."""

    name: str
    title: str
    states: States
    transitions: Sequence[TransitionConfigDict]
    initial: enum.Enum

    @property
    def nested(self) -> bool:
        """True for a hierarchical machine (states with :class:`~swarm.machines.Nested`)."""
        return not isinstance(self.states, type)


_REGISTRY: dict[str, MachineSpec] = {}


def register(spec: MachineSpec) -> None:
    """Add a machine to the diagrams; registering the same name twice is an error."""
    if spec.name in _REGISTRY and _REGISTRY[spec.name] != spec:
        raise ConfigError(f"a different machine is already registered as {spec.name!r}")
    _REGISTRY[spec.name] = spec


def registered() -> list[MachineSpec]:
    """Every registered machine, the protocol cycles first."""
    _register_builtin()
    return list(_REGISTRY.values())


def render(spec: MachineSpec, fmt: str = "mermaid") -> str:
    """The diagram of ``spec`` as Mermaid or Graphviz dot source."""
    if fmt not in FORMATS:
        raise ConfigError(f"unknown diagram format {fmt!r}; choose one of {', '.join(FORMATS)}")
    from transitions.extensions import GraphMachine, HierarchicalGraphMachine

    if fmt == "dot":
        _require_graphviz()
    engine: Literal["mermaid", "graphviz"] = "mermaid" if fmt == "mermaid" else "graphviz"
    model = type("DiagramModel", (), {})()
    states, transitions, initial = _named(spec) if spec.nested else _flat(spec)
    factory = HierarchicalGraphMachine if spec.nested else GraphMachine
    factory(
        model=model,
        states=states,
        transitions=transitions,
        initial=initial,
        auto_transitions=False,
        graph_engine=engine,
        show_conditions=True,
        title=spec.title,
    )
    graph = model.get_graph()
    source: str = graph.source if fmt == "dot" else graph.draw(None)
    return source if source.endswith("\n") else source + "\n"


Drawn = tuple[Any, list[Any], Any]


def _flat(spec: MachineSpec) -> Drawn:
    return spec.states, [dict(row) for row in spec.transitions], spec.initial


def _named(spec: MachineSpec) -> Drawn:
    """A hierarchical spec with its states as names: ``transitions``' diagram code draws
    nested Enum states only by name (0.9.3 fails on an Enum child as a box's initial)."""
    assert not isinstance(spec.states, type)
    paths = state_paths(spec.states)
    states = [
        {"name": s.parent.name, "children": [c.name for c in s.children], "initial": s.initial.name}
        if isinstance(s, Nested)
        else s.name
        for s in spec.states
    ]
    rows = []
    for row in spec.transitions:
        named = dict(row)
        named["source"] = [paths[s] for s in _listed(row["source"])]
        dest: Any = row.get("dest")
        named["dest"] = None if dest is None else paths[dest]
        rows.append(named)
    return states, rows, paths[spec.initial]


def _listed(source: Any) -> list[Any]:
    return list(source) if isinstance(source, list | tuple) else [source]


def _require_graphviz() -> None:
    import importlib.util
    import shutil

    if importlib.util.find_spec("graphviz") is None:
        raise ConfigError(
            "dot output needs the graphviz Python package (pip install graphviz) and "
            "Graphviz itself (apt-get install graphviz); --format mermaid needs neither"
        )
    if shutil.which("dot") is None:
        raise ConfigError("dot output needs Graphviz installed (apt-get install graphviz)")


def export(out_dir: Path, fmt: str = "mermaid") -> list[Path]:
    """Write one file per registered machine into ``out_dir``; return the paths."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create diagram directory {out_dir}: {exc.strerror}") from exc
    paths = []
    for spec in registered():
        path = out_dir / f"{spec.name}{SUFFIXES[fmt]}"
        path.write_text(render(spec, fmt))
        paths.append(path)
    return paths


def _register_builtin() -> None:
    from swarm.protocol.cycle import (
        INITIATOR_TRANSITIONS,
        RESPONDER_TRANSITIONS,
        InitiatorState,
        ResponderState,
    )

    register(
        MachineSpec(
            "initiator",
            "Command cycle: initiator",
            InitiatorState,
            [row.config() for row in INITIATOR_TRANSITIONS],
            InitiatorState.IDLE,
        )
    )
    register(
        MachineSpec(
            "responder",
            "Command cycle: responder",
            ResponderState,
            [row.config() for row in RESPONDER_TRANSITIONS],
            ResponderState.IDLE,
        )
    )
    _register_behaviours()
    _register_chain()
    _register_guard()


def _register_behaviours() -> None:
    from swarm.behaviour.approach import APPROACH_TRANSITIONS, ApproachState
    from swarm.behaviour.ours import OURS_TRANSITIONS, OursState
    from swarm.behaviour.paper import PAPER_TRANSITIONS, PaperState

    paper = [row.config() for row in PAPER_TRANSITIONS]
    for name, title in (
        ("paper_ascent", "Gradient ascent, the paper's (§IV.A)"),
        ("paper_descent", "Gradient descent, the paper's (§IV.B): lower is better"),
    ):
        register(MachineSpec(name, title, PaperState, paper, PaperState.IDLE))
    _register_our_descent()
    register(
        MachineSpec(
            "ours_ascent",
            "Our ascent: spin, fit the antenna axis, close in on the estimate",
            OursState,
            [row.config() for row in OURS_TRANSITIONS],
            OursState.IDLE,
        )
    )
    register(
        MachineSpec(
            "approach",
            "Approach: beacons on, navigate, arrival, beacons off",
            ApproachState,
            [row.config() for row in APPROACH_TRANSITIONS],
            ApproachState.IDLE,
        )
    )


def _register_our_descent() -> None:
    from swarm.behaviour.descent import DESCENT_TRANSITIONS, DescentState

    register(
        MachineSpec(
            "ours_descent",
            "Gradient descent, ours: spread, keep the link to the reference",
            DescentState,
            [row.config() for row in DESCENT_TRANSITIONS],
            DescentState.IDLE,
        )
    )


def _register_chain() -> None:
    from swarm.behaviour.chain import CHAIN_STATES, CHAIN_TRANSITIONS, ChainRole

    register(
        MachineSpec(
            "chain",
            "The chain (Fig. 5): a bot waiting, a sentry, a walker",
            CHAIN_STATES,
            [row.config() for row in CHAIN_TRANSITIONS],
            ChainRole.WAITING,
        )
    )


def _register_guard() -> None:
    from swarm.motion.guard import GUARD_TRANSITIONS, GuardState

    register(
        MachineSpec(
            "motor_guard",
            "The motor guard: a robot driving on without commands is stopped",
            GuardState,
            [row.config() for row in GUARD_TRANSITIONS],
            GuardState.STILL,
        )
    )
