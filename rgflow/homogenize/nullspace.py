"""Null spaces of the sparse operators by a bordered sparse LU (SuperLU; nested dissection
for the d = 3 grids).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from rgflow.errors import InputError

#: Border columns beyond the known gauge directions (doubled when the nullity needs more).
EXTRA_BORDERS: Final = 3
MAX_BORDERS: Final = 256
#: Relative residual accepted from the nested-dissection factorisation of a bordered matrix
#: (else SuperLU's COLAMD with partial pivoting).
ND_RESIDUAL_TOL: Final = 1e-10
#: Relative residual of a bordered solve above which the bordered matrix counts as singular
#: (more null directions than borders: the borders are doubled).
BORDERED_RESIDUAL_TOL: Final = 1e-8
#: Seed of the random borders (the result does not depend on them beyond rounding).
BORDER_SEED: Final = 20021


@dataclass
class _Null:
    vectors: np.ndarray  # (size, k) orthonormal
    singular_values: np.ndarray
    residual: float
    borders: int


#: Pivot threshold of the factorisation under a nested-dissection ordering: small, so that the
#: pivots stay on the diagonal and the ordering keeps its fill (the solve is checked by its
#: residual, and repeated with the default ordering and threshold if that check fails).
ND_PIVOT_THRESHOLD: Final = 0.01


def _nested_dissection(matrix: sp.csc_matrix) -> np.ndarray:
    """A fill-reducing symmetric ordering of the matrix graph (METIS nested dissection)."""
    import pymetis  # only the d = 3 solves need it

    graph = (abs(matrix) + abs(matrix).T).tocsr()
    graph.setdiag(0)
    graph.eliminate_zeros()
    perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(graph.indptr, graph.indices))
    return np.asarray(perm, dtype=np.int64)


def _solve_bordered(bordered: sp.csc_matrix, rhs: np.ndarray, ordering: str) -> np.ndarray:
    """Solve with SuperLU; nested dissection (d = 3 grids) or COLAMD (d = 2 grids).

    Measured on Gaussian fields: the periodic 3-D operators at L = 16 factorise 4x faster
    under nested dissection than under COLAMD; the 2-D ones 2x slower.
    """
    if ordering == "nested_dissection":
        perm = _nested_dissection(bordered)
        permuted = bordered[perm][:, perm].tocsc()
        try:
            lu = spla.splu(permuted, permc_spec="NATURAL", diag_pivot_thresh=ND_PIVOT_THRESHOLD)
            solution = np.empty_like(rhs)
            solution[perm] = lu.solve(rhs[perm])
            defect = np.linalg.norm(bordered @ solution - rhs)
            if np.all(np.isfinite(solution)) and defect <= ND_RESIDUAL_TOL * max(
                1.0, float(np.linalg.norm(solution))
            ):
                return solution
        except RuntimeError:
            pass
    return spla.splu(bordered).solve(rhs)


def _null_space(
    matrix: sp.spmatrix,
    gauge_blocks: list[tuple[int, int]],
    null_tol: float,
    borders: int,
    ordering: str = "colamd",
) -> _Null:
    """Right null space of a square sparse ``matrix`` by a bordered sparse LU.

    The borders are unit vectors at random positions (sparse, so that the factorisation's
    fill is that of the operator).  ``gauge_blocks``: index ranges that each hold a known
    left null vector's support (one border column is placed in each, so that the borders
    complement the range); the rest are anywhere.
    """
    size = matrix.shape[0]
    rng = np.random.default_rng(BORDER_SEED)
    scale = float(abs(matrix).max()) or 1.0
    a = (matrix / scale).tocsc()
    r = len(gauge_blocks) + borders
    while True:
        col_at = [int(rng.integers(lo, hi)) for lo, hi in gauge_blocks]
        while len(col_at) < r:  # distinct positions: equal columns would make it singular
            k = int(rng.integers(size))
            if k not in col_at:
                col_at.append(k)
        col_at = np.array(col_at)
        row_at = rng.choice(size, size=r, replace=False)
        cols = sp.csc_matrix((np.ones(r), (col_at, np.arange(r))), shape=(size, r))
        rows_b = sp.csc_matrix((np.ones(r), (row_at, np.arange(r))), shape=(size, r))
        bordered = sp.bmat([[a, cols], [rows_b.T, None]], format="csc")
        rhs = np.zeros((size + r, r))
        rhs[size:] = np.eye(r)
        try:
            solution = _solve_bordered(bordered, rhs, ordering)
            ok = bool(np.all(np.isfinite(solution)))
            if ok:
                # a bordered matrix that is singular in all but rounding (more null
                # directions than borders) shows as a large solve residual
                defect = np.linalg.norm(bordered @ solution - rhs)
                ok = defect <= BORDERED_RESIDUAL_TOL * max(1.0, float(np.linalg.norm(solution)))
        except RuntimeError:  # exactly singular: more null directions than borders
            ok = False
        if ok:
            v, lam = solution[:size], solution[size:]
            s_lam = np.linalg.svd(lam, compute_uv=False)
            # the operator is scaled to unit largest entry and the borders are unit vectors,
            # so that the border matrix's singular values are on an absolute scale
            nullity = int(np.sum(s_lam < null_tol))
            if nullity < r:  # at least one non-null direction: the borders sufficed
                break
        if r >= MAX_BORDERS:
            raise InputError(
                "p_field: the discrete operator has more than "
                f"{MAX_BORDERS} null directions; the field is degenerate beyond what the "
                "solver resolves (rank-lost or exactly resonant cells)"
            )
        r = min(2 * r, MAX_BORDERS)
    _, _, vt = np.linalg.svd(lam)
    null_y = vt[r - nullity :].T  # right singular vectors of the smallest singular values
    vectors = v @ null_y
    if nullity:
        vectors, _ = np.linalg.qr(vectors)
    residual = float(np.linalg.norm(a @ vectors)) if nullity else 0.0
    return _Null(vectors, s_lam, residual, r)


def _ordering(dim: int) -> str:
    return "nested_dissection" if dim == 3 else "colamd"
