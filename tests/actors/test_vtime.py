"""The virtual-time loop: asyncio's timing API unchanged, on a clock that jumps."""

from __future__ import annotations

import asyncio
import os
import socket
import subprocess
import sys
import textwrap
import threading
from collections.abc import Coroutine
from typing import Any, TypeVar

import pytest

from swarm.actors import vtime

T = TypeVar("T")


def guarded(coro: Coroutine[Any, Any, T], *, start_time: float) -> T:
    """Run ``coro`` on a virtual loop; a regression that spins forever fails, not hangs."""
    loop = vtime.new_event_loop(start_time=start_time)
    watchdog = threading.Timer(60, loop.call_soon_threadsafe, (loop.stop,))
    watchdog.start()
    try:
        return loop.run_until_complete(coro)
    finally:
        watchdog.cancel()
        loop.close()


def test_sleep_advances_virtual_time_exactly() -> None:
    async def main() -> tuple[float, float]:
        t0 = vtime.now()
        await asyncio.sleep(3600)
        return t0, vtime.now()

    assert vtime.run(main()) == (0.0, 3600.0)


def test_start_time_and_is_virtual() -> None:
    async def main() -> tuple[float, bool]:
        await asyncio.sleep(0.25)
        return vtime.now(), vtime.is_virtual()

    assert vtime.run(main(), start_time=1_700_000_000.0) == (1_700_000_000.25, True)


@pytest.mark.asyncio
async def test_a_real_loop_is_not_virtual() -> None:
    assert not vtime.is_virtual()


def test_time_does_not_move_while_work_is_ready() -> None:
    async def main() -> float:
        for _ in range(1000):
            await asyncio.sleep(0)
        return vtime.now()

    assert vtime.run(main(), start_time=5.0) == 5.0


def test_timeout_and_wait_for_fire_at_their_virtual_deadline() -> None:
    async def main() -> list[tuple[str, float]]:
        seen: list[tuple[str, float]] = []
        try:
            async with asyncio.timeout(2.5):
                await asyncio.sleep(100)
        except TimeoutError:
            seen.append(("timeout", vtime.now()))
        try:
            await asyncio.wait_for(asyncio.sleep(100), 1.5)
        except TimeoutError:
            seen.append(("wait_for", vtime.now()))
        result = await asyncio.wait_for(asyncio.sleep(1, result="done"), 10)
        seen.append((result, vtime.now()))
        return seen

    assert vtime.run(main()) == [("timeout", 2.5), ("wait_for", 4.0), ("done", 5.0)]


def test_call_at_and_call_later_run_in_time_order() -> None:
    async def main() -> list[tuple[float, str]]:
        loop = asyncio.get_running_loop()
        seen: list[tuple[float, str]] = []
        done: asyncio.Future[None] = loop.create_future()

        def record(label: str) -> None:
            seen.append((loop.time(), label))

        for when, label in [(3.0, "c"), (1.0, "a"), (2.0, "b")]:
            loop.call_at(when, record, label)
        loop.call_later(4.0, done.set_result, None)
        await done
        return seen

    assert vtime.run(main()) == [(1.0, "a"), (2.0, "b"), (3.0, "c")]


_INTERLEAVING = textwrap.dedent(
    """
    import asyncio
    from swarm.actors import vtime

    async def interleaving() -> list[tuple[float, int]]:
        trace: list[tuple[float, int]] = []

        async def worker(i: int) -> None:
            for _ in range(50):
                await asyncio.sleep(0.003 * (i % 4 + 1) + 0.001 * i)
                trace.append((vtime.now(), i))

        async with asyncio.TaskGroup() as tg:
            for i in range(8):
                tg.create_task(worker(i))
        return trace
    """
)


def _interleaving_trace() -> list[tuple[float, int]]:
    scope: dict[str, Any] = {}
    exec(_INTERLEAVING, scope)
    trace: list[tuple[float, int]] = vtime.run(scope["interleaving"]())
    return trace


def test_the_same_program_gives_the_same_run() -> None:
    first = _interleaving_trace()
    second = _interleaving_trace()
    assert first == second
    assert len(first) == 400
    assert [t for t, _ in first] == sorted(t for t, _ in first)


