"""A bot's boot epoch, kept in its state directory and raised on every start.

The protocol tells a restarted bot from its old self by its epoch (docs/protocol.md): a
peer delivers each command at most once per (sender, epoch, seq), and takes a higher epoch
as a new incarnation. So the epoch must rise across restarts, power cuts included.
:func:`next_epoch` reads ``DIR/epoch`` (absent: 0), writes the next value durably (a
temporary file, ``fsync``, rename, ``fsync`` of the directory) and only then returns it,
so a bot never sends under an epoch that is not on disk.

Guaranteed: successive calls on one directory return strictly rising epochs, also when a
process is killed at any point (a kill before the rename leaves the old value, and the
next start takes the next one). A file that does not hold an epoch, a directory that
cannot be made or written, and an epoch at its maximum are each a
:class:`~swarm.errors.ConfigError` naming the path. Not guaranteed: two processes
starting at the same moment on one directory get distinct epochs (run one bot per
directory).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from swarm.errors import ConfigError
from swarm.protocol.message import MAX_EPOCH

__all__ = ["EPOCH_FILE", "next_epoch", "read_epoch"]

EPOCH_FILE = "epoch"


def read_epoch(state_dir: Path) -> int:
    """The epoch last written in ``state_dir`` (0 if none)."""
    path = state_dir / EPOCH_FILE
    try:
        text = path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        return 0
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the boot epoch: {exc}") from exc
    if not text.isdigit() or int(text) > MAX_EPOCH:
        raise ConfigError(
            f"{path}: must hold the boot epoch, an integer 0..{MAX_EPOCH}, got {text[:20]!r}"
        )
    return int(text)


def next_epoch(state_dir: Path) -> int:
    """Raise the epoch in ``state_dir`` by one, durably; the new epoch."""
    try:
        state_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{state_dir}: cannot make the state directory: {exc}") from exc
    epoch = read_epoch(state_dir) + 1
    if epoch > MAX_EPOCH:
        raise ConfigError(f"{state_dir / EPOCH_FILE}: the boot epoch is at its maximum")
    _write_durably(state_dir / EPOCH_FILE, f"{epoch}\n")
    return epoch


def _write_durably(path: Path, text: str) -> None:
    try:
        fd, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="ascii") as out:
                out.write(text)
                out.flush()
                os.fsync(out.fileno())
            os.replace(temp, path)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the boot epoch: {exc}") from exc
