"""Coarse-grained fields for the response comparison: each ``2^k x 2^k`` block of a d = 2
field replaced by one constraint, painted back on the block's cells.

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
    if arr.ndim != 6 or arr.shape[2:] != (2, 2, 2, 2):
        raise InputError(f"p_field: expected shape (L, H, 2, 2, 2, 2), got {arr.shape}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise InputError(f"k: the number of levels must be an integer >= 0, got {k!r}")
    b = 2 ** int(k)
    if arr.shape[0] % b or arr.shape[1] % b:
        raise InputError(f"p_field: both grid axes must be multiples of 2^k = {b}, got "
                         f"{arr.shape[:2]}")  # fmt: skip
    rows = rep.canonical_rows(rep.p_to_rows(rep.validate_p(arr, "p_field")), "p_field")
    return rows.reshape(arr.shape[:2] + rows.shape[-2:]), b


def _paint(coarse_rows: np.ndarray, b: int) -> np.ndarray:
    coarse = rep.rows_to_p(coarse_rows)
    return np.repeat(np.repeat(coarse, b, axis=0), b, axis=1)


def block_rule(p_field, k: int) -> np.ndarray:
    """Field ``(L, H, 2, 2, 2, 2)`` whose every ``2^k`` block carries the block's 2x1 rule.

    Raises
    ------
    rgflow.blockmap.DegenerateJoinError
        If a join of the rule has a composite of more than one constraint.
    """
    grid, b = _blocks(p_field, k)
    nx, nz = grid.shape[0] // b, grid.shape[1] // b
    c, m = grid.shape[-2:]
    blocks = grid.reshape(nx, b, nz, b, c, m).transpose(0, 2, 1, 3, 4, 5).reshape(-1, b, b, c, m)
    for g in range(2 * int(k)):
        axis = g % 2  # the order of hierarchical_rule: x, then z
        moved = np.moveaxis(blocks, 1 + axis, 1)
        first = np.ascontiguousarray(moved[:, 0::2]).reshape(-1, c, m)
        second = np.ascontiguousarray(moved[:, 1::2]).reshape(-1, c, m)
        joined, report = bm.combine_rows(first, second, axis, 2)
        if report.rank_changed.size:
            raise bm.DegenerateJoinError(
                f"block rule, generation {g + 1}: {report.rank_changed.size} join(s) have "
                "composites of more than one constraint"
            )
        shape = (moved.shape[0], moved.shape[1] // 2) + moved.shape[2:]
        blocks = np.ascontiguousarray(np.moveaxis(joined.reshape(shape), 1, 1 + axis))
    return _paint(blocks.reshape(nx, nz, c, m), b)


def block_naive(p_field, k: int) -> np.ndarray:
    """Field ``(L, H, 2, 2, 2, 2)`` whose every ``2^k`` block carries the block mean of the
    sign-aligned unit ``q`` (the naive control)."""
    grid, b = _blocks(p_field, k)
    rows = grid[..., 0, :]  # (L, H, 3) unit Mandel rows
    ref = rows.reshape(-1, 3)[0]
    for _ in range(2):  # align to the first cell, then to the aligned mean
        ref = (rows * np.sign(rows @ ref)[..., None]).reshape(-1, 3).mean(0)
    aligned = rows * np.sign(rows @ ref)[..., None]
    nx, nz = rows.shape[0] // b, rows.shape[1] // b
    mean = aligned.reshape(nx, b, nz, b, 3).mean(axis=(1, 3))
    return _paint(mean[:, :, None, :], b)
