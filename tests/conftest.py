"""Hypothesis profiles for the whole suite, chosen by the ``HYPOTHESIS_PROFILE`` variable.

- ``default``: a quick run for every ``pytest`` (the whole protocol suite well under a minute).
- ``ci``: 600 examples of 60 steps for the protocol's stateful test
  (:data:`tests.helpers.stateful.STATEFUL_EXAMPLES`), 200 for every other property; a few
  minutes in total.
- ``dev``: a handful of examples, for editing a test.

No profile has a deadline: tests are never timed. ``.hypothesis/`` (the example
database) stays out of git.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default",
    max_examples=100,
    stateful_step_count=50,
    deadline=None,
)
settings.register_profile(
    "ci",
    max_examples=200,
    stateful_step_count=60,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "dev",
    max_examples=10,
    stateful_step_count=20,
    deadline=None,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


HEAVY_FIRST = (
    "tests/protocol/test_stateful.py",
    "tests/test_live_faults.py",
    "tests/experiments/test_mission.py",
    "tests/models/test_spin.py",
    "tests/models/test_model_matches_code.py",
    "tests/experiments/test_sweep_sim.py",
    "tests/behaviour/test_properties.py",
    "tests/actors/test_radio_pty.py",
    "tests/protocol/test_teeth.py",
    "tests/behaviour/test_missions.py",
    "tests/sim/test_world.py",
    "tests/protocol/test_xbee_fuzz.py",
    "tests/behaviour/test_descent_properties.py",
    "tests/experiments/test_cluster.py",
    "tests/cli/test_main.py",
    "tests/cli/test_survey_hardware.py",
    "tests/behaviour/test_chain_properties.py",
    "tests/actors/test_sampler.py",
    "tests/cli/test_world.py",
)
"""The modules that take longest, longest first (``--durations`` of the whole suite): run
first, so that with ``-n`` no worker is left with a long test at the end while the others
idle. Other modules marked ``slow`` follow them, then the rest in collection order."""

ONE_WORKER = (
    "tests/experiments/test_sweep_sim.py",
    "tests/models/test_model_matches_code.py",
    "tests/experiments/test_cluster.py",
    "tests/experiments/test_mission_log.py",
)
"""Modules whose module-scoped fixture is expensive: with ``--dist loadgroup`` each runs on
one worker, so the fixture is built once rather than once per worker."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        module = item.nodeid.split("::", 1)[0]
        if module in HEAVY_FIRST:
            return HEAVY_FIRST.index(module)
        return len(HEAVY_FIRST) + (item.get_closest_marker("slow") is None)

    for item in items:
        module = item.nodeid.split("::", 1)[0]
        if module in ONE_WORKER:
            item.add_marker(pytest.mark.xdist_group(module))
    items.sort(key=rank)
