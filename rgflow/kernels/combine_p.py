"""``rgflow.combine`` on full ``p`` arrays in one compiled pass per pair.

Per pair: the input checks of ``convert.check_p``, the Mandel rows (``convert.p_to_rows_*``),
the canonical gauge (``join.canonicalise_row_d2`` / ``join.orthonormalise_work``), the closed-form
join (``join.join_pair_d2`` / ``join.join_pair_d3``) and the full composite tensor
(``convert.rows_to_p_*``), the same arithmetic in the same order as the separate passes, so the
result is bit-identical to them.  Each full tensor is read once and the composite written once:
the memory traffic of reading two and writing one ``p`` array.  A pair whose check fails, or
that leaves the closed form, gets a nonzero code and is finished (or reported) by the caller.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.convert import PAIRS2, PAIRS3, ROW_PLANE3, SQRT2, check_member
from rgflow.kernels.join import (
    STATUS_OK,
    canonicalise_row_d2,
    join_pair_d2,
    join_pair_d3,
    join_work,
    orthonormalise_work,
)

CODE_RANK = 5  # the rows of an input are zero or dependent (canonical_rows would raise)
CODE_SPECIAL = 6  # the pair leaves the closed form (both degenerate, or rank lost)
N_CHUNKS = 256  # fixed work split: results never depend on the thread count


@jit(parallel=True)
def combine_p_d2(p1, p2, tangential, degenerate_tol, symmetry_tol, out, codes):
    """``out[i]`` = composite ``p`` of ``p1[i]``, ``p2[i]`` (``(N, 2, 2, 2, 2)``); ``codes[i]``."""
    n = p1.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        rows = np.empty((2, 3))
        res = np.empty((1, 3))
        for i in range(chunk * n // N_CHUNKS, (chunk + 1) * n // N_CHUNKS):
            code = check_member(p1, i, symmetry_tol)
            if code == 0:
                code = check_member(p2, i, symmetry_tol)
            if code == 0:
                for r in range(3):
                    k, l = PAIRS2[r, 0], PAIRS2[r, 1]
                    w = 1.0 if k == l else SQRT2
                    rows[0, r] = w * p1[i, 0, 1, k, l]
                    rows[1, r] = w * p2[i, 0, 1, k, l]
                if not (canonicalise_row_d2(rows, 0) and canonicalise_row_d2(rows, 1)):
                    code = CODE_RANK
            if code == 0:
                status = join_pair_d2(rows, 0, rows, 1, tangential, res, 0, degenerate_tol)
                if status != STATUS_OK:
                    code = CODE_SPECIAL
            codes[i] = code
            if code != 0:
                continue
            for a in range(2):
                for b in range(2):
                    for k in range(2):
                        for l in range(2):
                            out[i, a, b, k, l] = 0.0
            for r in range(3):
                k, l = PAIRS2[r, 0], PAIRS2[r, 1]
                val = res[0, r] if k == l else res[0, r] / SQRT2
                out[i, 0, 1, k, l] = val
                out[i, 0, 1, l, k] = val
                out[i, 1, 0, k, l] = -val
                out[i, 1, 0, l, k] = -val


@jit(parallel=True)
def combine_p_d3(p1, p2, tangential, degenerate_tol, rank_tol, symmetry_tol, out, codes):
    """``out[i]`` = composite ``p`` of ``p1[i]``, ``p2[i]`` (``(N, 3, 3, 3, 3)``); ``codes[i]``."""
    n = p1.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        rows = np.empty((2, 3, 6))
        w1 = np.empty((3, 6))
        w2 = np.empty((3, 6))
        res = np.empty((1, 3, 6))
        work = join_work()
        for i in range(chunk * n // N_CHUNKS, (chunk + 1) * n // N_CHUNKS):
            code = check_member(p1, i, symmetry_tol)
            if code == 0:
                code = check_member(p2, i, symmetry_tol)
            if code == 0:
                for a in range(3):
                    u, v = ROW_PLANE3[a, 0], ROW_PLANE3[a, 1]
                    for r in range(6):
                        k, l = PAIRS3[r, 0], PAIRS3[r, 1]
                        w = 1.0 if k == l else SQRT2
                        w1[a, r] = w * 0.5 * (p1[i, u, v, k, l] - p1[i, v, u, k, l])
                        w2[a, r] = w * 0.5 * (p2[i, u, v, k, l] - p2[i, v, u, k, l])
                if orthonormalise_work(w1, rank_tol) and orthonormalise_work(w2, rank_tol):
                    rows[0] = w1
                    rows[1] = w2
                else:
                    code = CODE_RANK
            if code == 0:
                status = join_pair_d3(
                    rows, 0, rows, 1, tangential, res, 0, degenerate_tol, rank_tol, work
                )
                if status != STATUS_OK:
                    code = CODE_SPECIAL
            codes[i] = code
            if code != 0:
                continue
            for a in range(3):
                for b in range(3):
                    for k in range(3):
                        for l in range(3):
                            out[i, a, b, k, l] = 0.0
            for a in range(3):
                u, v = ROW_PLANE3[a, 0], ROW_PLANE3[a, 1]
                for r in range(6):
                    k, l = PAIRS3[r, 0], PAIRS3[r, 1]
                    val = res[0, a, r] if k == l else res[0, a, r] / SQRT2
                    out[i, u, v, k, l] = val
                    out[i, u, v, l, k] = val
                    out[i, v, u, k, l] = -val
                    out[i, v, u, l, k] = -val
