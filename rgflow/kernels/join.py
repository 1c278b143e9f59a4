"""Compiled kernels of the 2x1 block join on Mandel rows (axis-aligned and oblique normals).

A constraint is stored as its ``c x m`` matrix of Mandel rows in the canonical gauge (unit norm
in d = 2, orthonormal rows in d = 3).  The joining plane enters only through an orthonormal basis
``tangential`` (``m x c``, Mandel coordinates) of the stress components that may jump across it.

Division-free closed forms (``X`` the block whose tangential matrix is inverted, ``Y`` the other)::

    d = 2:  q = Y_tt X + X_tt Y
    d = 3:  Q = det(X_tt) Y + Y_tt adj(X_tt) X

The d = 3 form is ``det(X_tt) (Y + Y_tt X_tt^{-1} X)``, exact whenever ``X_tt`` is invertible
whatever ``Y_tt`` is; choosing for ``X`` the block with the larger ``|det Q_tt|`` keeps the result
accurate when the other block is degenerate.  Pairs in which both blocks have
``|det Q_tt| < degenerate_tol`` get status ``STATUS_BOTH_DEGENERATE`` and must be handled by the
first-principles route (``rgflow.blockmap``).
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit

STATUS_OK = 0
STATUS_BOTH_DEGENERATE = 1
STATUS_RANK_LOST = 2


@jit(inline="always")
def canonicalise_row_d2(row):
    """Scale a d = 2 Mandel row to unit norm, sign fixed by its largest-magnitude component.

    Returns False (row untouched) if the row is zero.
    """
    nrm2 = row[0] * row[0] + row[1] * row[1] + row[2] * row[2]
    if not nrm2 > 0.0:
        return False
    big = 0
    for k in range(1, 3):
        if abs(row[k]) > abs(row[big]):
            big = k
    scale = 1.0 / np.sqrt(nrm2)
    if row[big] < 0.0:
        scale = -scale
    for k in range(3):
        row[k] *= scale
    return True


@jit(inline="always")
def orthonormalise_rows(rows, rank_tol):
    """Modified Gram-Schmidt, applied twice for accuracy, on a ``c x m`` block in place.

    Returns False if a row keeps less than ``rank_tol`` of its norm after projecting out the
    previous rows (the rows are numerically dependent).
    """
    c, m = rows.shape
    for sweep in range(2):
        for a in range(c):
            before = 0.0
            for k in range(m):
                before += rows[a, k] * rows[a, k]
            for b in range(a):
                dot = 0.0
                for k in range(m):
                    dot += rows[a, k] * rows[b, k]
                for k in range(m):
                    rows[a, k] -= dot * rows[b, k]
            nrm2 = 0.0
            for k in range(m):
                nrm2 += rows[a, k] * rows[a, k]
            if not (nrm2 > 0.0 and (sweep == 1 or nrm2 >= rank_tol * rank_tol * before)):
                return False
            inv = 1.0 / np.sqrt(nrm2)
            for k in range(m):
                rows[a, k] *= inv
    return True


@jit(parallel=True)
def canonicalise_d2(rows, ok):
    """Canonical gauge of a batch of d = 2 rows ``(N, 3)`` in place; ``ok[i]`` False if zero."""
    for i in numba.prange(rows.shape[0]):
        ok[i] = canonicalise_row_d2(rows[i])


@jit(parallel=True)
def canonicalise_d3(rows, ok, rank_tol):
    """Orthonormalise a batch of d = 3 row blocks ``(N, 3, 6)`` in place; flag dependent rows."""
    for i in numba.prange(rows.shape[0]):
        ok[i] = orthonormalise_rows(rows[i], rank_tol)


@jit(inline="always")
def join_pair_d2(a, b, tangential, out, degenerate_tol):
    """Join two canonical d = 2 rows; write the canonical composite into ``out``; return status."""
    a_tt = a[0] * tangential[0] + a[1] * tangential[1] + a[2] * tangential[2]
    b_tt = b[0] * tangential[0] + b[1] * tangential[1] + b[2] * tangential[2]
    if abs(a_tt) < degenerate_tol and abs(b_tt) < degenerate_tol:
        for k in range(3):
            out[k] = 0.0
        return STATUS_BOTH_DEGENERATE
    for k in range(3):
        out[k] = b_tt * a[k] + a_tt * b[k]
    if not canonicalise_row_d2(out):
        return STATUS_RANK_LOST
    return STATUS_OK


@jit(inline="always")
def _tangential_block(rows, tangential, out):
    # out[a, b] = sum_k rows[a, k] tangential[k, b]
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(6):
                s += rows[a, k] * tangential[k, b]
            out[a, b] = s


@jit(inline="always")
def _det_adj3(t, adj):
    adj[0, 0] = t[1, 1] * t[2, 2] - t[1, 2] * t[2, 1]
    adj[0, 1] = t[0, 2] * t[2, 1] - t[0, 1] * t[2, 2]
    adj[0, 2] = t[0, 1] * t[1, 2] - t[0, 2] * t[1, 1]
    adj[1, 0] = t[1, 2] * t[2, 0] - t[1, 0] * t[2, 2]
    adj[1, 1] = t[0, 0] * t[2, 2] - t[0, 2] * t[2, 0]
    adj[1, 2] = t[0, 2] * t[1, 0] - t[0, 0] * t[1, 2]
    adj[2, 0] = t[1, 0] * t[2, 1] - t[1, 1] * t[2, 0]
    adj[2, 1] = t[0, 1] * t[2, 0] - t[0, 0] * t[2, 1]
    adj[2, 2] = t[0, 0] * t[1, 1] - t[0, 1] * t[1, 0]
    return t[0, 0] * adj[0, 0] + t[0, 1] * adj[1, 0] + t[0, 2] * adj[2, 0]


@jit(inline="always")
def join_pair_d3(a, b, tangential, out, degenerate_tol, rank_tol, scratch):
    """Join two canonical d = 3 row blocks ``(3, 6)``; write the canonical composite; status.

    ``scratch`` is a ``(4, 3, 3)`` work array.
    """
    ta = scratch[0]
    tb = scratch[1]
    adj = scratch[2]
    prod = scratch[3]
    _tangential_block(a, tangential, ta)
    _tangential_block(b, tangential, tb)
    det_a = (
        ta[0, 0] * (ta[1, 1] * ta[2, 2] - ta[1, 2] * ta[2, 1])
        - ta[0, 1] * (ta[1, 0] * ta[2, 2] - ta[1, 2] * ta[2, 0])
        + ta[0, 2] * (ta[1, 0] * ta[2, 1] - ta[1, 1] * ta[2, 0])
    )
    det_b = (
        tb[0, 0] * (tb[1, 1] * tb[2, 2] - tb[1, 2] * tb[2, 1])
        - tb[0, 1] * (tb[1, 0] * tb[2, 2] - tb[1, 2] * tb[2, 0])
        + tb[0, 2] * (tb[1, 0] * tb[2, 1] - tb[1, 1] * tb[2, 0])
    )
    if abs(det_a) < degenerate_tol and abs(det_b) < degenerate_tol:
        for r in range(3):
            for k in range(6):
                out[r, k] = 0.0
        return STATUS_BOTH_DEGENERATE
    # X: inverted block (larger |det|), Y: the other
    if abs(det_a) >= abs(det_b):
        x = a
        y = b
        tx = ta
        ty = tb
    else:
        x = b
        y = a
        tx = tb
        ty = ta
    det_x = _det_adj3(tx, adj)
    # prod = Y_tt adj(X_tt)
    for r in range(3):
        for s in range(3):
            acc = 0.0
            for k in range(3):
                acc += ty[r, k] * adj[k, s]
            prod[r, s] = acc
    for r in range(3):
        for k in range(6):
            acc = det_x * y[r, k]
            for s in range(3):
                acc += prod[r, s] * x[s, k]
            out[r, k] = acc
    if not orthonormalise_rows(out, rank_tol):
        return STATUS_RANK_LOST
    return STATUS_OK


@jit(parallel=True)
def join_batch_d2(a, b, tangential, out, status, degenerate_tol):
    """Join ``a[i]`` with ``b[i]`` for a batch of canonical d = 2 rows ``(N, 3)``."""
    for i in numba.prange(a.shape[0]):
        status[i] = join_pair_d2(a[i], b[i], tangential, out[i], degenerate_tol)


N_CHUNKS = 64  # fixed work split: results never depend on the thread count


@jit(parallel=True)
def join_batch_d3(a, b, tangential, out, status, degenerate_tol, rank_tol):
    """Join ``a[i]`` with ``b[i]`` for a batch of canonical d = 3 blocks ``(N, 3, 6)``."""
    n = a.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        scratch = np.empty((4, 3, 3))
        for i in range(chunk * n // N_CHUNKS, (chunk + 1) * n // N_CHUNKS):
            status[i] = join_pair_d3(
                a[i], b[i], tangential, out[i], degenerate_tol, rank_tol, scratch
            )
