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

The per-pair functions take whole arrays plus member indices rather than row views: creating
views inside a hot loop costs numba several times the arithmetic of a join.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit

STATUS_OK = 0
STATUS_BOTH_DEGENERATE = 1
STATUS_RANK_LOST = 2
N_CHUNKS = 64  # fixed work split: results never depend on the thread count


@jit(inline="always")
def canonicalise_row_d2(rows, i):
    """Scale d = 2 Mandel row ``rows[i]`` to unit norm, sign fixed by its largest component.

    Branch-free in the data (selects, copysign), since the sign and the largest component are
    random in a pool.  Returns False (row untouched) if the row is zero.
    """
    r0 = rows[i, 0]
    r1 = rows[i, 1]
    r2 = rows[i, 2]
    nrm2 = r0 * r0 + r1 * r1 + r2 * r2
    if not nrm2 > 0.0:
        return False
    big = r0
    big = r1 if abs(r1) > abs(big) else big
    big = r2 if abs(r2) > abs(big) else big
    scale = math.copysign(1.0 / math.sqrt(nrm2), big)
    rows[i, 0] = r0 * scale
    rows[i, 1] = r1 * scale
    rows[i, 2] = r2 * scale
    return True


@jit(inline="always")
def orthonormalise_work(w, rank_tol):
    """Gram-Schmidt with selective re-orthogonalisation on a contiguous ``(3, 6)`` block.

    A row is projected a second time only when the first projection removed more than half of
    its squared norm (the Daniel-Gragg-Kaufman-Stewart criterion), which keeps orthogonality
    at rounding level.  Returns False if the rows are dependent (relative ``rank_tol``).
    """
    for a in range(3):
        before = 0.0
        for k in range(6):
            before += w[a, k] * w[a, k]
        reference = before
        for _sweep in range(2):
            for b in range(a):
                dot = 0.0
                for k in range(6):
                    dot += w[a, k] * w[b, k]
                for k in range(6):
                    w[a, k] -= dot * w[b, k]
            nrm2 = 0.0
            for k in range(6):
                nrm2 += w[a, k] * w[a, k]
            if a == 0 or nrm2 > 0.5 * before:
                break
            before = nrm2
        if not (nrm2 > 0.0 and nrm2 >= rank_tol * rank_tol * reference):
            return False
        inv = 1.0 / math.sqrt(nrm2)
        for k in range(6):
            w[a, k] *= inv
    return True


@jit(parallel=True)
def canonicalise_d2(rows, ok):
    """Canonical gauge of a batch of d = 2 rows ``(N, 3)`` in place; ``ok[i]`` False if zero."""
    for i in numba.prange(rows.shape[0]):
        ok[i] = canonicalise_row_d2(rows, i)