def test_runs_are_identical_across_processes_and_hash_seeds() -> None:
    program = _INTERLEAVING + "\nprint(repr(vtime.run(interleaving())))\n"
    outputs = set()
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        done = subprocess.run(
            [sys.executable, "-c", program], capture_output=True, text=True, env=env, check=True
        )
        outputs.add(done.stdout)
    assert len(outputs) == 1
    assert outputs == {repr(_interleaving_trace()) + "\n"}


def test_a_timer_due_now_runs_even_far_from_time_zero() -> None:
    async def main() -> list[float]:
        loop = asyncio.get_running_loop()
        seen: list[float] = []
        done = loop.create_future()
        loop.call_at(loop.time(), lambda: seen.append(loop.time()))
        loop.call_later(0, lambda: seen.append(loop.time()))
        loop.call_at(loop.time() + 1e-9, done.set_result, None)
        await done
        await asyncio.sleep(0.1)
        seen.append(loop.time())
        return seen

    start = 1_700_000_000.0
    assert guarded(main(), start_time=start) == [start, start, start + 0.1]


def test_registered_socket_is_served_before_time_moves() -> None:
    async def main() -> tuple[bytes, float]:
        loop = asyncio.get_running_loop()
        a, b = socket.socketpair()
        a.setblocking(False)
        b.setblocking(False)
        got: asyncio.Future[bytes] = loop.create_future()

        def readable() -> None:
            if not got.done():
                got.set_result(a.recv(100))

        loop.add_reader(a.fileno(), readable)
        try:
            b.send(b"ping")
            data = await asyncio.wait_for(got, 10)
            return data, vtime.now()
        finally:
            loop.remove_reader(a.fileno())
            a.close()
            b.close()

    assert vtime.run(main()) == (b"ping", 0.0)


def test_a_pty_works_with_io_wait() -> None:
    async def main() -> bytes:
        loop = asyncio.get_running_loop()
        master, slave = os.openpty()
        os.set_blocking(slave, False)
        got: asyncio.Future[bytes] = loop.create_future()

        def readable() -> None:
            if not got.done():
                got.set_result(os.read(slave, 100))

        loop.add_reader(slave, readable)
        try:
            os.write(master, b"xbee\n")
            return await asyncio.wait_for(got, 60)
        finally:
            loop.remove_reader(slave)
            os.close(master)
            os.close(slave)

    assert vtime.run(main(), io_wait_s=5.0).strip() == b"xbee"


def test_threads_still_work_when_no_timer_is_armed() -> None:
    async def main() -> int:
        return await asyncio.to_thread(lambda: 6 * 7)

    assert vtime.run(main()) == 42


def test_runner_loop_factory() -> None:
    async def main() -> float:
        await asyncio.sleep(2)
        return asyncio.get_running_loop().time()

    with asyncio.Runner(loop_factory=lambda: vtime.new_event_loop(start_time=10)) as runner:
        assert runner.run(main()) == 12.0


def test_no_system_call_per_cycle_while_only_the_self_pipe_is_registered() -> None:
    async def main() -> tuple[int, float]:
        loop = asyncio.get_running_loop()
        real = loop._selector._real  # type: ignore[attr-defined]
        polls = 0
        select = real.select

        def counting(timeout: float | None = None) -> list[object]:
            nonlocal polls
            polls += 1
            return select(timeout)  # type: ignore[no-any-return]

        real.select = counting
        for _ in range(640):
            await asyncio.sleep(0.001)
        return polls, vtime.now()

    polls, now = vtime.run(main())
    assert polls <= 2 * 640 // 64 + 2  # one cycle in 64 still polls (signals, the self-pipe)
    assert now == pytest.approx(0.64)


def test_a_thread_handing_work_to_the_loop_is_served() -> None:
    async def main() -> int:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[int] = loop.create_future()
        thread = threading.Thread(target=lambda: loop.call_soon_threadsafe(done.set_result, 7))
        thread.start()
        thread.join()  # queued (and the loop woken) before the loop runs again
        loop.call_later(3600.0, lambda: None)  # a far timer: time must not jump to it first
        result = await done
        assert loop.time() == 0.0
        return result

    assert vtime.run(main()) == 7
