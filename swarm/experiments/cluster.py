"""Trials on a Dask distributed cluster: the executor behind ``sweep --cluster``.

:func:`connect` opens a client to a running Dask scheduler (``tcp://HOST:PORT``) and gives
a :class:`DaskCluster`, an :class:`~swarm.experiments.trials.Executor` like the local
pool: each trial is one task, running :func:`~swarm.experiments.trials.guarded` on a
worker, and the pairs come back as the tasks finish. Dask is the optional ``cluster``
extra (``pip install 'swarm[cluster]'``); it is imported here only, when a cluster is
asked for. The workers must have swarm installed at the same version as the client.

Guaranteed: a trial's result is the same as on the pool (the task is the same pure
function of the same description). A trial that raises is ``on_error``'s result, as on the
pool; a task the cluster could not finish (its worker died more often than the scheduler
allows, ``KilledWorker``; or it was cancelled) is ``on_error``'s result with that error's
text, and the others go on. A scheduler that cannot be reached within the connect timeout,
or that is lost during the run, is one :class:`~swarm.errors.LinkError`.

Not guaranteed: which worker runs which trial, or the order in which they finish.
"""

from __future__ import annotations

import logging
import re
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

from swarm.errors import ConfigError, LinkError
from swarm.experiments.trials import guarded

__all__ = ["CONNECT_TIMEOUT_S", "DaskCluster", "check_address", "connect"]

D = TypeVar("D")
R = TypeVar("R")

CONNECT_TIMEOUT_S = 5.0
"""How long :func:`connect` waits for the scheduler by default."""

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):\d{1,5}$")

INSTALL_HINT = "pip install 'swarm[cluster]'"


def check_address(address: str, option: str = "--cluster") -> str:
    """``address`` if it is a scheduler address ``tcp://HOST:PORT`` (or ``tls://``)."""
    match = _ADDRESS.match(address)
    if match is None or not 0 < int(address.rsplit(":", 1)[1]) < 65536:
        raise ConfigError(f"{option}: expected a scheduler as tcp://HOST:PORT, got {address!r}")
    return address


def _distributed(option: str) -> Any:
    try:
        import distributed
    except ImportError:
        raise ConfigError(
            f"{option}: running on a Dask cluster needs Dask's distributed scheduler: "
            f"{INSTALL_HINT}"
        ) from None
    return distributed


@contextmanager
def connect(
    address: str,
    *,
    timeout_s: float = CONNECT_TIMEOUT_S,
    option: str = "--cluster",
    quiet: bool = False,
) -> Iterator[DaskCluster]:
    """A :class:`DaskCluster` on the scheduler at ``address``, closed on leaving.

    ``quiet`` silences the Dask client's own error log until it is closed (it logs a lost
    scheduler's failed reconnections, which reach the caller as one ``LinkError``)."""
    check_address(address, option)
    distributed = _distributed(option)
    with _quiet_client_log(quiet):
        try:
            client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise LinkError(
                f"{option} {address}: no Dask scheduler answered within {timeout_s:g} s"
            ) from exc
        try:
            yield DaskCluster(client, address)
        finally:
            client.close()


@contextmanager
def _quiet_client_log(quiet: bool) -> Iterator[None]:
    log = logging.getLogger("distributed.client")  # set up by Dask on import: after it
    level = log.level
    if quiet:
        log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


@dataclass(frozen=True, slots=True)
class DaskCluster:
    """The trials as tasks of a Dask ``Client`` (see the module docstring)."""

    client: Any
    address: str

    def map_unordered(
        self, trial: Callable[[D], R], setups: Sequence[D], on_error: Callable[[D, str], R]
    ) -> Iterator[tuple[int, R]]:
        if not setups:
            return
        distributed = _distributed("--cluster")
        batch = uuid.uuid4().hex[:12]
        n = len(setups)
        futures: list[Any] = self.client.map(
            guarded,
            [trial] * n,
            list(setups),
            [on_error] * n,
            key=[f"swarm-trial-{batch}-{i}" for i in range(n)],
            pure=False,
        )
        index = {future.key: i for i, future in enumerate(futures)}
        pending = set(index)
        try:
            for future in distributed.as_completed(futures, loop=self.client.loop):
                i = index[future.key]
                pending.discard(future.key)
                yield i, self._result(future, setups[i], on_error)
                future.release()
        finally:
            if pending:
                self.client.cancel([f for f in futures if f.key in pending])

    def _result(self, future: Any, setup: D, on_error: Callable[[D, str], R]) -> R:
        try:
            result: R = future.result()
        except Exception as exc:  # the cluster lost the task: a failed trial, as on the pool
            if self.client.status != "running":
                raise LinkError(f"--cluster {self.address}: lost the Dask scheduler") from exc
            return on_error(setup, f"{type(exc).__name__}: {exc}")
        return result
