"""Files: atomic writes, checkpoints and user populations (an edge: no physics here)."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from rgflow.errors import InputError

CHECKPOINT_FORMAT = "rgflow-pool-checkpoint-1"


class CheckpointMismatchError(InputError):
    """A checkpoint that belongs to other parameters or another version."""


def atomic_write(path: str | os.PathLike, write) -> None:
    """Write a file atomically: ``write(fileobj)`` into a temporary file, fsync, rename.

    A reader (or a resumed run) sees either the old file or the complete new one, never a
    partial file, even if the process is killed at any point.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def save_checkpoint(
    path: str | os.PathLike, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> None:
    """Atomically save a checkpoint: JSON metadata plus named arrays (``.npz``)."""
    payload = {
        "__meta__": np.frombuffer(
            json.dumps({**meta, "format": CHECKPOINT_FORMAT}, sort_keys=True).encode(),
            dtype=np.uint8,
        )
    }
    payload.update(arrays)
    atomic_write(path, lambda fh: np.savez(fh, **payload))


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load a checkpoint written by :func:`save_checkpoint` (ValueError if it is not one)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(bytes(data["__meta__"]).decode())
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise CheckpointMismatchError(
            f"checkpoint: {path} is not an rgflow checkpoint ({exc})"
        ) from None
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointMismatchError(
            f"checkpoint: {path} has format {meta.get('format')!r}, expected {CHECKPOINT_FORMAT!r}"
        )
    return meta, arrays


def load_population(path: str | os.PathLike) -> np.ndarray:
    """Load a user population of full ``p`` tensors from ``.npy`` or ``.npz`` (key ``p``)."""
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
    except (OSError, EOFError) as exc:
        raise InputError(f"population: cannot read {file} as .npy/.npz ({exc})") from None
