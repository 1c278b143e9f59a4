"""User populations of full ``p`` tensors on disk (an edge: no physics here)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rgflow.errors import InputError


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
