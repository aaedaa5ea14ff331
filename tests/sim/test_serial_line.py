"""The serial lines of the frames fidelity: arrival times and the output buffer's drops."""

from __future__ import annotations

import pytest

from swarm.sim.emulator import SERIAL_BUFFER_BYTES
from swarm.sim.serial_line import BufferedLine, Line
from tests.helpers.errors import raises_usage_error

RATE = 5760.0  # 57600 baud, 8N1


def test_a_frame_on_an_idle_line_arrives_after_its_own_bytes() -> None:
    line = Line(RATE)
    assert line.offer(1.0, 23) == pytest.approx(1.0 + 23 / RATE)


def test_frames_queue_behind_each_other_in_order() -> None:
    line = Line(RATE)
    first = line.offer(0.0, 57)
    second = line.offer(0.0, 57)
    assert second == pytest.approx(first + 57 / RATE)
    assert line.offer(1.0, 10) == pytest.approx(1.0 + 10 / RATE)  # idle again by then


def test_a_full_output_buffer_drops_what_does_not_fit_and_frees_as_frames_leave() -> None:
    line = BufferedLine(RATE, SERIAL_BUFFER_BYTES)
    times = [line.offer(0.0, 50) for _ in range(5)]
    assert all(t is not None for t in times[:4])
    assert times[4] is None  # 4 * 50 = 200 bytes held; 50 more would exceed 202
    assert line.offer(0.0, 2) is not None  # a small one still fits
    first = times[0]
    assert first is not None
    assert line.offer(first, 50) is not None  # the first frame has left


def test_a_frame_counts_until_its_last_byte_has_left() -> None:
    line = BufferedLine(RATE, 100)
    done = line.offer(0.0, 100)
    assert done is not None
    assert line.offer(done - 1e-6, 1) is None
    assert line.offer(done, 1) is not None


@pytest.mark.parametrize("make", [lambda: Line(0.0), lambda: BufferedLine(RATE, 0)])
def test_nonsense_lines_are_usage_errors(make: object) -> None:
    with raises_usage_error():
        make()  # type: ignore[operator]
