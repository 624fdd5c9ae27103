"""The on-disk store of a batch: a directory of per-chunk .npz files, each written atomically, plus a
manifest that fingerprints the whole batch, so that a resumed run can only continue the same sweep."""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from ._atomic import atomic_path

#: The store's format, in every manifest and fingerprint (2: the device count in the fingerprint, a
#: checksum of its contents in every chunk).
FORMAT = "wobblejax-sweep-2"


def fingerprint(members: dict[str, np.ndarray], settings: dict, chunk_size: int, devices: int) -> str:
    """What a sweep computes: its members, settings, chunk size and the number of devices a chunk is
    sharded over (each device runs its own loop on its block: another layout can change a member's
    last bits, so a resume on another layout would not be bit for bit)."""
    h = hashlib.sha256()
    h.update(json.dumps({**settings, "chunk_size": chunk_size, "devices": devices, "format": FORMAT},
                        sort_keys=True).encode())  # fmt: skip
    for name in sorted(members):
        h.update(name.encode())
        h.update(np.ascontiguousarray(members[name], dtype=np.float64).tobytes())
    return h.hexdigest()


def checksum(columns: dict[str, np.ndarray]) -> str:
    """SHA-256 of a chunk's columns (names, dtypes, shapes and bytes): an edit of any value shows."""
    h = hashlib.sha256()
    for name in sorted(columns):
        arr = np.ascontiguousarray(columns[name])
        h.update(f"{name}:{arr.dtype.str}:{arr.shape};".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


class ChunkStore:
    """``out/manifest.json`` + ``out/chunk_NNNNNN.npz``.

    The sweep holds an exclusive lock on ``out/.lock`` (``flock``, released by the kernel when the
    process ends, even by SIGKILL) from the check of the manifest until the sweep ends, so two sweeps
    never share a folder: the second is refused. Every chunk file carries the sweep's fingerprint and a
    checksum of its contents, both checked on load; a damaged, edited or foreign chunk is computed
    again, with a warning naming it. A resume on another device count is refused (``fingerprint``).
    """

    def __init__(self, out, fingerprint: str, n: int, chunk_size: int, resume: bool, devices: int):
        self.dir = Path(out)
        self.fingerprint = fingerprint
        self.devices = devices
        self._lock = None
        self._open(fingerprint, n, chunk_size, resume)

    def _claim(self) -> None:
        """Take the folder's lock, or refuse: another sweep is running on it."""
        import fcntl

        fd = os.open(self.dir / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ValueError(
                f"{self.dir} is in use by another running sweep; wait for it to finish or use a new directory"
            ) from None
        self._lock = fd

    def close(self) -> None:
        """Release the folder (the end of the sweep)."""

        if self._lock is not None:
            os.close(self._lock)  # closing the descriptor releases the flock
            self._lock = None

    def _open(self, fingerprint: str, n: int, chunk_size: int, resume: bool) -> None:
        manifest = self.dir / "manifest.json"
        info = {"format": FORMAT, "fingerprint": fingerprint, "members": n, "chunk_size": chunk_size,
                "devices": self.devices}  # fmt: skip
        if self.dir.exists() and not self.dir.is_dir():
            raise ValueError(f"{self.dir} exists and is not a directory (out=, CLI --out)")
        self.dir.mkdir(parents=True, exist_ok=True)  # like mkdir -p: out= names a directory
        self._claim()
        try:
            if manifest.exists():
                self._check(manifest, fingerprint, resume)
            else:
                with atomic_path(manifest, fsync=True) as tmp:
                    tmp.write_text(json.dumps(info, indent=1))
            self._remove_stale()
        except BaseException:
            self.close()
            raise

    def _check(self, manifest: Path, fingerprint: str, resume: bool) -> None:
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError):
            raise ValueError(f"{self.dir}: unreadable manifest.json") from None
        if not resume:
            raise ValueError(
                f"{self.dir} already holds a sweep; resume it (resume=True, CLI --resume) or use a new directory"
            )
        if not isinstance(old, dict) or old.get("format") != FORMAT:
            written = old.get("format") if isinstance(old, dict) else None
            raise ValueError(f"{self.dir} holds a sweep in another store format ({written}; this wobblejax writes "
                             f"{FORMAT}); use a new directory")  # fmt: skip
        if old.get("fingerprint") != fingerprint and old.get("devices") != self.devices:
            raise ValueError(
                f"{self.dir} was computed on {old.get('devices')} devices and this run has {self.devices}: a chunk's "
                "last bits depend on the layout, so it cannot resume bit for bit; run it with the same device count "
                "(XLA_FLAGS=--xla_force_host_platform_device_count on the CPU) or use a new directory"
            )
        if old.get("fingerprint") != fingerprint:
            raise ValueError(
                f"{self.dir} holds a different sweep (other values, settings or chunk size); use a new directory"
            )

    def _remove_stale(self) -> None:
        """Temporary chunk files of a killed run (``.chunk_NNNNNN.npz.*``): nobody else writes here now."""
        import contextlib

        for tmp in self.dir.glob(".chunk_*.npz.*"):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()

    def path(self, k: int) -> Path:
        return self.dir / f"chunk_{k:06d}.npz"

    def load(self, k: int, start: int, stop: int):
        """The columns of chunk k, or None if it is missing; a damaged or foreign chunk (another
        sweep's fingerprint, other bounds) is None with a warning: it is computed again."""
        path = self.path(k)
        if not path.exists():
            return None
        try:
            with np.load(path) as data:
                if "fingerprint" not in data.files or str(data["fingerprint"]) != self.fingerprint:
                    why = "it belongs to another sweep"
                elif int(data["start"]) != start or int(data["stop"]) != stop:
                    why = f"it holds members {int(data['start'])}-{int(data['stop'])}, not {start}-{stop}"
                elif "checksum" not in data.files:
                    why = "it has no checksum of its contents"
                else:
                    skip = ("start", "stop", "fingerprint", "checksum")
                    columns = {name: data[name] for name in data.files if name not in skip}
                    if checksum(columns) == str(data["checksum"]):
                        return columns
                    why = "its contents do not match its checksum (edited or damaged)"
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
            why = f"unreadable ({type(err).__name__})"  # a file cut short outside wobblejax
        import warnings

        warnings.warn(f"{path}: {why}; computing this chunk again", RuntimeWarning, stacklevel=2)
        return None

    def save(self, k: int, start: int, stop: int, columns: dict) -> None:
        with atomic_path(self.path(k), fsync=True) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, start=start, stop=stop, fingerprint=np.str_(self.fingerprint),
                     checksum=np.str_(checksum(columns)), **columns)  # fmt: skip
