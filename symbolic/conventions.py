"""Exact (sympy) versions of the conventions shared with the numeric core ``rgflow``.

* ``d`` = 2 or 3, ``m = d(d+1)/2`` stress components, ``c = d(d-1)/2`` constraint rows.
* Mandel order: d = 2 ``(xx, yy, sqrt2 xy)``; d = 3 ``(xx, yy, zz, sqrt2 yz, sqrt2 xz, sqrt2 xy)``.
  The Frobenius product of two symmetric tensors is the dot product of their Mandel vectors.
* A constraint is a ``c x m`` matrix ``Q`` of Mandel rows with ``Q s = 0``; ``Q -> G Q`` is gauge.
* Reduced rows: d = 2 ``p_ijkl = e_ij q_kl``, ``e = [[0, 1], [-1, 0]]``; d = 3
  ``p_ijkl = eps_ija q_akl`` and ``q_a = 1/2 eps_ija p_ijkl``.
* The joining normal is an axis index ``a`` (0 = x, 1 = y, 2 = z).  The tangential ("in-plane")
  stress components for normal ``a`` are the ``s_ij`` with ``i, j != a``; there are exactly
  ``c`` of them, and ``Q_tt`` is the ``c x c`` block of *Mandel* coefficients of ``Q`` on them.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from typing import Final

import sympy as sp

AXIS_NAMES: Final = "xyz"

MANDEL_PAIRS: Final = {
    2: ((0, 0), (1, 1), (0, 1)),
    3: ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)),
}


def check_dim(dim: int) -> int:
    """Validate the spatial dimension.

    Parameters
    ----------
    dim : int
        Spatial dimension.

    Returns
    -------
    int
        ``dim`` unchanged.

    Raises
    ------
    ValueError
        If ``dim`` is not 2 or 3.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    return dim


def check_normal(dim: int, normal: int) -> int:
    """Validate a joining normal given as an axis index.

    Parameters
    ----------
    dim : int
        Spatial dimension.
    normal : int
        Axis index of the normal of the joining plane (0 = x, 1 = y, 2 = z).

    Returns
    -------
    int
        ``normal`` unchanged.
    """
    check_dim(dim)
    if not isinstance(normal, int) or not 0 <= normal < dim:
        raise ValueError(f"normal must be an axis index in [0, {dim}), got {normal!r}")
    return normal


def n_components(dim: int) -> int:
    """Number ``m = d(d+1)/2`` of independent stress components."""
    return check_dim(dim) * (dim + 1) // 2


def n_constraints(dim: int) -> int:
    """Number ``c = d(d-1)/2`` of constraint rows."""
    return check_dim(dim) * (dim - 1) // 2


def component_name(dim: int, index: int) -> str:
    """Name such as ``"xy"`` of Mandel component ``index``."""
    i, j = MANDEL_PAIRS[check_dim(dim)][index]
    return AXIS_NAMES[i] + AXIS_NAMES[j]


def component_names(dim: int) -> tuple[str, ...]:
    """Names of all Mandel components, in Mandel order."""
    return tuple(component_name(dim, k) for k in range(n_components(dim)))


def mandel_index(dim: int, i: int, j: int) -> int:
    """Mandel index of the tensor component ``(i, j)`` (either order)."""
    key = (min(i, j), max(i, j))
    return MANDEL_PAIRS[check_dim(dim)].index(key)


def mandel_weight(dim: int, index: int) -> sp.Expr:
    """Factor between a Mandel component and the tensor component: 1 or ``sqrt(2)``."""
    i, j = MANDEL_PAIRS[check_dim(dim)][index]
    return sp.Integer(1) if i == j else sp.sqrt(2)


@cache
def tangential_indices(dim: int, normal: int) -> tuple[int, ...]:
    """Mandel indices of the tangential (in-plane, allowed to jump) components for ``normal``.

    Parameters
    ----------
    dim : int
        Spatial dimension.
    normal : int
        Axis index of the joining normal.

    Returns
    -------
    tuple of int
        Indices, in Mandel order, of the components ``s_ij`` with ``i, j != normal``.
    """
    check_normal(dim, normal)
    return tuple(k for k, (i, j) in enumerate(MANDEL_PAIRS[dim]) if normal not in (i, j))


@cache
def normal_indices(dim: int, normal: int) -> tuple[int, ...]:
    """Mandel indices of the components that carry traction across the plane (complement)."""
    tang = tangential_indices(dim, normal)
    return tuple(k for k in range(n_components(dim)) if k not in tang)


