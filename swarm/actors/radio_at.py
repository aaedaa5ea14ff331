"""The radio actor's AT commands: the request queue and the configuration sequence.

Theory of operation
-------------------
:meth:`RadioActor.at <swarm.actors.radio.RadioActor.at>` puts an :class:`AtRequest` in
the radio's :class:`AtQueue` and wakes its writer. The writer takes AT requests before
any TX frame (:meth:`AtQueue.next_command`); each gets a frame id from the radio's id
space, shared with TX frames, and then waits under that id for the
:class:`~swarm.protocol.xbee.AtResponse` the reader passes to
:meth:`AtQueue.on_response`. A response matches only a request with the same frame id
*and* command.

Configuration (:func:`configure_module`, in order; each response's status is checked):
``AP`` is read and set to the port's API mode if it differs, then the settings of
:func:`~swarm.actors.radio_config.at_settings`: ``MY`` (``mac_base + address``, see
:mod:`swarm.actors.radio_config`), ``CH``, ``ID``, optionally ``PL`` and ``EE``/``KY``.
Then, with ``verify_settings``, each value marked ``verify`` is read back and
compared, then ``VR`` is read into ``firmware_version``, then ``WR`` is sent if
``write_to_flash``.

Guaranteed
----------
- A call (:meth:`AtQueue.call`) returns the module's value or raises
  :class:`~swarm.errors.LinkError` naming the port and the command: no response within
  the timeout, a status other than OK (naming the value and the status), or the session
  ending (:meth:`AtQueue.fail_all`). However it ends, the request is no longer queued
  or waiting, so a late response does not match it.
- Configuration stops at the first failure, a LinkError; a value that reads back
  different from what was set names the command and both values.

Not guaranteed
--------------
- A command that timed out may still have been run by the module.
- Read-back compares values as integers, and skips settings not marked ``verify``
  (``KY`` reads back empty).
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from swarm.actors.radio_config import RadioConfig, at_settings
from swarm.errors import LinkError
from swarm.protocol.xbee import AtCommand, AtResponse, AtStatusCode

__all__ = ["AtPort", "AtQueue", "AtRequest", "configure_module"]


@dataclass(slots=True)
class AtRequest:
    command: str
    parameter: bytes
    future: asyncio.Future[AtResponse]
    frame_id: int = 0


class AtQueue:
    """AT requests: queued until the writer takes one, then waiting for the response."""

    def __init__(self, wake: asyncio.Event) -> None:
        self._wake = wake  # the writer's
        self._queue: deque[AtRequest] = deque()
        self._waiting: dict[int, AtRequest] = {}

    async def call(self, port: str, command: str, parameter: bytes, timeout_s: float) -> bytes:
        """Queue one AT command, wait for its response, return its value."""
        future: asyncio.Future[AtResponse] = asyncio.get_running_loop().create_future()
        request = AtRequest(command, parameter, future)
        self._queue.append(request)
        self._wake.set()
        try:
            response = await asyncio.wait_for(future, timeout_s)
        except TimeoutError:
            raise LinkError(
                f"{port}: AT {command} got no response within {timeout_s:g} s"
            ) from None
        finally:
            self._forget(request)
        if response.status != AtStatusCode.OK:
            status = response.status
            name = status.name if isinstance(status, AtStatusCode) else f"status {status}"
            value = f"={parameter.hex()}" if parameter else " (query)"
            raise LinkError(f"{port}: AT {command}{value} refused by the module: {name}")
        return response.value

    def next_command(self, allocate_id: Callable[[], int]) -> AtCommand | None:
        """The oldest queued request as a frame, now waiting under a new frame id."""
        if not self._queue:
            return None
        request = self._queue.popleft()
        request.frame_id = allocate_id()
        self._waiting[request.frame_id] = request
        return AtCommand(request.frame_id, request.command, request.parameter)

    def in_use(self, frame_id: int) -> bool:
        """True while a request waits for a response under ``frame_id``."""
        return frame_id in self._waiting

    def on_response(self, frame: AtResponse) -> bool:
        """Settle the request ``frame`` answers; False if it answers none."""
        request = self._waiting.get(frame.frame_id)
        if request is None or request.command != frame.command:
            return False
        del self._waiting[frame.frame_id]
        if not request.future.done():
            request.future.set_result(frame)
        return True

    def fail_all(self, port: str, reason: str) -> None:
        """End every request, queued or waiting, with a LinkError giving ``reason``."""
        for request in [*self._queue, *self._waiting.values()]:
            if not request.future.done():
                request.future.set_exception(LinkError(f"{port}: AT {request.command}: {reason}"))
        self._queue.clear()
        self._waiting.clear()

    def _forget(self, request: AtRequest) -> None:
        if request in self._queue:
            self._queue.remove(request)
        if self._waiting.get(request.frame_id) is request:
            del self._waiting[request.frame_id]


class AtPort(Protocol):
    """What :func:`configure_module` needs: a radio that runs AT commands."""

    firmware_version: int | None

    @property
    def port(self) -> str: ...

    async def at(
        self, command: str, parameter: bytes = b"", *, timeout_s: float | None = None
    ) -> bytes: ...


async def configure_module(radio: AtPort, config: RadioConfig, api_mode: int) -> None:
    """Configure the module behind ``radio`` for ``config``; see the module docstring."""
    mode = await radio.at("AP")
    if int.from_bytes(mode, "big") != api_mode:
        await radio.at("AP", bytes((api_mode,)))
    settings = at_settings(config)
    for setting in settings:
        await radio.at(setting.command, setting.value)
    if config.verify_settings:
        for setting in settings:
            if not setting.verify:
                continue
            got = await radio.at(setting.command)
            if int.from_bytes(got, "big") != int.from_bytes(setting.value, "big"):
                raise LinkError(
                    f"{radio.port}: AT {setting.command} reads back {got.hex() or 'empty'}"
                    f" after being set to {setting.value.hex()}"
                )
    radio.firmware_version = int.from_bytes(await radio.at("VR"), "big")
    if config.write_to_flash:
        await radio.at("WR")
