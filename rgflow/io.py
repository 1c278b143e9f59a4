"""Files: atomic writes, checkpoints and user populations (an edge: no physics here).

Temporary files of an atomic write are named ``.NAME.HOST.PID.RANDOM.tmp`` next to the target
``NAME``: :func:`clean_stale_temporaries` removes those of processes on this host that are no
longer alive (a write interrupted by a kill), never those of a live writer or of another host.

A checkpoint (format ``rgflow-pool-checkpoint-2``) stores a SHA-256 checksum of every array
(name, dtype, shape and bytes) in its metadata; :func:`load_checkpoint` checks them, so a
truncated, bit-flipped or edited file is reported as damaged (:class:`CheckpointDamagedError`,
naming the file) instead of being used.  Format-1 checkpoints (before checksums) are still
read, with a :class:`UserWarning` that only their structure (shape, dtype, finiteness, sizes)
can be checked, not their contents.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import socket
import tempfile
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from rgflow.errors import InputError, OutputError

CHECKPOINT_FORMAT = "rgflow-pool-checkpoint-2"
#: Older checkpoint formats that are still read (without checksums).
LEGACY_CHECKPOINT_FORMATS = ("rgflow-pool-checkpoint-1",)


class CheckpointMismatchError(InputError):
    """A checkpoint that belongs to other parameters or another version."""


class CheckpointDamagedError(CheckpointMismatchError):
    """A checkpoint that cannot be trusted: unreadable, truncated, or its arrays do not match
    their checksums or the run's parameters."""


# ------------------------------------------------------------------------------ processes
def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def process_start_time(pid: int) -> str | None:
    """Start time of process ``pid`` (Linux ``/proc``; None where unknown), which tells a live
    process from a later one that reuses its pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[-1].split()[19]


def pid_alive(pid: int, start_time: str | None = None) -> bool:
    """Whether process ``pid`` of this host is alive (zombies count as dead); with
    ``start_time``, whether it is still the process that started then."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return not Path("/proc/self/stat").exists()  # no /proc: trust os.kill
    except OSError:
        return True
    fields = stat.rsplit(")", 1)[-1].split()
    if fields[0] in ("Z", "X"):
        return False
    return start_time is None or fields[19] == start_time


# ------------------------------------------------------------------------------ writes
def temporary_prefix(target: Path) -> str:
    """Name prefix of this process's temporaries for ``target``."""
    return f".{target.name}.{_host()}.{os.getpid()}."


_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[^.]+\.tmp$")


