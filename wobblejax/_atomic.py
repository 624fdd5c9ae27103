"""Atomic output: write beside the target, move into place only when the write has finished."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def default_mode(directory: bool = False) -> int:
    """The mode a plainly created file (0o666) or directory (0o777) gets under the current umask.

    ``tempfile`` creates 0o600 files and 0o700 directories; finished outputs get the usual mode instead.
    """
    return (0o777 if directory else 0o666) & ~_umask()


def check_writable(path: str | os.PathLike, *, suffix: str | None = None) -> None:
    """Fail (ValueError, one line) before any work if ``path`` cannot be written as a new file."""
    target = Path(path)
    if suffix is not None and target.suffix.lower() != suffix:
        raise ValueError(f"cannot write {target}: the file is {suffix[1:].upper()}, so its name must end in {suffix}")
    if target.is_dir():
        raise ValueError(f"cannot write {target}: it is a directory")
    if not target.parent.is_dir():
        raise ValueError(f"cannot write {target}: directory {target.parent} does not exist")
    if not os.access(target.parent, os.W_OK):
        raise ValueError(f"cannot write {target}: directory {target.parent} is not writable")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, fsync: bool = False):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    A failed or interrupted write leaves nothing behind (ValueError if the directory does not exist).
    """
    target = Path(path)
    if not target.parent.exists():
        raise ValueError(f"cannot write {target}: directory {target.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix or ".tmp")
    except OSError as err:
        raise OSError(f"cannot write {target}: {err.strerror or err}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp, default_mode())
        try:
            os.replace(tmp, target)
        except OSError as err:  # name the user's path, not the temporary file's
            raise OSError(f"cannot write {target}: {err.strerror or err}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
