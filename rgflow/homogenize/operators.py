"""The discrete operators of the direct solve: the Airy stress function's (d = 2) and the
staggered grid's (any d), with the stencils of the shear stresses.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import scipy.sparse as sp

from rgflow import representation as rep


def _cell_index(shape: tuple[int, ...]) -> np.ndarray:
    return np.arange(math.prod(shape)).reshape(shape)


def _shifted(index: np.ndarray, offsets: dict[int, int]) -> np.ndarray:
    """Flat index of cell ``x + offset`` for every cell ``x`` (periodic)."""
    out = index
    for axis, k in offsets.items():
        out = np.roll(out, -k, axis=axis)
    return out.ravel()


#: Where a shear stress enters the constraint of a cell (both methods, every d).
#: ``"owned"``: the shear on the edge ``x + (e_a + e_b)/2`` that the cell owns.  ``"centred"``:
#: the mean of the four edges around the centre (the Airy nine-point stencil in d = 2).  The
#: centred stencil leaves div-free stress modes that no constraint sees: in d = 2 the
#: checkerboard ``psi = (-1)^(i+j)`` (zero shear at the centres, equal normal stresses) for
#: every traceless (FPA) field, in d = 3 three shear modes at wavevectors ``(0, pi, pi)`` and
#: permutations for every field.  Such a mode takes the place of an admissible macroscopic
#: stress, which adds a spurious effective constraint (measured: every d = 2 FPA field with
#: random axes got two, every generic d = 3 field six).  The owned stencil has no such mode;
#: its price is first order in the cell size (the shear sits half a cell off the centre).
STENCILS: Final = {"owned": ({},), "centred": ({}, "a", "b", "ab")}
DEFAULT_STENCIL: Final = "owned"


def _average_offsets(stencil: str, a: int, b: int) -> list[dict[int, int]]:
    table = {"a": {a: -1}, "b": {b: -1}, "ab": {a: -1, b: -1}}
    return [off if isinstance(off, dict) else table[off] for off in STENCILS[stencil]]


def airy_operator(
    rows: np.ndarray, shape: tuple[int, int], stencil: str = DEFAULT_STENCIL
) -> sp.csr_matrix:
    """Operator of ``q : s(psi)`` at every cell, d = 2 (rows ``(cells, 1, 3)``).

    ``s_xx = D_yy psi``, ``s_yy = D_xx psi``; ``s_xy = -delta_x delta_y psi`` on the owned edge
    (``stencil="owned"``) or its four-edge mean, the centred cross difference (``"centred"``).
    """
    idx = _cell_index(shape)
    here = idx.ravel()
    q_xx = rows[:, 0, 0]
    q_yy = rows[:, 0, 1]
    q_xy = rows[:, 0, 2] / rep.SQRT2
    entries = [
        # q_xx D_yy psi
        (q_xx, {1: 1}),
        (q_xx, {1: -1}),
        (-2.0 * q_xx, {}),
        # q_yy D_xx psi
        (q_yy, {0: 1}),
        (q_yy, {0: -1}),
        (-2.0 * q_yy, {}),
    ]
    if stencil == "centred":  # -2 q_xy D_xy psi, D_xy the centred cross difference
        entries += [
            (-0.5 * q_xy, {0: 1, 1: 1}), (0.5 * q_xy, {0: 1, 1: -1}),
            (0.5 * q_xy, {0: -1, 1: 1}), (-0.5 * q_xy, {0: -1, 1: -1}),
        ]  # fmt: skip
    else:  # -2 q_xy (delta+_x delta+_y psi): the shear on the owned edge
        entries += [
            (-2.0 * q_xy, {0: 1, 1: 1}), (2.0 * q_xy, {0: 1}),
            (2.0 * q_xy, {1: 1}), (-2.0 * q_xy, {}),
        ]  # fmt: skip
    values = np.concatenate([v for v, _ in entries])
    cols = np.concatenate([_shifted(idx, off) for _, off in entries])
    rowsi = np.tile(here, len(entries))
    n = here.size
    return sp.csr_matrix((values, (rowsi, cols)), shape=(n, n))


def _components(dim: int) -> list[tuple[int, int]]:
    return list(rep.MANDEL_PAIRS[dim])


def staggered_operator(
    rows: np.ndarray, shape: tuple[int, ...], stencil: str = DEFAULT_STENCIL
) -> sp.csr_matrix:
    """Square operator ``[force balance; constraints]`` on the staggered stress grid.

    Unknowns: component ``k`` (Mandel order) of cell ``x`` at ``k * cells + x`` (plain tensor
    components; shear ``s_ab`` on the edge at ``x + (e_a + e_b)/2``).  Rows: force balance
    ``a`` on the face ``x + e_a / 2`` at ``a * cells + x``, then constraint ``r`` at the
    centre of ``x`` at ``(d + r) * cells + x``.  ``stencil``: see :data:`STENCILS`.
    """
    dim = len(shape)
    comps = _components(dim)
    idx = _cell_index(shape)
    here = idx.ravel()
    ncell = here.size
    comp_of = {pair: k for k, pair in enumerate(comps)}
    r_i, c_i, v_i = [], [], []

    def add(row_block: int, comp: int, offsets: dict[int, int], values) -> None:
        r_i.append(row_block * ncell + here)
        c_i.append(comp * ncell + _shifted(idx, offsets))
        v_i.append(np.broadcast_to(np.asarray(values, dtype=float), (ncell,)))

    for a in range(dim):
        add(a, comp_of[(a, a)], {a: 1}, 1.0)
        add(a, comp_of[(a, a)], {}, -1.0)
        for b in range(dim):
            if b == a:
                continue
            k = comp_of[(min(a, b), max(a, b))]
            add(a, k, {}, 1.0)
            add(a, k, {b: -1}, -1.0)
    c = rep.n_constraints(dim)
    for r in range(c):
        for k, (a, b) in enumerate(comps):
            coef = rows[:, r, k]
            if a == b:
                add(dim + r, k, {}, coef)
            else:
                # Mandel row component sqrt2 q_ab times the plain shear 2 q_ab s_ab; s_ab at
                # the centre is the mean of edges around it
                offsets = _average_offsets(stencil, a, b)
                share = rep.SQRT2 * coef / len(offsets)
                for off in offsets:
                    add(dim + r, k, off, share)
    size = len(comps) * ncell
    return sp.csr_matrix(
        (np.concatenate(v_i), (np.concatenate(r_i), np.concatenate(c_i))), shape=(size, size)
    )


def _mean_map(dim: int, ncell: int) -> np.ndarray:
    """Dense ``(m, m cells)`` map from the staggered unknowns to the Mandel mean stress."""
    comps = _components(dim)
    out = np.zeros((len(comps), len(comps) * ncell))
    for k, (a, b) in enumerate(comps):
        out[k, k * ncell : (k + 1) * ncell] = (1.0 if a == b else rep.SQRT2) / ncell
    return out


def _constraint_rhs(rows: np.ndarray, dim: int, ncell: int) -> np.ndarray:
    """``(c cells, m)``: the constraint equations' dependence on the Mandel mean stress."""
    c, m = rows.shape[-2:]
    return np.concatenate([rows[:, r, :] for r in range(c)], axis=0).reshape(c * ncell, m)


