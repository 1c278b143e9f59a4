"""Coarse-grained fields for the response comparison: each ``2^k``-cell block of a field
replaced by one constraint, painted back on the block's cells.

* :func:`block_rule`: the 2x1 rule of the block (``rgflow.homogenize.hierarchical_rule``: joins
  along x, then z, ...), batched over all blocks with the same join primitive
  (``rgflow.blockmap.combine_rows``).
* :func:`block_naive`: the control, the block mean of the unit ``q`` rows, each sign-aligned to
  the field's mean (the gauge ``q -> -q`` is free, and canonical signs can flip between
  neighbouring near-FPA cells).
"""

from __future__ import annotations

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.errors import InputError


def _blocks(p_field, k: int) -> tuple[np.ndarray, int]:
    arr = np.asarray(p_field, dtype=np.float64)
    dim = arr.shape[-1] if arr.ndim in (6, 7) else 0
    if dim not in (2, 3) or arr.ndim != dim + 4 or arr.shape[dim:] != (dim,) * 4:
        raise InputError(
            f"p_field: expected shape (L, H, 2, 2, 2, 2) or (L_x, L_y, H, 3, 3, 3, 3), "
            f"got {arr.shape}"
        )
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise InputError(f"k: the number of levels must be an integer >= 0, got {k!r}")
    b = 2 ** int(k)
    if any(n % b for n in arr.shape[:dim]):
        raise InputError(f"p_field: every grid axis must be a multiple of 2^k = {b}, got "
                         f"{arr.shape[:dim]}")  # fmt: skip
    rows = rep.canonical_rows(rep.p_to_rows(rep.validate_p(arr, "p_field")), "p_field")
    return rows.reshape(arr.shape[:dim] + rows.shape[-2:]), b


def _paint(coarse_rows: np.ndarray, b: int) -> np.ndarray:
    coarse = rep.rows_to_p(coarse_rows)
    for axis in range(coarse.ndim - 4):
        coarse = np.repeat(coarse, b, axis=axis)
    return coarse


def block_rule(p_field, k: int, normals=None) -> np.ndarray:
    """Field (the input's shape) whose every ``2^k`` block carries the block's 2x1 rule.

    Parameters
    ----------
    p_field : array_like, shape (L, H, 2, 2, 2, 2) or (L_x, L_y, H, 3, 3, 3, 3)
    k : int
        Levels: blocks of ``2^k`` cells per axis.
    normals : sequence of ``d k`` unit vectors, optional
        The joining normal of each generation, as in ``hierarchical_rule`` (default: the
        grid axis being joined).

    Raises
    ------
    rgflow.blockmap.DegenerateJoinError
        If a join of the rule has a composite of more than ``c`` constraints.
    """
    grid, b = _blocks(p_field, k)
    dim = grid.ndim - 2
    generations = dim * int(k)
    if normals is not None and len(normals) != generations:
        raise InputError(f"normals: need one per generation ({generations}), got {len(normals)}")
    counts = [n // b for n in grid.shape[:dim]]
    c, m = grid.shape[-2:]
    split = []
    for n in counts:
        split += [n, b]
    blocks = grid.reshape(split + [c, m])
    order = [2 * a for a in range(dim)] + [2 * a + 1 for a in range(dim)] + [2 * dim, 2 * dim + 1]
    blocks = blocks.transpose(order).reshape((-1,) + (b,) * dim + (c, m))
    for g in range(generations):
        axis = g % dim  # the order of hierarchical_rule: x, then the next axis, ...
        normal = axis if normals is None else normals[g]
        moved = np.moveaxis(blocks, 1 + axis, 1)
        first = np.ascontiguousarray(moved[:, 0::2]).reshape(-1, c, m)
        second = np.ascontiguousarray(moved[:, 1::2]).reshape(-1, c, m)
        joined, report = bm.combine_rows(first, second, normal, dim)
        if report.rank_changed.size:
            raise bm.DegenerateJoinError(
                f"block rule, generation {g + 1}: {report.rank_changed.size} join(s) have "
                f"composites of more than {c} constraint(s)"
            )
        shape = (moved.shape[0], moved.shape[1] // 2) + moved.shape[2:]
        blocks = np.ascontiguousarray(np.moveaxis(joined.reshape(shape), 1, 1 + axis))
    return _paint(blocks.reshape(tuple(counts) + (c, m)), b)


def block_naive(p_field, k: int) -> np.ndarray:
    """Field ``(L, H, 2, 2, 2, 2)`` whose every ``2^k`` block carries the block mean of the
    sign-aligned unit ``q`` (the naive control; d = 2 only: in d = 3 the mean of three-row
    constraints depends on the rows' gauge)."""
    grid, b = _blocks(p_field, k)
    if grid.ndim != 4:
        raise InputError("p_field: block_naive is defined for d = 2 fields only")
    rows = grid[..., 0, :]  # (L, H, 3) unit Mandel rows
    ref = rows.reshape(-1, 3)[0]
    for _ in range(2):  # align to the first cell, then to the aligned mean
        ref = (rows * np.sign(rows @ ref)[..., None]).reshape(-1, 3).mean(0)
    aligned = rows * np.sign(rows @ ref)[..., None]
    nx, nz = rows.shape[0] // b, rows.shape[1] // b
    mean = aligned.reshape(nx, b, nz, b, 3).mean(axis=(1, 3))
    return _paint(mean[:, :, None, :], b)
