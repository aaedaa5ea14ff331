"""Stateful property test of the command protocol: the real endpoint over a lossy link.

The state machine, its rules, invariants and teardown are :mod:`tests.helpers.stateful`.
"""

from __future__ import annotations

from hypothesis import settings

from tests.helpers.stateful import STATEFUL_EXAMPLES, SwarmMachine

TestSwarm = SwarmMachine.TestCase
TestSwarm.settings = settings(max_examples=STATEFUL_EXAMPLES)