def clean_stale_temporaries(folder: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove temporaries of interrupted atomic writes in ``folder`` and return them.

    Only files named as :func:`atomic_write` names them, written by a process of this host
    that is no longer alive; with ``name``, only the temporaries of that target file.  A live
    writer's temporary (another run writing into the same folder) is never touched.
    """
    removed: list[Path] = []
    directory = Path(folder)
    if not directory.is_dir():
        return removed
    host = _host()
    for path in directory.glob(".*.tmp"):
        match = _TEMPORARY.match(path.name)
        if match is None or match["host"] != host or (name is not None and match["name"] != name):
            continue
        pid = int(match["pid"])
        if pid == os.getpid() or pid_alive(pid):
            continue
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
    return removed


def write_error(path: str | os.PathLike, exc: OSError) -> OutputError:
    """The one-line error of a failed write of ``path`` (disk full, permissions, ...)."""
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return OutputError(
            f"cannot write {path}: {reason} (disk full); nothing finished is lost: free some "
            "space and run the same command again to resume"
        )
    return OutputError(f"cannot write {path}: {reason}")


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> None:
    """Write a file atomically: ``write(fileobj)`` into a temporary file, fsync, rename.

    A reader (or a resumed run) sees either the old file or the complete new one, never a
    partial file, even if the process is killed at any point.  The temporary sits next to
    the target (name: :func:`temporary_prefix`); it is removed on any error, and a failed
    write (``OSError``: disk full, ...) raises :class:`~rgflow.errors.OutputError` naming the
    file, with the old file intact.
    """
    target = Path(path)
    tmp = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=temporary_prefix(target), suffix=".tmp", dir=target.parent
        )
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise write_error(target, exc) from None
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise


# ------------------------------------------------------------------------------ checkpoints
def array_checksum(array: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and bytes (hex)."""
    array = np.ascontiguousarray(array)
    digest = hashlib.sha256(f"{array.dtype.str}|{array.shape}|".encode())
    digest.update(memoryview(array).cast("B") if array.size else b"")
    return digest.hexdigest()


def save_checkpoint(
    path: str | os.PathLike, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> None:
    """Atomically save a checkpoint: JSON metadata (with a checksum of every array) plus the
    named arrays (``.npz``)."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    checksums = {k: array_checksum(v) for k, v in arrays.items()}
    header = {**meta, "format": CHECKPOINT_FORMAT, "checksums": checksums}
    payload = {"__meta__": np.frombuffer(json.dumps(header, sort_keys=True).encode(), np.uint8)}
    payload.update(arrays)
    atomic_write(path, lambda fh: np.savez(fh, **payload))


def _damaged(path: str | os.PathLike, what: str) -> CheckpointDamagedError:
    return CheckpointDamagedError(
        f"checkpoint: {path} is damaged ({what}); delete it, or pass restart=True to start the "
        "run from scratch"
    )


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load a checkpoint written by :func:`save_checkpoint` and check its checksums.

    Raises
    ------
    CheckpointMismatchError
        Not an rgflow checkpoint (another file, another format).
    CheckpointDamagedError
        Truncated or corrupt (unreadable, or an array that does not match its checksum).
    """
    file = Path(path)
    try:
        with np.load(file, allow_pickle=False) as data:
            if "__meta__" not in data.files:
                raise CheckpointMismatchError(
                    f"checkpoint: {file} is not an rgflow checkpoint (no metadata)"
                )
            raw = bytes(data["__meta__"])
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except CheckpointMismatchError:
        raise
    except FileNotFoundError:
        raise CheckpointMismatchError(f"checkpoint: {file} does not exist") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        if not zipfile.is_zipfile(file) and not _looks_like_zip(file):
            raise CheckpointMismatchError(
                f"checkpoint: {file} is not an rgflow checkpoint ({exc})"
            ) from None
        raise _damaged(file, f"unreadable: {exc}") from None
    except Exception as exc:  # zlib.error, struct.error, ...: a damaged archive
        raise _damaged(file, f"unreadable: {type(exc).__name__}: {exc}") from None
    try:
        meta = json.loads(raw.decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _damaged(file, f"metadata unreadable: {exc}") from None
    if not isinstance(meta, dict):
        raise _damaged(file, "metadata is not a mapping")
    fmt = meta.get("format")
    if fmt in LEGACY_CHECKPOINT_FORMATS:
        warnings.warn(
            f"checkpoint: {file} has the older format {fmt!r} without checksums: only its "
            "structure can be checked, not its contents",
            UserWarning,
            stacklevel=2,
        )
        return meta, arrays
    if fmt != CHECKPOINT_FORMAT:
        raise CheckpointMismatchError(
            f"checkpoint: {file} has format {fmt!r}, expected {CHECKPOINT_FORMAT!r}"
        )
    checksums = meta.get("checksums")
    if not isinstance(checksums, dict) or set(checksums) != set(arrays):
        raise _damaged(file, "its arrays do not match the list in its metadata")
    for name, array in arrays.items():
        if array_checksum(array) != checksums[name]:
            raise _damaged(file, f"array {name!r} does not match its checksum")
    return meta, arrays


def _looks_like_zip(file: Path) -> bool:
    """Whether the file starts like a zip archive (a truncated one has no directory)."""
    try:
        with open(file, "rb") as fh:
            return fh.read(4) == b"PK\x03\x04"
    except OSError:
        return False


# ------------------------------------------------------------------------------ populations
def load_population(path: str | os.PathLike) -> np.ndarray:
    """Load a user population of full ``p`` tensors from ``.npy`` or ``.npz`` (key ``p``).

    A missing, truncated or corrupt file (or a pickle, which is never loaded) raises
    :class:`~rgflow.errors.InputError` naming the file.
    """
    file = Path(path)
    if not file.exists():
        raise InputError(f"population: file {file} does not exist")
    try:
        if file.suffix == ".npz":
            with np.load(file, allow_pickle=False) as data:
                if "p" not in data.files:
                    raise InputError(
                        f"population: {file} has no array named 'p' (found {', '.join(data.files)})"
                    )
                return np.asarray(data["p"])
        return np.asarray(np.load(file, allow_pickle=False))
    except InputError:
        raise
    except Exception as exc:  # OSError, EOFError, BadZipFile, ValueError ("pickled data"), ...
        raise InputError(
            f"population: cannot read {file}: not a valid .npy/.npz file (truncated, corrupt, "
            f"or not written by numpy.save / numpy.savez: {type(exc).__name__}); write it "
            "again with numpy.save"
        ) from None
