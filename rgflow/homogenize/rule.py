"""The hierarchical 2x1 rule on the direct solve's grid (:func:`hierarchical_rule`).
"""

from __future__ import annotations

import math

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize.fields import field_rows


def hierarchical_rule(p_field, normals=None) -> np.ndarray:
    """The 2x1 rule on the same grid: cells ``2i, 2i+1`` joined along x, then y (then z), ...

    Parameters
    ----------
    p_field : array_like, shape (L, ..., L, d, d, d, d)
        ``L`` a power of 2 (the lattice mode's field).
    normals : sequence of unit vectors, optional
        The joining normal of each generation (``d log2 L`` of them).  Default: the grid axis
        being joined (the lattice mode).  Other normals keep the pairing of the grid but join
        across oblique planes, which separates artefacts of axis-aligned joining.

    Returns
    -------
    numpy.ndarray, shape (d, d, d, d)
        The rule's constraint for the whole period (canonical gauge).
    """
    dim, shape, rows = field_rows(p_field)
    side = shape[0]
    if len(set(shape)) != 1 or side & (side - 1):
        raise InputError(
            f"p_field: the rule needs an L x ... x L grid, L a power of 2; got {shape}"
        )
    generations = dim * int(round(math.log2(side)))
    if normals is not None and len(normals) != generations:
        raise InputError(
            f"normals: need one per generation ({generations} for L = {side}), got {len(normals)}"
        )
    c, m = rows.shape[-2:]
    grid = rows.reshape(shape + (c, m))
    for g in range(generations):
        axis = g % dim
        normal = axis if normals is None else normals[g]
        moved = np.moveaxis(grid, axis, 0)
        first = np.ascontiguousarray(moved[0::2]).reshape(-1, c, m)
        second = np.ascontiguousarray(moved[1::2]).reshape(-1, c, m)
        joined, report = bm.combine_rows(first, second, normal, dim)
        if report.rank_changed.size:
            raise bm.DegenerateJoinError(
                f"generation {g + 1}: {report.rank_changed.size} join(s) of the rule have "
                "composites of more than c constraints"
            )
        new_shape = (moved.shape[0] // 2,) + moved.shape[1:]
        grid = np.ascontiguousarray(np.moveaxis(joined.reshape(new_shape), 0, axis))
    return rep.rows_to_p(grid.reshape(c, m)[None])[0]
