"""The d = 2 elliptic boundary-value problem of a slab under a point load (sparse direct solve).

An elliptic field cannot be marched in depth (its Cauchy problem is ill posed: Fourier modes
grow like ``exp(k b z)``); it takes one condition on each boundary.  Stated here:

* surface (plane 0): the normal traction (``s_zz = F_z delta(x - x0)`` for a point load);
  the surface shear is the reaction the solution needs (for a constant field its sum is ``a F_z``,
  ``a = -q_xz / q_xx``, the drift of the half-space Lorentzian);
* bottom (below plane H): a frictionless rigid base, ``s_xz = 0``.  The bottom's influence on the
  response at depth ``z`` decays like ``exp(-2 pi b (2H - z) / L)``.

Discretisation: the staggered stress grid of :mod:`rgflow.homogenize` on the slab: ``s_zz`` and
``s_xx`` at cell centres, ``s_xz`` at the cell corners on the horizontal planes (corner ``i``
of plane ``j`` between columns ``i`` and ``i + 1``).  Force balance is exact on every dual cell
(the z balance around each horizontal face, the x balance around each vertical face), so the
row sums of ``s_zz`` equal ``F_z`` to rounding; the constraint holds at each cell centre with
the shear averaged over the four corners, and eliminates ``s_xx`` (``q_xx != 0`` in an elliptic
cell).  Unknowns: ``L H`` normal stresses and ``L (H + 1)`` shears; one sparse LU solve.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from rgflow.response.fields import Field2

#: SuperLU's diagonal pivot threshold under the nested-dissection ordering (a small value keeps
#: the fill-reducing order; the residual is checked and COLAMD with partial pivoting is the
#: fallback).
ND_PIVOT_THRESHOLD: Final = 0.01
#: Relative residual accepted from the nested-dissection factorisation.
RESIDUAL_TOL: Final = 1e-10


def _nested_dissection(matrix: sp.csc_matrix) -> np.ndarray | None:
    """METIS nested-dissection ordering of the matrix graph, or None without pymetis."""
    try:
        import pymetis
    except ImportError:  # pragma: no cover - pymetis is a dependency of the package
        return None
    graph = (abs(matrix) + abs(matrix).T).tocsr()
    graph.setdiag(0)
    graph.eliminate_zeros()
    perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(graph.indptr, graph.indices))
    return np.asarray(perm, dtype=np.int64)


def _solve(matrix: sp.csc_matrix, rhs: np.ndarray) -> np.ndarray:
    """Sparse LU: nested dissection (measured 5x faster than COLAMD on a 256 x 256 slab)."""
    perm = _nested_dissection(matrix)
    if perm is not None:
        try:
            lu = spla.splu(matrix[perm][:, perm].tocsc(), permc_spec="NATURAL",
                           diag_pivot_thresh=ND_PIVOT_THRESHOLD)  # fmt: skip
            solution = np.empty_like(rhs)
            solution[perm] = lu.solve(rhs[perm])
            defect = float(np.linalg.norm(matrix @ solution - rhs))
            if np.all(np.isfinite(solution)) and defect <= RESIDUAL_TOL * max(
                1.0, float(np.linalg.norm(rhs))
            ):
                return solution
        except RuntimeError:  # singular under this pivoting: fall back
            pass
    return spla.spsolve(matrix, rhs, permc_spec="COLAMD")


def solve_traction(field: Field2, load_z: np.ndarray) -> np.ndarray:
    """Traction ``(s_xz, s_zz)`` ``(H + 1, L, 2)`` on every plane of an elliptic field.

    The z balance of the surface faces spans the half cell above the first row of centres, so
    the load acts half a cell above them (checked against the half-space Lorentzian: the
    centres of row ``j - 1`` match depth ``j``, not ``j - 1/2``, to second order).  Plane
    ``j >= 1`` therefore reports ``s_zz`` of the centres of row ``j - 1`` and ``s_xz`` as the
    mean of the four corners beside them (planes ``j - 1`` and ``j``); plane 0 the load and the
    mean of its two surface corners.
    """
    n_cols, n_rows = field.shape
    n_szz = n_cols * n_rows
    n_unknown = n_szz + n_cols * (n_rows + 1)
    col = np.arange(n_cols)
    row = np.arange(n_rows)
    jj, ii = np.meshgrid(row, col, indexing="ij")  # (H, L)

    def szz(i, j):
        return j * n_cols + (i % n_cols)

    def corner(i, j):  # corner right of column i on plane j
        return n_szz + j * n_cols + (i % n_cols)

    rows_i: list[np.ndarray] = []
    cols_i: list[np.ndarray] = []
    vals: list[np.ndarray] = []

    def add(eq, unknown, value):
        eq, unknown, value = np.broadcast_arrays(eq, unknown, value)
        rows_i.append(eq.ravel())
        cols_i.append(unknown.ravel())
        vals.append(np.asarray(value, dtype=np.float64).ravel())

    # (1) z balance around face (i, plane j): szz(i, j) - szz(i, j-1) + c(i, j) - c(i-1, j) = 0
    eq = jj * n_cols + ii
    add(eq, szz(ii, jj), 1.0)
    inner = jj > 0
    add(eq[inner], szz(ii[inner], jj[inner] - 1), -1.0)
    add(eq, corner(ii, jj), 1.0)
    add(eq, corner(ii - 1, jj), -1.0)
    # (2) x balance around the vertical face right of cell (i, j):
    #     sxx(i+1, j) - sxx(i, j) + c(i, j+1) - c(i, j) = 0, with
    #     sxx(i, j) = -(qzz szz(i, j) + 2 qxz avg4 c) / qxx
    eq = n_szz + jj * n_cols + ii
    for sign, di in ((1.0, 1), (-1.0, 0)):
        ci = (ii + di) % n_cols
        qxx = field.qxx[jj, ci]
        add(eq, szz(ci, jj), -sign * field.qzz[jj, ci] / qxx)
        shear = -sign * 2.0 * field.qxz[jj, ci] / qxx * 0.25
        for dc in (-1, 0):
            for dj in (0, 1):
                add(eq, corner(ci + dc, jj + dj), shear)
    add(eq, corner(ii, jj + 1), 1.0)
    add(eq, corner(ii, jj), -1.0)
    # (3) frictionless base: c(i, H) = 0
    add(2 * n_szz + col, corner(col, n_rows), 1.0)

    matrix = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
        shape=(n_unknown, n_unknown),
    )
    rhs = np.zeros(n_unknown)
    rhs[:n_cols] = load_z  # the load enters the z balance of the surface faces
    solution = _solve(matrix, rhs)
    centre = solution[:n_szz].reshape(n_rows, n_cols)
    corners = solution[n_szz:].reshape(n_rows + 1, n_cols)
    out = np.empty((n_rows + 1, n_cols, 2))
    pair = 0.5 * (corners + np.roll(corners, 1, axis=1))  # (H + 1, L): beside each column
    out[0, :, 0] = pair[0]
    out[1:, :, 0] = 0.5 * (pair[:-1] + pair[1:])
    out[0, :, 1] = load_z
    out[1:, :, 1] = centre
    return out
