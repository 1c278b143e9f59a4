"""The input of the direct solve: a field of full constraints validated into canonical rows,
and its refinement (every cell split into sub-cells).
"""

from __future__ import annotations

import numpy as np

from rgflow import representation as rep
from rgflow.errors import InputError


def field_rows(p_field, name: str = "p_field") -> tuple[int, tuple[int, ...], np.ndarray]:
    """Validate a field of full constraints ``shape + (d, d, d, d)``; return canonical rows.

    The leading ``d`` axes are the cells of one period (axis k along direction k).
    """
    arr = rep.validate_p(p_field, name)
    dim = rep.dimension_of_p(arr, name)
    shape = tuple(int(s) for s in arr.shape[:-4])
    if len(shape) != dim:
        raise InputError(
            f"{name}: a d = {dim} field needs {dim} grid axes before the (d, d, d, d) axes "
            f"(shape (n_1, ..., n_d, d, d, d, d)), got shape {arr.shape}"
        )
    if min(shape) < 1:
        raise InputError(f"{name}: every grid axis needs at least one cell, got {shape}")
    rows = rep.canonical_rows(rep.p_to_rows(arr), name)
    return dim, shape, rows.reshape((-1,) + rows.shape[-2:])


def refine_field(p_field, factor: int) -> np.ndarray:
    """Each cell split into ``factor^d`` sub-cells carrying the same constraint."""
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise InputError(f"factor: must be an integer >= 1, got {factor!r}")
    arr = np.asarray(p_field, dtype=np.float64)
    dim = rep.dimension_of_p(arr, "p_field")
    for axis in range(dim):
        arr = np.repeat(arr, int(factor), axis=axis)
    return arr