def isotropic_mandel(dim: int) -> sp.Matrix:
    """Mandel vector (as a ``1 x m`` row) of the identity tensor."""
    return sp.Matrix([[1 if i == j else 0 for i, j in MANDEL_PAIRS[check_dim(dim)]]])


def levi_civita(dim: int) -> sp.Array:
    """The antisymmetric symbol: ``e_ij`` (d = 2) or ``eps_ijk`` (d = 3) as a sympy Array."""
    if check_dim(dim) == 2:
        return sp.Array([[0, 1], [-1, 0]])
    return sp.Array(
        [[[sp.LeviCivita(i, j, k) for k in range(3)] for j in range(3)] for i in range(3)]
    )


def mandel_to_tensor(row: Sequence[sp.Expr] | sp.Matrix, dim: int) -> sp.Matrix:
    """Symmetric ``d x d`` tensor of a Mandel vector (off-diagonals divided by ``sqrt 2``)."""
    row = list(row)
    t = sp.zeros(dim, dim)
    for k, (i, j) in enumerate(MANDEL_PAIRS[check_dim(dim)]):
        value = row[k] / mandel_weight(dim, k)
        t[i, j] = value
        t[j, i] = value
    return t


def tensor_to_mandel(t: sp.Matrix, dim: int) -> sp.Matrix:
    """Mandel ``1 x m`` row of a symmetric tensor (off-diagonals times ``sqrt 2``)."""
    return sp.Matrix(
        [[t[i, j] * mandel_weight(dim, k) for k, (i, j) in enumerate(MANDEL_PAIRS[dim])]]
    )


def rows_to_p(rows: sp.Matrix, dim: int) -> sp.Array:
    """Full constraint tensor ``p_ijkl`` from Mandel rows (reduced-row convention).

    Parameters
    ----------
    rows : sympy.Matrix
        ``c x m`` Mandel rows.
    dim : int
        Spatial dimension.

    Returns
    -------
    sympy.Array
        ``p`` of shape ``(d, d, d, d)``, antisymmetric in ``ij`` and symmetric in ``kl``.
    """
    eps = levi_civita(dim)
    qs = [mandel_to_tensor(rows.row(a), dim) for a in range(rows.rows)]
    if dim == 2:
        return sp.Array(
            [
                [[[eps[i, j] * qs[0][k, l] for l in range(2)] for k in range(2)] for j in range(2)]
                for i in range(2)
            ]
        )
    return sp.Array(
        [
            [
                [
                    [sum(eps[i, j, a] * qs[a][k, l] for a in range(3)) for l in range(3)]
                    for k in range(3)
                ]
                for j in range(3)
            ]
            for i in range(3)
        ]
    )


def reduced_equations(p: sp.Array, stress: sp.Matrix, dim: int) -> list[sp.Expr]:
    """The ``c`` independent equations of ``p_ijkl s_kl = 0`` in reduced form.

    d = 2: ``1/2 e_ij p_ijkl s_kl``; d = 3: ``1/2 eps_ija p_ijkl s_kl`` for ``a = 0, 1, 2``.
    """
    eps = levi_civita(dim)
    contracted = [
        [sum(p[i, j, k, l] * stress[k, l] for k in range(dim) for l in range(dim)) for j in
         range(dim)]
        for i in range(dim)
    ]
    if dim == 2:
        return [sp.expand(sp.Rational(1, 2) * sum(
            eps[i, j] * contracted[i][j] for i in range(2) for j in range(2)))]
    return [
        sp.expand(sp.Rational(1, 2) * sum(
            eps[i, j, a] * contracted[i][j] for i in range(3) for j in range(3)))
        for a in range(3)
    ]


def projector(rows: sp.Matrix) -> sp.Matrix:
    """Exact orthogonal projector ``Q^T (Q Q^T)^{-1} Q`` onto the row space of ``rows``."""
    gram = rows * rows.T
    out = rows.T * gram.inv() * rows
    return out.applyfunc(sp.cancel)


def isotropic_fraction(rows: sp.Matrix, dim: int) -> sp.Expr:
    """``chi = |P (I / sqrt d)|^2``: 0 on FPA (traceless rows), 1 on pressureless."""
    iso = isotropic_mandel(dim).T
    v = projector(rows) * iso
    return sp.cancel((v.T * v)[0, 0] / dim)
