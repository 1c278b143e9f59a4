"""Checkpoints of a pool run: the state after every generation, checked before a resume
(an edge between the run and :mod:`rgflow.files.checkpoints`)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from rgflow import representation as rep
from rgflow.errors import CheckpointDamagedError, CheckpointMismatchError
from rgflow.files import atomic, checkpoints


def save_state(checkpoint, provenance, generation, rows, records) -> None:
    """Write the run's state after ``generation`` (no-op without a checkpoint path)."""
    if checkpoint is None:
        return
    arrays = {"rows": rows}
    arrays.update({f"stat_{k}": np.asarray(v) for k, v in records.items()})
    checkpoints.save_checkpoint(
        checkpoint, {"provenance": provenance, "generation": generation}, arrays
    )


def resume_state(
    checkpoint: str | os.PathLike | None,
    restart: bool,
    provenance: dict[str, Any],
    dim: int,
    n: int,
    generations: int,
    mode: str,
) -> tuple[int, np.ndarray | None, dict[str, list]]:
    """``(start generation, rows, records)`` of a run with these parameters: from its
    checkpoint if one exists (and ``restart`` is false), else ``(0, None, {})``.

    Temporaries of interrupted writes of the checkpoint are removed first.  A checkpoint of
    other parameters raises :class:`~rgflow.errors.CheckpointMismatchError`; a damaged one
    :class:`~rgflow.errors.CheckpointDamagedError`, naming the file.
    """
    if checkpoint is None:
        return 0, None, {}
    atomic.clean_stale_temporaries(Path(checkpoint).parent, Path(checkpoint).name)
    if not Path(checkpoint).exists() or restart:
        return 0, None, {}
    meta, arrays = checkpoints.load_checkpoint(checkpoint)
    if meta.get("provenance") != json.loads(json.dumps(provenance)):
        raise CheckpointMismatchError(
            f"checkpoint: {checkpoint} belongs to other parameters or another rgflow version "
            f"({_first_difference(meta.get('provenance', {}), provenance)}); "
            "delete it, choose another path, or pass restart=True"
        )
    start = _check_checkpoint(checkpoint, meta, arrays, dim, n, generations, mode)
    records = {k[len("stat_") :]: list(v) for k, v in arrays.items() if k.startswith("stat_")}
    return start, arrays["rows"], records


def _check_checkpoint(
    path: str | os.PathLike,
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
    dim: int,
    n: int,
    generations: int,
    mode: str,
) -> int:
    """The generation a checkpoint of these parameters resumes from, after checking that its
    arrays are what such a run writes (``CheckpointDamagedError`` naming the file if not)."""

    def damaged(what: str) -> CheckpointDamagedError:
        return checkpoints.damaged(path, what)

    generation = meta.get("generation")
    if isinstance(generation, bool) or not isinstance(generation, int):
        raise damaged(f"generation {generation!r} is not an integer")
    if not 0 <= generation <= generations:
        raise damaged(f"generation {generation} outside 0..{generations}")
    rows = arrays.get("rows")
    if rows is None:
        raise damaged("no 'rows' array")
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    members = n // 2**generation if mode == "lattice" else n
    if rows.dtype != np.float64 or rows.shape[-2:] != (c, m):
        raise damaged(f"rows of dtype {rows.dtype} and shape {rows.shape}, expected float64 "
                      f"(..., {c}, {m})")  # fmt: skip
    if mode == "pool" and rows.shape != (n, c, m):
        raise damaged(f"{rows.shape[0] if rows.ndim else 0} members, expected n = {n}")
    if mode == "lattice" and (rows.ndim != dim + 2 or math.prod(rows.shape[:-2]) != members):
        raise damaged(f"rows of shape {rows.shape}, expected a {dim}-d grid of {members} cells")
    if not np.all(np.isfinite(rows)):
        raise damaged("rows contain NaN or inf")
    if "stat_chi" not in arrays:
        raise damaged("no statistics")
    for name, values in arrays.items():
        if name.startswith("stat_") and (values.ndim == 0 or values.shape[0] != generation + 1):
            raise damaged(f"{name} has {values.shape[:1]} entries, expected {generation + 1}")
    return generation


def _first_difference(old: dict, new: dict) -> str:
    new = json.loads(json.dumps(new))
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f"{key}: {old.get(key)!r} in the file, {new.get(key)!r} now"
    return "no difference found"