@jit(parallel=True)
def canonicalise_d3(rows, ok, rank_tol):
    """Orthonormalise a batch of d = 3 row blocks ``(N, 3, 6)`` in place; flag dependent rows."""
    n = rows.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        w = np.empty((3, 6))
        for i in range(chunk * n // N_CHUNKS, (chunk + 1) * n // N_CHUNKS):
            # element loops, not slice assignments: those compile numba's shape checks with
            # their error messages (string formatting), 60 % of this kernel's compile time
            for a in range(3):
                for k in range(6):
                    w[a, k] = rows[i, a, k]
            ok[i] = orthonormalise_work(w, rank_tol)
            if ok[i]:
                for a in range(3):
                    for k in range(6):
                        rows[i, a, k] = w[a, k]


@jit(inline="always")
def join_pair_d2(a, ia, b, ib, tangential, out, io, degenerate_tol):
    """Join canonical d = 2 rows ``a[ia]`` and ``b[ib]`` into ``out[io]``; return the status."""
    a0 = a[ia, 0]
    a1 = a[ia, 1]
    a2 = a[ia, 2]
    b0 = b[ib, 0]
    b1 = b[ib, 1]
    b2 = b[ib, 2]
    a_tt = a0 * tangential[0] + a1 * tangential[1] + a2 * tangential[2]
    b_tt = b0 * tangential[0] + b1 * tangential[1] + b2 * tangential[2]
    if abs(a_tt) < degenerate_tol and abs(b_tt) < degenerate_tol:
        out[io, 0] = 0.0
        out[io, 1] = 0.0
        out[io, 2] = 0.0
        return STATUS_BOTH_DEGENERATE
    out[io, 0] = b_tt * a0 + a_tt * b0
    out[io, 1] = b_tt * a1 + a_tt * b1
    out[io, 2] = b_tt * a2 + a_tt * b2
    if not canonicalise_row_d2(out, io):
        return STATUS_RANK_LOST
    return STATUS_OK


@jit(inline="always")
def _tangential_block(blocks, i, tangential, out):
    # out[a, b] = sum_k blocks[i, a, k] tangential[k, b]
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(6):
                s += blocks[i, a, k] * tangential[k, b]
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
def _det3(t):
    return (
        t[0, 0] * (t[1, 1] * t[2, 2] - t[1, 2] * t[2, 1])
        - t[0, 1] * (t[1, 0] * t[2, 2] - t[1, 2] * t[2, 0])
        + t[0, 2] * (t[1, 0] * t[2, 1] - t[1, 1] * t[2, 0])
    )


@jit(inline="always")
def _closed_form_d3(x, ix, tx, y, iy, ty, adj, prod, w):
    """``w = det(X_tt) Y + Y_tt adj(X_tt) X``."""
    det_x = _det_adj3(tx, adj)
    for r in range(3):
        for s in range(3):
            acc = 0.0
            for k in range(3):
                acc += ty[r, k] * adj[k, s]
            prod[r, s] = acc
    for r in range(3):
        for k in range(6):
            acc = det_x * y[iy, r, k]
            for s in range(3):
                acc += prod[r, s] * x[ix, s, k]
            w[r, k] = acc


@jit(inline="always")
def join_pair_d3(a, ia, b, ib, tangential, out, io, degenerate_tol, rank_tol, work):
    """Join canonical d = 3 blocks ``a[ia]`` and ``b[ib]`` (3 x 6) into ``out[io]``; status.

    ``work`` is the tuple of scratch arrays made by :func:`join_work`.
    """
    ta, tb, adj, prod, w = work
    _tangential_block(a, ia, tangential, ta)
    _tangential_block(b, ib, tangential, tb)
    det_a = _det3(ta)
    det_b = _det3(tb)
    if abs(det_a) < degenerate_tol and abs(det_b) < degenerate_tol:
        for r in range(3):
            for k in range(6):
                out[io, r, k] = 0.0
        return STATUS_BOTH_DEGENERATE
    # X: the inverted block (larger |det|), Y: the other
    if abs(det_b) > abs(det_a):
        _closed_form_d3(b, ib, tb, a, ia, ta, adj, prod, w)
    else:
        _closed_form_d3(a, ia, ta, b, ib, tb, adj, prod, w)
    ok = orthonormalise_work(w, rank_tol)
    for r in range(3):
        for k in range(6):
            out[io, r, k] = w[r, k]
    return STATUS_OK if ok else STATUS_RANK_LOST


@jit(inline="always")
def join_work():
    """Scratch arrays of one thread for ``join_pair_d3``."""
    return (
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 6)),
    )


@jit(parallel=True)
def join_batch_d2(a, b, tangential, out, status, degenerate_tol):
    """Join ``a[i]`` with ``b[i]`` for a batch of canonical d = 2 rows ``(N, 3)``."""
    for i in numba.prange(a.shape[0]):
        status[i] = join_pair_d2(a, i, b, i, tangential, out, i, degenerate_tol)


@jit(parallel=True)
def join_batch_d3(a, b, tangential, out, status, degenerate_tol, rank_tol):
    """Join ``a[i]`` with ``b[i]`` for a batch of canonical d = 3 blocks ``(N, 3, 6)``, pair by
    pair: the reference of the tile-wise ``kernels.tiles.join_pairs_d3`` that ``combine`` uses
    (bit-identical, tested)."""
    n = a.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        work = join_work()
        for i in range(chunk * n // N_CHUNKS, (chunk + 1) * n // N_CHUNKS):
            status[i] = join_pair_d3(a, i, b, i, tangential, out, i, degenerate_tol, rank_tol, work)
