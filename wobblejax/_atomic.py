"""Atomic output: write beside the target, move into place only when the write has finished.

A command's output files are checked before its work (``check_output_file``) and land together
(``landing``): inside the block every ``atomic_path`` to one of them writes its temporary file and
defers the move into place to the block's end, where all of them move at once, or none if the block
failed. Report folders (``reproduce``, ``identify``) are written whole beside their final name
(``report_folder``), under a lock, so that a rerun can tell a killed run's leftover from a live one.
JSON outputs are written through ``json_safe`` (NaN as null: strict JSON).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

_LANDING: list[dict[Path, list[str]]] = []  # the open landing's targets -> their written temporary files


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def default_mode(directory: bool = False) -> int:
    """The mode a plainly created file (0o666) or directory (0o777) gets under the current umask.

    ``tempfile`` creates 0o600 files and 0o700 directories; finished outputs get the usual mode instead.
    """
    return (0o777 if directory else 0o666) & ~_umask()


_KINDS = {stat.S_ISFIFO: "a FIFO", stat.S_ISCHR: "a character device", stat.S_ISBLK: "a block device",
          stat.S_ISSOCK: "a socket", stat.S_ISDIR: "a directory"}  # fmt: skip


def check_output_file(path: str | os.PathLike, *, suffix: str | None = None) -> Path:
    """Fail (ValueError, one line) before any work if ``path`` cannot be written as a file; return the
    path the file will land at (a symlink to a regular file is written through: its target).

    The target must be absent or a regular file: a FIFO, a device, a socket or a directory, a symlink
    to one, or a link into ``/dev`` or ``/proc`` (``/dev/stdout``: a stream, whatever it points at) is
    refused, never replaced. Its folder must exist and take a
    new file: one is made there and removed (so ``/proc``, a read-only mount or a full quota fail now,
    not after the work)."""
    given = Path(path)
    if suffix is not None and given.suffix.lower() != suffix:
        raise ValueError(f"cannot write {given}: the file is {suffix[1:].upper()}, so its name must end in {suffix}")
    hops, hop = [], given.absolute()
    while hop.is_symlink() and len(hops) < 40:
        hop = Path(os.path.normpath(hop.parent / os.readlink(hop)))
        hops.append(hop)
    stream = next((h for h in hops if str(h).startswith(("/dev/", "/proc/"))), None)
    if stream is not None:  # /dev/stdout, /dev/fd/3, a link to a device: a stream, not a file to replace
        raise ValueError(f"cannot write {given}: it is a link to {stream}, a device or a process's stream; "
                         "give a file name")  # fmt: skip
    target = Path(os.path.realpath(given))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise ValueError(f"cannot write {given}: {err.strerror or err}") from None
    if mode is not None and not stat.S_ISREG(mode):
        kind = next((name for test, name in _KINDS.items() if test(mode)), "not a regular file")
        via = f" (through the link to {target})" if target != given.absolute() else ""
        raise ValueError(f"cannot write {given}: it is {kind}{via}; give a file name")
    if not target.parent.is_dir():
        raise ValueError(f"cannot write {given}: directory {given.parent} does not exist")
    try:
        fd, probe = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".probe")
    except OSError as err:
        raise ValueError(f"cannot write {given}: directory {given.parent}: {err.strerror or err}") from None
    os.close(fd)
    os.unlink(probe)
    return target


@contextlib.contextmanager
def landing(targets):
    """Within the block, ``atomic_path`` to any of ``targets`` (paths from ``check_output_file``)
    writes its temporary file and leaves it there; at the block's end all of them move into place,
    or, if the block fails, all are removed: a command's outputs are written as a set."""
    written: dict[Path, list[str]] = {Path(t): [] for t in targets}
    _LANDING.append(written)
    try:
        yield
        for target, tmps in written.items():
            for tmp in tmps:  # at most one each, unless a command writes a file twice (the last wins)
                os.replace(tmp, target)
    finally:
        _LANDING.remove(written)
        for tmps in written.values():
            for tmp in tmps:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, fsync: bool = False):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds (at the
    end of the open ``landing`` where that names ``path``).

    A failed or interrupted write leaves nothing behind (ValueError if the directory does not exist).
    """
    target = Path(path)
    if not target.parent.exists():
        raise ValueError(f"cannot write {target}: directory {target.parent} does not exist")
    landed = next((w for w in _LANDING if Path(os.path.realpath(target)) in w), None)
    if landed is not None:
        target = Path(os.path.realpath(target))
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
        if landed is not None:
            landed[target].append(tmp)  # moved into place by the landing, with the command's other outputs
            return
        try:
            os.replace(tmp, target)
        except OSError as err:  # name the user's path, not the temporary file's
            raise OSError(f"cannot write {target}: {err.strerror or err}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# ------------------------------------------------------------------ report folders


def _temporary_folder(out: Path) -> re.Pattern:
    """The name of a report folder's temporary twin: ``.NAME.`` and mkdtemp's 8 random characters."""
    return re.compile(rf"\.{re.escape(out.name)}\.[a-z0-9_]{{8}}")


def _own_or_partial(name: str, is_own) -> bool:
    """A report file, or ``atomic_path``'s temporary file of one (``.NAME.`` 8 characters, suffix)."""
    partial = re.fullmatch(r"\.(.+)\.[a-z0-9_]{8}(\.[A-Za-z0-9]+)?", name)
    return is_own(name) or (partial is not None and is_own(partial.group(1)))


