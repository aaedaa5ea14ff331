"""Hypothesis profiles for the whole suite, chosen by the ``HYPOTHESIS_PROFILE`` variable.

- ``default``: a quick run for every ``pytest`` (the whole protocol suite well under a minute).
- ``ci``: at least 500 examples of 60 steps for the stateful tests; a few minutes in total.
- ``dev``: a handful of examples, for editing a test.

No profile has a deadline: tests are never timed. ``.hypothesis/`` (the example
database) stays out of git.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default",
    max_examples=100,
    stateful_step_count=50,
    deadline=None,
)
settings.register_profile(
    "ci",
    max_examples=600,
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
