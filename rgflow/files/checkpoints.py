"""Checkpoints of long runs (an edge: no physics here).

A checkpoint (format ``rgflow-pool-checkpoint-2``) stores a SHA-256 checksum of every array
(name, dtype, shape and bytes) in its metadata; :func:`load_checkpoint` checks them, so a
truncated, bit-flipped or edited file is reported as damaged (:class:`CheckpointDamagedError`,
naming the file) instead of being used.  Format-1 checkpoints (before checksums) are still
read, with a :class:`UserWarning` that only their structure (shape, dtype, finiteness, sizes)
can be checked, not their contents.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from rgflow.errors import CheckpointDamagedError, CheckpointMismatchError
from rgflow.files.arrays import load_failure
from rgflow.files.atomic import atomic_write

CHECKPOINT_FORMAT = "rgflow-pool-checkpoint-2"
#: Older checkpoint formats that are still read (without checksums).
LEGACY_CHECKPOINT_FORMATS = ("rgflow-pool-checkpoint-1",)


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


def damaged(path: str | os.PathLike, what: str) -> CheckpointDamagedError:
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
                f"checkpoint: {file} is not an rgflow checkpoint ({load_failure(exc)})"
            ) from None
        raise damaged(file, f"unreadable, {load_failure(exc)}") from None
    except Exception as exc:  # zlib.error, struct.error, ...: a damaged archive
        raise damaged(file, f"unreadable, {load_failure(exc)}") from None
    try:
        meta = json.loads(raw.decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise damaged(file, f"metadata unreadable: {exc}") from None
    if not isinstance(meta, dict):
        raise damaged(file, "metadata is not a mapping")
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
        raise damaged(file, "its arrays do not match the list in its metadata")
    for name, array in arrays.items():
        if array_checksum(array) != checksums[name]:
            raise damaged(file, f"array {name!r} does not match its checksum")
    return meta, arrays


def _looks_like_zip(file: Path) -> bool:
    """Whether the file starts like a zip archive (a truncated one has no directory)."""
    try:
        with open(file, "rb") as fh:
            return fh.read(4) == b"PK\x03\x04"
    except OSError:
        return False
