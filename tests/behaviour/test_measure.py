"""One reading at one place: windows per sender, retried, distrusted, averaged."""

from __future__ import annotations

from itertools import count

import pytest

from swarm.behaviour.io import Measure
from swarm.behaviour.measure import Measurement, WindowPolicy
from swarm.errors import UsageError
from swarm.rssi.readings import Window, WindowResult, WindowStatus


def tags() -> object:
    serial = count(1)
    return lambda kind: (kind, next(serial))


def measurement(senders: list[int], **policy: object) -> tuple[Measurement, list[Measure]]:
    m = Measurement(senders, WindowPolicy(**policy), now=0.0, tags=tags())  # type: ignore[arg-type]
    return m, m.requests()


def answer(req: Measure, readings: list[int]) -> WindowResult:
    status = WindowStatus.COMPLETE if len(readings) == req.count else WindowStatus.TIMEOUT
    times = tuple(float(i) for i in range(len(readings)))
    return WindowResult(req.tag, Window(req.sender, req.count, status, tuple(readings), times, 0.0))


def test_every_sender_is_asked_at_once_and_the_reading_is_the_mean_of_maxima() -> None:
    m, first = measurement([1, 2, 3])
    assert [r.sender for r in first] == [1, 2, 3]
    assert len({r.tag for r in first}) == 3
    assert m.requests() == []  # once
    for req, top in zip(first, (-40, -50, -61), strict=True):
        assert m.value_dbm is None
        assert m.take(answer(req, [top] + [top - 1] * 29), now=1.0) == []
    assert m.value_dbm == pytest.approx(-50.333, abs=1e-3)
    assert m.maxima == {1: -40, 2: -50, 3: -61}
    assert m.over
    assert m.deadline is None


def test_a_partial_window_counts_when_min_readings_allows_it() -> None:
    m, (req,) = measurement([1], min_readings=10)
    assert m.take(answer(req, [-55] * 12), now=1.0) == []
    assert m.value_dbm == -55


def test_answers_it_does_not_wait_for_change_nothing() -> None:
    m, (a, b) = measurement([1, 2])
    assert not m.owns(None)
    assert not m.owns(("window", 99))
    assert m.take(answer(a, [-50] * 30), now=1.0) == []
    assert not m.owns(a.tag)  # answered
    assert m.take(answer(a, [-30] * 30), now=2.0) == []
    # Regression: an answered sender's cleared tag (None) once matched an untagged result.
    assert not m.owns(None)
    assert m.take(answer(Measure(None, 1), [-30] * 30), now=2.0) == []
    assert m.maxima == {1: -50}
    m.take(answer(b, [-60] * 30), now=2.0)
    assert m.value_dbm == -55


def test_unanswered_windows_fail_at_the_deadline_and_the_budget_ends_it() -> None:
    m, (req,) = measurement([1], timeout_s=2.0, answer_margin_s=1.0, max_failed_windows=1)
    assert m.deadline == 3.0
    assert m.expire(now=2.9) == []
    (again,) = m.expire(now=3.0)
    assert again.tag != req.tag
    assert m.deadline == pytest.approx(6.0)
    assert m.expire(now=6.0) == []
    assert m.failure is not None
    assert "2 failed windows" in m.failure
    assert m.deadline is None


def test_one_silent_sender_fails_the_reading() -> None:
    m, (a, b) = measurement([1, 2], max_failed_windows=0)
    m.take(answer(a, [-50] * 30), now=1.0)
    assert m.take(answer(b, []), now=1.0) == []
    assert m.value_dbm is None
    assert m.failure is not None
    assert m.failure.startswith("sender 2")


def test_bad_policies_and_senders_are_refused() -> None:
    with pytest.raises(UsageError, match="count"):
        WindowPolicy(count=0)
    with pytest.raises(UsageError, match="timeout_s"):
        WindowPolicy(timeout_s=0.0)
    with pytest.raises(UsageError, match="distinct"):
        Measurement([], WindowPolicy(), now=0.0, tags=lambda kind: kind)
