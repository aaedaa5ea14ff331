"""The pure packages are sans-I/O: no module imports a clock, randomness, threads or I/O.

The pure packages are swarm/protocol/, swarm/behaviour/ and swarm/motion/, and
swarm/machines.py. Checked on the source with :mod:`ast`, so an import inside a function
or under ``if TYPE_CHECKING`` counts too, and so do ``importlib.import_module("time")``
and ``__import__("time")`` with a literal name. The check follows the package's own
imports: every swarm module a pure module imports, directly or not, passes it too, so a
pure module cannot reach asyncio through an actor.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import swarm.protocol

FORBIDDEN = frozenset(
    {"asyncio", "serial", "serial_asyncio", "lcm", "time", "random", "socket", "threading"}
)
PROTOCOL_DIR = Path(swarm.protocol.__file__).parent
PACKAGE_DIR = PROTOCOL_DIR.parent
PURE_PACKAGES = ("protocol", "behaviour", "motion")
MODULES = [
    *(path for name in PURE_PACKAGES for path in sorted((PACKAGE_DIR / name).rglob("*.py"))),
    PACKAGE_DIR / "machines.py",
]
"""The pure packages, and the pure modules of the package that they build on."""


def forbidden_imports(source: str) -> list[str]:
    """Top-level names of the forbidden modules that ``source`` imports."""
    found = []
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Call) and _is_dynamic_import(node.func):
            names = [a.value for a in node.args[:1] if isinstance(a, ast.Constant)]
        found += [n for n in names if isinstance(n, str) and n.split(".")[0] in FORBIDDEN]
    return found


def swarm_imports(source: str) -> set[str]:
    """Dotted names of the swarm modules ``source`` imports (``from swarm.x import y``
    counts ``swarm.x`` and, when it is a module, ``swarm.x.y``)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "swarm"}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
    return {n for n in found if n.split(".")[0] == "swarm" and _path(n) is not None}


def _path(module: str) -> Path | None:
    base = PACKAGE_DIR.parent.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def reached(paths: list[Path]) -> set[Path]:
    """``paths`` and every swarm module they import, directly or not."""
    seen: set[Path] = set()
    todo = list(paths)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for name in swarm_imports(path.read_text(encoding="utf-8")):
            parts = name.split(".")
            for n in range(1, len(parts) + 1):  # importing swarm.a.b runs swarm/a/__init__.py
                target = _path(".".join(parts[:n]))
                if target is not None:
                    todo.append(target)
    return seen


def _is_dynamic_import(func: ast.expr) -> bool:
    if isinstance(func, ast.Name):
        return func.id in {"__import__", "import_module"}
    return isinstance(func, ast.Attribute) and func.attr == "import_module"


def test_the_pure_packages_are_found() -> None:
    names = {str(path.relative_to(PACKAGE_DIR)) for path in MODULES}
    assert {"protocol/codec.py", "protocol/cycle.py", "protocol/endpoint.py"} <= names
    assert {"behaviour/io.py", "behaviour/paper.py", "behaviour/approach.py"} <= names
    assert {"motion/commands.py", "motion/calibration.py", "machines.py"} <= names


def test_the_import_walk_follows_swarm_imports() -> None:
    paths = reached([PACKAGE_DIR / "behaviour" / "io.py"])
    names = {str(path.relative_to(PACKAGE_DIR)) for path in paths}
    assert {"rssi/readings.py", "rssi/stats.py", "protocol/events.py", "errors.py"} <= names
    assert "protocol/__init__.py" in names
    assert not any(name.startswith(("actors/", "sim/", "cli/")) for name in names)


@pytest.mark.parametrize(
    "path",
    sorted(reached(MODULES) - set(MODULES)),
    ids=lambda p: str(p.relative_to(PACKAGE_DIR)),
)
def test_what_a_pure_module_imports_is_pure_too(path: Path) -> None:
    assert forbidden_imports(path.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE_DIR)))
def test_module_imports_no_io(path: Path) -> None:
    assert forbidden_imports(path.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize(
    "source",
    [
        "import time",
        "import asyncio.tasks",
        "import os, socket",
        "import random as r",
        "from serial import Serial",
        "from serial_asyncio import open_serial_connection",
        "from lcm import LCM",
        "from threading import Lock",
        "def f():\n    import time\n",
        "if TYPE_CHECKING:\n    from asyncio import Queue\n",
        "import importlib\nimportlib.import_module('time')",
        "__import__('random')",
    ],
)
def test_the_check_catches_forbidden_imports(source: str) -> None:
    assert forbidden_imports(source)


@pytest.mark.parametrize(
    "source",
    [
        "import hmac, hashlib, struct",
        "from swarm.protocol import time_utils",
        "from . import random_helpers",
        "import timeit_like_but_not",
        "from dataclasses import dataclass",
    ],
)
def test_the_check_allows_pure_imports(source: str) -> None:
    assert forbidden_imports(source) == []
