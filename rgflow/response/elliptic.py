"""The d = 2 elliptic boundary-value problem of a slab under a point load (sparse direct solve).

An elliptic field cannot be marched in depth (its Cauchy problem is ill posed: Fourier modes
grow like ``exp(k b z)``); it takes one condition on each boundary.  A load ``(F_x, F_z)`` is
the sum of two problems (:data:`PROBLEMS`, :func:`solve_traction`):

* normal: on the surface (plane 0) ``s_zz = F_z delta(x - x0)``, the surface shear the
  reaction the solution needs (for a constant field on the half space it is the conjugate tail
  ``F_z b x / (pi |xi|^2)``, of principal-value sum ``a F_z``, ``a = -q_xz / q_xx``); below
  plane H a frictionless base, ``s_xz = 0``;
* tangential: on the surface ``s_xz = F_x delta(x - x0)``, the surface normal traction the
  reaction; below plane H a base without normal traction, ``s_zz = 0``.

The base's influence on the response at depth ``z`` decays like ``exp(-2 pi b (2H - z) / L)``.

Discretisation: the staggered stress grid of :mod:`rgflow.homogenize` on the slab: ``s_zz`` and
``s_xx`` at cell centres, ``s_xz`` at the cell corners on the horizontal planes (corner ``i``
of plane ``j`` between columns ``i`` and ``i + 1``).  Force balance is exact on every dual cell
(the z balance around each horizontal face, the x balance around each vertical face), so the
row sums of ``s_zz`` equal ``F_z`` to rounding; the constraint holds at each cell centre with
the shear averaged over the four corners, and eliminates ``s_xx`` (``q_xx != 0`` in an elliptic
cell).  Unknowns: ``L H`` normal stresses, ``L (H + 1)`` shears and the normal tractions
above plane 0 and below plane H; one sparse LU solve per problem.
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


#: The two boundary-value problems: which traction component each prescribes on the surface
#: (the other is the solution's reaction) and on the base below plane H.
PROBLEMS: Final = {
    "normal": {"surface": "s_zz given; s_xz free (the solution's reaction)",
               "bottom": "frictionless base below plane H (s_xz = 0)"},
    "tangential": {"surface": "s_xz given; s_zz free (the solution's reaction)",
                   "bottom": "a base without normal traction below plane H (s_zz = 0)"},
}  # fmt: skip


def _slab_matrix(field: Field2, problem: str) -> sp.csc_matrix:
    """The slab's equations for one problem (:data:`PROBLEMS`); unknowns, in this order:
    ``s_zz`` of the ``L H`` centres, the surface normal traction ``n_0`` (``L``), the corner
    shears of planes ``0..H`` (``L (H + 1)``) and the normal traction ``n_H`` below plane H
    (``L``).  Rows: the z balance around every face of planes ``0..H``, the x balance around
    every vertical face, then ``L`` surface and ``L`` base conditions (the value they fix is
    the right-hand side).  No explicit zeros are stored."""
    n_cols, n_rows = field.shape
    n_szz = n_cols * n_rows
    off_n0, off_c = n_szz, n_szz + n_cols
    off_nh = off_c + n_cols * (n_rows + 1)
    n_unknown = off_nh + n_cols
    col = np.arange(n_cols)
    jj, ii = np.meshgrid(np.arange(n_rows), col, indexing="ij")  # (H, L)

    def szz(i, j):
        return j * n_cols + (i % n_cols)

    def corner(i, j):  # corner right of column i on plane j
        return off_c + j * n_cols + (i % n_cols)

    rows_i: list[np.ndarray] = []
    cols_i: list[np.ndarray] = []
    vals: list[np.ndarray] = []

    def add(eq, unknown, value):
        eq, unknown, value = np.broadcast_arrays(eq, unknown, value)
        rows_i.append(eq.ravel())
        cols_i.append(unknown.ravel())
        vals.append(np.asarray(value, dtype=np.float64).ravel())

    # (1) z balance around face (i, plane j), j = 0..H:
    #     below(i, j) - above(i, j) + c(i, j) - c(i-1, j) = 0, with above(i, 0) = n_0(i) and
    #     below(i, H) = n_H(i)
    eq = jj * n_cols + ii
    add(eq, szz(ii, jj), 1.0)
    inner = jj > 0
    add(eq[inner], szz(ii[inner], jj[inner] - 1), -1.0)
    add(col, off_n0 + col, -1.0)
    add(eq, corner(ii, jj), 1.0)
    add(eq, corner(ii - 1, jj), -1.0)
    bottom = n_szz + col
    add(bottom, off_nh + col, 1.0)
    add(bottom, szz(col, n_rows - 1), -1.0)
    add(bottom, corner(col, n_rows), 1.0)
    add(bottom, corner(col - 1, n_rows), -1.0)
    # (2) x balance around the vertical face right of cell (i, j):
    #     sxx(i+1, j) - sxx(i, j) + c(i, j+1) - c(i, j) = 0, with
    #     sxx(i, j) = -(qzz szz(i, j) + 2 qxz avg4 c) / qxx
    eq = n_szz + n_cols + jj * n_cols + ii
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
    # (3) the surface and base conditions
    surface, base = 2 * n_szz + n_cols + col, 2 * n_szz + 2 * n_cols + col
    if problem == "normal":
        add(surface, off_n0 + col, 1.0)  # n_0 = the normal load
        add(base, corner(col, n_rows), 1.0)  # c(i, H) = 0
    else:
        add(surface, corner(col, 0), 1.0)  # c(i, 0) = the shear load on the corners
        add(base, off_nh + col, 1.0)  # n_H = 0
    matrix = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
        shape=(n_unknown, n_unknown),
    )
    # No stored zeros: a field with q_xz = 0 (q = I) adds zero shear coefficients (and a
    # narrow period can cancel duplicates).  SuperLU factorises the stored pattern while the
    # ordering graph drops them, which made a 512 x 512 q = I solve 20x slower.
    matrix.eliminate_zeros()
    return matrix


def _solve_problem(field: Field2, problem: str, load: np.ndarray) -> np.ndarray:
    """Traction ``(H + 1, L, 2)`` of one problem (see :func:`solve_traction` for the planes)."""
    n_cols, n_rows = field.shape
    n_szz = n_cols * n_rows
    rhs = np.zeros(2 * n_szz + 3 * n_cols)
    surface = 2 * n_szz + n_cols
    if problem == "normal":
        rhs[surface:surface + n_cols] = load
    else:  # column i's shear split over its two corners (i - 1, i): centred on the column
        rhs[surface:surface + n_cols] = 0.5 * (load + np.roll(load, -1))
    solution = _solve(_slab_matrix(field, problem), rhs)
    centre = solution[:n_szz].reshape(n_rows, n_cols)
    n0 = solution[n_szz:n_szz + n_cols]
    corners = solution[n_szz + n_cols:n_szz + n_cols + n_cols * (n_rows + 1)].reshape(
        n_rows + 1, n_cols)
    out = np.empty((n_rows + 1, n_cols, 2))
    pair = 0.5 * (corners + np.roll(corners, 1, axis=1))  # (H + 1, L): beside each column
    if problem == "normal":  # the load acts half a cell above the first centres
        out[0, :, 0] = pair[0]
        out[1:, :, 0] = 0.5 * (pair[:-1] + pair[1:])
        out[0, :, 1] = load
        out[1:, :, 1] = centre
    else:  # the load acts on plane 0: plane j is at depth j, between centre rows j - 1, j
        out[0, :, 0] = load
        out[1:, :, 0] = pair[1:]
        out[0, :, 1] = n0
        out[1:-1, :, 1] = 0.5 * (centre[:-1] + centre[1:])
        out[-1, :, 1] = solution[-n_cols:]  # n_H: the base's normal traction (0)
    return out


def solve_traction(field: Field2, load_z: np.ndarray, load_x: np.ndarray | None = None
                   ) -> np.ndarray:
    """Traction ``(s_xz, s_zz)`` ``(H + 1, L, 2)`` on every plane of an elliptic field.

    Well posedness: with the Airy function ``phi`` (``s_zz = phi_xx``, ``s_xz = -phi_xz``) the
    constraint is a second-order elliptic equation; both surface tractions are Cauchy data
    (``phi`` and ``phi_z``), which over-determine it.  One component is prescribed on each
    boundary, and the load ``(F_x, F_z)`` is the superposition of two problems
    (:data:`PROBLEMS`): the normal load (``s_zz`` given, the surface shear the reaction) and
    the tangential load (``s_xz`` given, the surface normal traction the reaction).  This is
    the half-space point force: with the complex slope ``lam = a + i b`` the decaying response
    is ``t = Re[(lam, 1) G(x - lam z)]``, ``G = -i (F_z + F_x / lam) / (pi xi)``; the point
    parts of both components are the load, the reactions are their conjugate ``1/x`` tails
    (zero net force here: the base conditions keep the row sums ``sum s_zz = F_z``,
    ``sum s_xz = F_x`` on every plane).

    Planes (plane ``j`` at distance ``j`` below both loads): the z balance of the surface
    faces spans the half cell above the first row of centres, so the normal load acts half a
    cell above them (checked against the half-space Lorentzian: the centres of row ``j - 1``
    match depth ``j``, not ``j - 1/2``, to second order).  Its plane ``j >= 1`` reports
    ``s_zz`` of the centres of row ``j - 1`` and ``s_xz`` as the mean of the four corners
    beside them (planes ``j - 1`` and ``j``).  The tangential load sits on the corners of plane
    0 (the column's shear split over its two corners), so its plane ``j`` reports the corners
    of plane ``j`` and the mean of the centre rows ``j - 1`` and ``j`` (plane H: the base's
    normal traction); against the half-space solution at depth ``j - 1/2`` instead the
    error is first order (6 % at z = 8), measured in the tests.  Plane 0 carries the loads
    and the reactions (the normal problem's mean of its two surface corners, the tangential
    problem's surface normal traction).
    """
    out = np.zeros((field.shape[1] + 1, field.shape[0], 2))
    load_z = np.asarray(load_z, dtype=np.float64)
    if load_x is None or np.any(load_z) or not np.any(load_x):
        out += _solve_problem(field, "normal", load_z)
    if load_x is not None and np.any(load_x):
        out += _solve_problem(field, "tangential", np.asarray(load_x, dtype=np.float64))
    return out