def _try_lock(fd: int) -> bool:
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def check_report_folder(out: str | os.PathLike, is_own) -> None:
    """Fail (ValueError) before any work if ``out`` cannot become a report folder: it must be absent,
    empty or an earlier report (every entry a file that ``is_own(name)`` accepts: it is replaced whole),
    in a writable folder. Also removes the temporary folders of killed runs beside it (``.NAME.xxxxxxxx``,
    holding only report files, and unlocked: no running writer holds them)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a directory")
    parent = next((p for p in out.absolute().parents if p.exists()), Path("/"))
    if not parent.is_dir():
        raise ValueError(f"--out {out}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--out {out}: {parent} is not writable")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if not (p.is_file() and is_own(p.name)))
        if foreign:
            raise ValueError(
                f"--out {out}: holds files that are not a wobblejax report ({', '.join(foreign[:3])}"
                f"{', ...' if len(foreign) > 3 else ''}); choose a new or empty folder"
            )
    if out.parent.is_dir():
        pattern = _temporary_folder(out)
        for old in out.parent.iterdir():
            if not (pattern.fullmatch(old.name) and old.is_dir() and not old.is_symlink()):
                continue
            if not all(p.is_file() and _own_or_partial(p.name, is_own) for p in old.iterdir()):
                continue  # not clearly a report of ours: left alone
            fd = os.open(old, os.O_RDONLY)
            try:
                if _try_lock(fd):  # no writer holds it: a killed run's
                    shutil.rmtree(old, ignore_errors=True)
            finally:
                os.close(fd)


@contextlib.contextmanager
def report_folder(out: str | os.PathLike, is_own):
    """Yield a temporary folder beside ``out`` (locked while it is written); at the block's end it
    replaces ``out`` whole (an earlier report is removed; ``check_report_folder`` is run again first),
    or, if the block fails, it is removed: a failed or interrupted run leaves no half report, and a
    killed one's leftover is removed by the next run's check."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    os.chmod(tmp, default_mode(directory=True))  # mkdtemp makes it 0o700
    fd = os.open(tmp, os.O_RDONLY)
    try:
        _try_lock(fd)
        yield tmp
        check_report_folder(out, is_own)  # again: the folder may have changed while the work ran
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.close(fd)


def json_safe(value):
    """NaN and infinities as null, numpy scalars as Python numbers, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
