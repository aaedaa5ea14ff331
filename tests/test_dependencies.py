"""pyproject.toml declares what the code imports: the package's imports are exactly its
dependencies (and the ``cluster`` extra, which it imports only when asked to), and what only
tests, benchmarks or scripts import sits in an extra."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import tomllib
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _distribution(requirement: str) -> str:
    name = re.match(r"[A-Za-z0-9._-]+", requirement)
    assert name is not None, requirement
    return _normal(name.group())


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _imported_distributions(folders: Iterable[str]) -> set[str]:
    """Distributions providing every third-party module imported under ``folders``."""
    providers = importlib.metadata.packages_distributions()
    found: set[str] = set()
    for folder in folders:
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    tops = [alias.name.split(".")[0] for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    tops = [node.module.split(".")[0]]
                else:
                    continue
                for top in tops:
                    local = (
                        top in {"swarm", "tests", "bench", "scripts"}
                        or (path.parent / f"{top}.py").exists()
                    )
                    if local or top in sys.stdlib_module_names:
                        continue
                    assert top in providers, f"{path}: {top} is not installed"
                    found.update(_normal(d) for d in providers[top])
    return found


def _extra(name: str) -> set[str]:
    return {_distribution(r) for r in PROJECT["optional-dependencies"][name]}


def test_the_dependencies_are_what_the_package_imports() -> None:
    declared = {_distribution(r) for r in PROJECT["dependencies"]}
    imported = _imported_distributions(["swarm"])
    assert imported - _extra("cluster") == declared
    assert imported & _extra("cluster") == {"distributed"}


def test_the_test_extra_covers_what_the_tests_import() -> None:
    declared = {_distribution(r) for r in PROJECT["dependencies"]} | _extra("test")
    assert _imported_distributions(["tests"]) <= declared


def test_the_bench_extra_covers_what_the_benchmarks_import() -> None:
    declared = {_distribution(r) for r in PROJECT["dependencies"]} | _extra("bench")
    assert _imported_distributions(["bench", "scripts"]) <= declared
