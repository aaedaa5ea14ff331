#!/usr/bin/env bash
# Install everything the test suite needs on a fresh Debian machine with Python 3.11,
# then run the whole suite: ruff (lint and format), mypy --strict on the package, pytest.
# Safe to run again: it reuses .venv and skips what is already installed.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v spin >/dev/null 2>&1 || need_apt+=(spin)
command -v gcc >/dev/null 2>&1 || need_apt+=(gcc)
if [ "${#need_apt[@]}" -gt 0 ]; then
    echo "installing from Debian: ${need_apt[*]}"
    sudo_cmd=()
    [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
    "${sudo_cmd[@]}" apt-get update -qq
    "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'

echo "== ruff"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "== mypy --strict swarm"
.venv/bin/mypy --strict swarm
echo "== pytest"
# One worker per core (pytest-xdist): the suite is CPU-bound and its tests are independent.
# loadgroup: hands out one test at a time, longest modules first, and keeps the modules
# tests/conftest.py groups (expensive module fixtures) on one worker.
HYPOTHESIS_PROFILE="${HYPOTHESIS_PROFILE:-ci}" .venv/bin/python -m pytest -q -n auto --dist loadgroup
