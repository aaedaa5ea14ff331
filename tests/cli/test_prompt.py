"""The operator prompt: answers in order, a clear error at end of input, Ctrl-C at once."""

from __future__ import annotations

import asyncio
import contextlib
import io
import os
import pty
import select
import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest

from swarm.cli.prompt import Prompter
from swarm.errors import InputEnded
from tests.helpers.signals import sigint_default

WAIT_S = 30.0  # a hang guard only: every wait below ends on an event, not on time


@pytest.fixture
def pipe() -> Iterator[tuple[int, int]]:
    read_fd, write_fd = os.pipe()
    yield read_fd, write_fd
    for fd in (read_fd, write_fd):
        with contextlib.suppress(OSError):
            os.close(fd)


def test_answers_come_in_order_however_they_are_written(pipe: tuple[int, int]) -> None:
    read_fd, write_fd = pipe
    out = io.StringIO()
    prompter = Prompter(read_fd, out)

    async def session() -> list[str]:
        os.write(write_fd, b"first\nsecond\r\nthi")
        answers = [await prompter.ask("one?"), await prompter.ask("two?")]
        asyncio.get_running_loop().call_soon(os.write, write_fd, b"rd\n")
        answers.append(await prompter.ask("three?"))
        return answers

    assert asyncio.run(session()) == ["first", "second", "third"]
    assert out.getvalue() == "one? two? three? "


def test_end_of_input_is_a_config_error(pipe: tuple[int, int]) -> None:
    read_fd, write_fd = pipe
    os.write(write_fd, b"partial answer")
    os.close(write_fd)
    with pytest.raises(InputEnded, match=r"standard input ended .* to: ready\?"):
        asyncio.run(Prompter(read_fd, io.StringIO()).ask("ready?"))


def test_a_stdin_that_cannot_be_watched_is_read_directly() -> None:
    with open(os.devnull, "rb") as null, pytest.raises(InputEnded, match="ended"):
        asyncio.run(Prompter(null.fileno(), io.StringIO()).ask("q?"))


def test_cancelling_stops_watching_stdin(pipe: tuple[int, int]) -> None:
    read_fd, _ = pipe

    async def session() -> bool:
        task = asyncio.ensure_future(Prompter(read_fd, io.StringIO()).ask("q?"))
        await asyncio.sleep(0)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        return asyncio.get_running_loop().remove_reader(read_fd)

    assert asyncio.run(session()) is False  # nothing was left registered


_ASK = "import asyncio; from swarm.cli.prompt import Prompter; asyncio.run(Prompter().ask('q?'))"


def _wait_for_prompt(fd: int) -> None:
    seen = b""
    while b"q?" not in seen:
        ready, _, _ = select.select([fd], [], [], WAIT_S)
        assert ready, "the prompt never appeared"
        seen += os.read(fd, 1024)


@pytest.mark.parametrize("stdin", ["pipe", "pty"])
def test_one_ctrl_c_ends_the_wait(stdin: str) -> None:
    """SIGINT at the prompt ends the process at once, whatever stdin is."""
    if stdin == "pty":
        master, slave = pty.openpty()
        child_stdin: int = slave
    else:
        child_stdin = subprocess.PIPE
    proc = subprocess.Popen(
        [sys.executable, "-c", _ASK],
        stdin=child_stdin,
        stdout=subprocess.PIPE,
        preexec_fn=sigint_default,
    )
    try:
        assert proc.stdout is not None
        _wait_for_prompt(proc.stdout.fileno())
        proc.send_signal(signal.SIGINT)
        assert proc.wait(WAIT_S) == -signal.SIGINT  # KeyboardInterrupt, first press
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
        if stdin == "pty":
            os.close(master)
            os.close(slave)
