"""Compiled conversions between full tensors ``p_ijkl`` and Mandel rows, with input checks.

The checks are the ones of ``rgflow.representation.validate_p`` (finite, antisymmetric in ij,
symmetric in kl, nonzero); each member gets an error code so that the caller can name the
first offending index.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit

CODE_OK = 0
CODE_NONFINITE = 1
CODE_ZERO = 2
CODE_NOT_ANTISYMMETRIC = 3
CODE_NOT_SYMMETRIC = 4

SQRT2 = np.sqrt(2.0)

# Mandel index pairs and, in d = 3, the (i, j) of p_ij that carries row a (p_ij = eps_ija q_a)
PAIRS2 = np.array([[0, 0], [1, 1], [0, 1]], dtype=np.int64)
PAIRS3 = np.array([[0, 0], [1, 1], [2, 2], [1, 2], [0, 2], [0, 1]], dtype=np.int64)
ROW_PLANE3 = np.array([[1, 2], [2, 0], [0, 1]], dtype=np.int64)


@jit(inline="always")
def check_member(p, i, tol):
    """Error code of member ``i`` of flattened full tensors ``p`` ``(N, d, d, d, d)``."""
    d = p.shape[1]
    scale = 0.0
    code = CODE_OK
    for a in range(d):
        for b in range(d):
            for k in range(d):
                for l in range(d):
                    v = p[i, a, b, k, l]
                    if not np.isfinite(v):
                        code = CODE_NONFINITE
                    elif abs(v) > scale:
                        scale = abs(v)
    if code == CODE_OK and scale == 0.0:
        code = CODE_ZERO
    if code == CODE_OK:
        limit = tol * scale
        for a in range(d):
            for b in range(d):
                for k in range(d):
                    for l in range(d):
                        if abs(p[i, a, b, k, l] + p[i, b, a, k, l]) > limit:
                            code = CODE_NOT_ANTISYMMETRIC
                        elif code == CODE_OK and abs(p[i, a, b, k, l] - p[i, a, b, l, k]) > limit:
                            code = CODE_NOT_SYMMETRIC
    return code


@jit(parallel=True)
def check_p(p, tol, codes):
    """Per-member error code of flattened full tensors ``p`` ``(N, d, d, d, d)``."""
    for i in numba.prange(p.shape[0]):
        codes[i] = check_member(p, i, tol)


@jit(parallel=True)
def p_to_rows_d2(p, rows):
    """Mandel rows ``(N, 1, 3)`` from ``p`` ``(N, 2, 2, 2, 2)``: ``q = p_01``."""
    for i in numba.prange(p.shape[0]):
        for r in range(3):
            k, l = PAIRS2[r, 0], PAIRS2[r, 1]
            w = 1.0 if k == l else SQRT2
            rows[i, 0, r] = w * p[i, 0, 1, k, l]


@jit(parallel=True)
def p_to_rows_d3(p, rows):
    """Mandel rows ``(N, 3, 6)`` from ``p`` ``(N, 3, 3, 3, 3)``: ``q_a = 1/2 eps_ija p_ij``."""
    for i in numba.prange(p.shape[0]):
        for a in range(3):
            u, v = ROW_PLANE3[a, 0], ROW_PLANE3[a, 1]
            for r in range(6):
                k, l = PAIRS3[r, 0], PAIRS3[r, 1]
                w = 1.0 if k == l else SQRT2
                rows[i, a, r] = w * 0.5 * (p[i, u, v, k, l] - p[i, v, u, k, l])


@jit(parallel=True)
def rows_to_p_d2(rows, p):
    """Full ``p = e (x) q`` ``(N, 2, 2, 2, 2)`` from Mandel rows ``(N, 1, 3)``."""
    for i in numba.prange(rows.shape[0]):
        for a in range(2):
            for b in range(2):
                for k in range(2):
                    for l in range(2):
                        p[i, a, b, k, l] = 0.0
        for r in range(3):
            k, l = PAIRS2[r, 0], PAIRS2[r, 1]
            val = rows[i, 0, r] if k == l else rows[i, 0, r] / SQRT2
            p[i, 0, 1, k, l] = val
            p[i, 0, 1, l, k] = val
            p[i, 1, 0, k, l] = -val
            p[i, 1, 0, l, k] = -val


@jit(parallel=True)
def rows_to_p_d3(rows, p):
    """Full ``p_ijkl = eps_ija q_akl`` ``(N, 3, 3, 3, 3)`` from Mandel rows ``(N, 3, 6)``."""
    for i in numba.prange(rows.shape[0]):
        for a in range(3):
            for b in range(3):
                for k in range(3):
                    for l in range(3):
                        p[i, a, b, k, l] = 0.0
        for a in range(3):
            u, v = ROW_PLANE3[a, 0], ROW_PLANE3[a, 1]
            for r in range(6):
                k, l = PAIRS3[r, 0], PAIRS3[r, 1]
                val = rows[i, a, r] if k == l else rows[i, a, r] / SQRT2
                p[i, u, v, k, l] = val
                p[i, u, v, l, k] = val
                p[i, v, u, k, l] = -val
                p[i, v, u, l, k] = -val
