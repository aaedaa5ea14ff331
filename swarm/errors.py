"""The one error hierarchy of swarm.

Every exception the package raises on purpose derives from :class:`SwarmError`.
Foreign exceptions (``OSError``, ``serial.SerialException``, ``struct.error``, ...)
are wrapped at the seam where they occur, with ``raise ... from exc``, so callers
only ever need to catch these classes.

Loss is normal, not exceptional: a command cycle that runs out of retries is a
:class:`swarm.protocol.Failed` event, never an exception.
"""

from __future__ import annotations

__all__ = [
    "AuthenticationError",
    "ConfigError",
    "DecodeError",
    "FrameError",
    "LinkError",
    "LocalProtocolError",
    "ProtocolError",
    "RemoteProtocolError",
    "ReplayError",
    "SwarmError",
]


class SwarmError(Exception):
    """Base of every error swarm raises on purpose."""


class ConfigError(SwarmError):
    """A configuration file, URL or command-line value is invalid."""


class ProtocolError(SwarmError):
    """Base of every protocol error, local or remote."""


class LocalProtocolError(ProtocolError):
    """We asked the protocol to do something it cannot (our own misuse)."""


class RemoteProtocolError(ProtocolError):
    """The peer or the link gave us something impossible."""


class DecodeError(RemoteProtocolError):
    """Bytes that are not a valid swarm message (bad version, length or field)."""


class AuthenticationError(RemoteProtocolError):
    """A message whose authentication tag does not verify: forged or tampered."""


class ReplayError(AuthenticationError):
    """A correctly tagged message whose counter was already seen: a replay."""


class FrameError(RemoteProtocolError):
    """An XBee API frame that cannot be encoded or decoded."""


class LinkError(SwarmError):
    """A transport failed: a serial port, a radio module, an LCM link."""
