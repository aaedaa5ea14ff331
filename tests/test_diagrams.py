"""The committed diagrams are exactly what the machines generate."""

from __future__ import annotations

import enum
from pathlib import Path

import pytest

from swarm import diagrams
from swarm.behaviour.approach import APPROACH_TRANSITIONS, Approach
from swarm.behaviour.chain import CHAIN_STATES, CHAIN_TRANSITIONS, Chain, ChainRole
from swarm.behaviour.missions import ChainPlan, Mission
from swarm.behaviour.ours import OURS_TRANSITIONS, ours_ascent
from swarm.behaviour.paper import PAPER_TRANSITIONS, PaperAscent, PaperDescent
from swarm.errors import ConfigError
from swarm.protocol.cycle import INITIATOR_TRANSITIONS, RESPONDER_TRANSITIONS

ROOT = Path(__file__).resolve().parents[1]


def test_protocol_cycles_come_first() -> None:
    names = [spec.name for spec in diagrams.registered()]
    assert names[:2] == ["initiator", "responder"]


@pytest.mark.parametrize("spec", diagrams.registered(), ids=lambda s: s.name)
def test_committed_diagram_is_current(spec: diagrams.MachineSpec) -> None:
    committed = ROOT / "docs" / "diagrams" / f"{spec.name}.mmd"
    assert committed.is_file(), f"run: python -m swarm diagram (missing {committed})"
    assert committed.read_text() == diagrams.render(spec), "run: python -m swarm diagram"


def test_every_trigger_of_the_tables_is_drawn() -> None:
    text = diagrams.render(diagrams.registered()[0]) + diagrams.render(diagrams.registered()[1])
    for row in (*INITIATOR_TRANSITIONS, *RESPONDER_TRANSITIONS):
        assert row.trigger.value in text
        for guard in (row.when, row.unless):
            if guard is not None:
                assert f"[{'!' if guard is row.unless else ''}{guard.__name__}]" in text


BEHAVIOUR_TABLES = {
    "paper_ascent": PAPER_TRANSITIONS,
    "paper_descent": PAPER_TRANSITIONS,
    "ours_ascent": OURS_TRANSITIONS,
    "approach": APPROACH_TRANSITIONS,
    "chain": CHAIN_TRANSITIONS,
}


def test_every_behaviour_machine_is_drawn_under_its_own_name() -> None:
    specs = {spec.name: spec for spec in diagrams.registered()}
    machines = [
        PaperAscent(1),
        PaperDescent([1, 2]),
        ours_ascent(1, 0),
        Approach(1, PaperAscent(1)),
        Chain(ChainPlan(Mission.EXPLORE, (1, 2)), 2),
    ]
    assert {m.name for m in machines} == set(BEHAVIOUR_TABLES)
    for m in machines:
        spec = specs[m.name]
        assert spec.states is (CHAIN_STATES if isinstance(m, Chain) else type(m.state))
        assert spec.initial is m.state


@pytest.mark.parametrize("name", sorted(BEHAVIOUR_TABLES))
def test_every_trigger_and_guard_of_a_behaviour_table_is_drawn(name: str) -> None:
    (spec,) = [spec for spec in diagrams.registered() if spec.name == name]
    text = diagrams.render(spec)
    for row in BEHAVIOUR_TABLES[name]:
        assert row.trigger.value in text
        for guard in (row.when, row.unless):
            if guard is not None:
                assert f"[{'!' if guard is row.unless else ''}{guard.__name__}]" in text


def test_the_chain_is_drawn_with_its_refined_states_as_boxes() -> None:
    (spec,) = [spec for spec in diagrams.registered() if spec.name == "chain"]
    assert spec.nested
    text = diagrams.render(spec)
    for parent in ("SENTRY", "WALKER"):
        assert f"state {parent} {{" in text
    assert "[*] --> SENTRY_STANDING" in text
    assert "[*] --> WALKER_ASCENDING" in text
    assert "[*] --> WAITING" in text
    assert "WALKER_RELEASING --> SENTRY_RELAYING: send_failed [has_order]" in text
    assert f"Class {ChainRole.WAITING.name} s_active" in text


def test_the_chain_s_dot_source_has_a_cluster_per_refined_state(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pytest.importorskip("graphviz")
    monkeypatch.setattr(diagrams, "_require_graphviz", lambda: None)  # the source needs no dot
    (spec,) = [spec for spec in diagrams.registered() if spec.name == "chain"]
    text = diagrams.render(spec, "dot")
    assert "subgraph cluster_SENTRY {" in text
    assert "subgraph cluster_WALKER {" in text
    assert "WALKER_ASCENDING -> SENTRY_RELAYING" in text


def test_diagram_follows_a_changed_table() -> None:
    class Toy(enum.Enum):
        A = "a"
        B = "b"

    spec = diagrams.MachineSpec(
        "toy", "Toy", Toy, [{"trigger": "go", "source": Toy.A, "dest": Toy.B}], Toy.A
    )
    assert "A --> B: go" in diagrams.render(spec)


def test_unknown_format_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown diagram format"):
        diagrams.render(diagrams.registered()[0], "svg")


def test_export_writes_one_file_per_machine(tmp_path: Path) -> None:
    paths = diagrams.export(tmp_path / "out")
    assert sorted(p.name for p in paths) == sorted(f"{s.name}.mmd" for s in diagrams.registered())


# --- the diagram subcommand ------------------------------------------------------------


def test_check_tells_a_missing_folder_from_a_stale_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarm.cli import main

    missing = tmp_path / "nope"
    assert main(["diagram", "--check", "--out", str(missing)]) == 1
    err = capsys.readouterr().err
    assert f"{missing}: missing" in err
    assert "out of date" not in err
    assert not missing.exists()

    assert main(["diagram", "--out", str(tmp_path / "d")]) == 0
    first = sorted((tmp_path / "d").iterdir())[0]
    first.write_text("stale\n")
    second = sorted((tmp_path / "d").iterdir())[1]
    second.unlink()
    capsys.readouterr()
    assert main(["diagram", "--check", "--out", str(tmp_path / "d")]) == 1
    err = capsys.readouterr().err
    assert f"{first}: out of date" in err
    assert f"{second}: missing" in err
    assert main(["diagram", "--out", str(tmp_path / "d")]) == 0
    assert main(["diagram", "--check", "--out", str(tmp_path / "d")]) == 0


def test_dot_without_graphviz_creates_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarm.cli import main

    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no `dot` on it
    out = tmp_path / "new" / "diagrams"
    assert main(["diagram", "--format", "dot", "--out", str(out)]) == 2
    assert "Graphviz" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_help_describes_the_registered_machines(capsys: pytest.CaptureFixture[str]) -> None:
    from swarm.cli import main

    with pytest.raises(SystemExit):
        main(["diagram", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "behaviour machines" not in text
    assert "registered with swarm.diagrams" in text
    for spec in diagrams.registered():
        assert spec.name in text
