"""The byte-transport seam between a radio actor and an XBee module.

Everything above this interface (the XBee frame codec, the radio actor, the
protocol) is the same on hardware and in simulation. Below it there is either a
real serial port (pyserial-asyncio: ``serial:///dev/ttyUSB0?baud=57600&api=1``,
a pty made by the emulator is opened the same way), an in-memory pipe to an
emulated module inside the simulated world (``emulated://NAME``), or one of pyserial's
own URL handlers (``loop://``, ``spy://PORT?file=LOG``). Which schemes exist, which keys
each takes and how each opens is one registry,
:data:`swarm.actors.serial_link.PORT_SCHEMES`.

A :class:`ByteStream` guarantees:

- ``read()`` returns at least one byte, in order, nothing duplicated or invented
  by the transport itself (a real serial line may still corrupt bytes; the frame
  decoder deals with that);
- when the transport is gone (unplugged, closed, EOF), ``read()`` and ``write()``
  raise :class:`swarm.errors.LinkError` naming the port, never another exception;
- ``write()`` returns once the bytes are handed to the transport (not once they
  are on the air).

URL grammar: ``scheme://path?key=value&...`` with ``baud`` (default 57600) and
``api`` (1 or 2, default 1), each at most once, plus the keys the scheme itself takes
(``spy://``: pyserial's ``file``, ``color``, ``raw``, ``all``), kept in
:attr:`PortSpec.options` for its opener. :func:`parse_port_url` checks it and raises
:class:`swarm.errors.ConfigError` with a clear message for anything else: an unknown
scheme (the message lists the known ones), a path where the scheme takes none
(``loop://``) or none where it needs one, or any other key (usually a typo).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable
from urllib.parse import parse_qsl, urlsplit

from swarm.errors import ConfigError

__all__ = ["URL_KEYS", "ByteStream", "PortSpec", "SchemeGrammar", "parse_port_url"]

_BAUD_RATES = (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200)
URL_KEYS = ("baud", "api")
"""The query keys every port URL may carry."""


class SchemeGrammar(Protocol):
    """What :func:`parse_port_url` needs to know of a scheme."""

    @property
    def keys(self) -> tuple[str, ...]:
        """Query keys of its own, beyond :data:`URL_KEYS`, passed to its opener."""
        ...

    @property
    def takes_path(self) -> bool:
        """True if its URLs name a device (``serial://PATH``), False if they name none."""
        ...


@runtime_checkable
class ByteStream(Protocol):
    """A duplex byte stream to one XBee module."""

    @property
    def name(self) -> str:
        """Human-readable port name for error messages (e.g. ``/dev/ttyUSB0``)."""
        ...

    async def read(self) -> bytes: ...

    async def write(self, data: bytes) -> None: ...

    async def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class PortSpec:
    """A parsed port URL."""

    scheme: str
    path: str
    baud: int = 57600
    api_mode: int = 1
    options: tuple[tuple[str, str], ...] = ()
    """The scheme's own query keys and values, in URL order."""

    @property
    def escaped(self) -> bool:
        """True for API mode 2 (escaped framing)."""
        return self.api_mode == 2

    def __str__(self) -> str:
        extra = "".join(f"&{key}={value}" for key, value in self.options)
        return f"{self.scheme}://{self.path}?baud={self.baud}&api={self.api_mode}{extra}"


def parse_port_url(url: str, schemes: Mapping[str, SchemeGrammar] | None = None) -> PortSpec:
    """Parse ``serial:///dev/ttyUSB0?baud=57600&api=1``, ``emulated://bot1``, ``loop://``...

    A bare device path (``/dev/ttyUSB0``) is accepted as ``serial://`` for convenience.
    ``schemes`` defaults to the radio's registry,
    :data:`swarm.actors.serial_link.PORT_SCHEMES`.
    """
    if schemes is None:
        # serial_link builds on this module, so its registry is looked up on first use.
        from swarm.actors.serial_link import PORT_SCHEMES

        schemes = PORT_SCHEMES
    if url.startswith("/"):
        url = "serial://" + url
    parts = urlsplit(url)
    grammar = schemes.get(parts.scheme)
    if grammar is None:
        raise ConfigError(
            f"port URL {url!r}: unknown scheme {parts.scheme!r}; use one of "
            + ", ".join(f"{s}://" for s in schemes)
        )
    path = parts.netloc + parts.path
    if grammar.takes_path and not path:
        raise ConfigError(f"port URL {url!r} names no device")
    if path and not grammar.takes_path:
        raise ConfigError(f"port URL {url!r}: {parts.scheme}:// names no device, got {path!r}")
    options = _options(url, parts.query, grammar.keys)
    baud = _int_option(url, options, "baud", 57600)
    if baud not in _BAUD_RATES:
        raise ConfigError(f"port URL {url!r}: baud must be one of {_BAUD_RATES}, got {baud}")
    api = _int_option(url, options, "api", 1)
    if api not in (1, 2):
        raise ConfigError(f"port URL {url!r}: api must be 1 or 2 (XBee API mode), got {api}")
    return PortSpec(parts.scheme, path, baud, api, tuple(options.items()))


def _options(url: str, query: str, own_keys: tuple[str, ...]) -> dict[str, str]:
    known = (*URL_KEYS, *own_keys)
    options: dict[str, str] = {}
    for key, value in parse_qsl(query, keep_blank_values=True):
        if key not in known:
            raise ConfigError(
                f"port URL {url!r}: unknown key {key!r}; the keys are {', '.join(known)}"
            )
        if key in options:
            raise ConfigError(f"port URL {url!r}: {key} is given twice")
        options[key] = value
    return options


def _int_option(url: str, options: dict[str, str], key: str, default: int) -> int:
    raw = options.pop(key, None)
    if raw is None:
        return default
    try:
        return int(raw)
    except ValueError as exc:
        raise ConfigError(f"port URL {url!r}: {key} must be an integer, got {raw!r}") from exc