def admissible_bases(rows: np.ndarray) -> np.ndarray:
    """Orthonormal bases ``(cells, m, m - c)`` of the stresses each cell's constraint admits.

    In plain tensor components (shear ``s_ab`` once), the unknowns of the staggered grid.
    """
    c, m = rows.shape[-2:]
    dim = {3: 2, 6: 3}[m]
    plain = rows * np.where([a == b for a, b in _components(dim)], 1.0, rep.SQRT2)
    _, _, vt = np.linalg.svd(plain)  # (cells, m, m): the last m - c rows span the kernel
    return np.swapaxes(vt[:, c:, :], 1, 2)


def reduced_operator(
    rows: np.ndarray, shape: tuple[int, ...]
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Force balance on the admissible stresses of every cell (the owned stencil only).

    With the owned stencil a cell's constraints involve its own unknowns only, so the
    stresses are ``s(x) = K(x) t(x)`` with ``K(x)`` a basis of what the cell admits
    (:func:`admissible_bases`), and the problem is force balance on ``t``: ``(m - c)`` unknowns
    per cell instead of ``m`` (d = 3: a square operator of 3 cells instead of 6 cells).
    Returns the operator ``D`` (``d cells x (m - c) cells``) and ``K`` (``m cells x (m - c)
    cells``, unknowns of :func:`staggered_operator` from ``t``).
    """
    dim = len(shape)
    ncell = math.prod(shape)
    m = rep.n_components(dim)
    bases = admissible_bases(rows)  # (cells, m, f)
    free = bases.shape[2]
    cell = np.arange(ncell)
    r_i = (np.arange(m)[:, None, None] * ncell + cell[None, None, :]).repeat(free, axis=1)
    c_i = (np.arange(free)[None, :, None] * ncell + cell[None, None, :]).repeat(m, axis=0)
    values = np.transpose(bases, (1, 2, 0))
    basis = sp.csr_matrix(
        (values.ravel(), (r_i.ravel(), c_i.ravel())), shape=(m * ncell, free * ncell)
    )
    balance = staggered_operator(rows, shape, "owned")[: dim * ncell]
    return (balance @ basis).tocsr(), basis
