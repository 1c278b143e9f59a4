"""Tile-wise d = 3 joins shared by the pool engine and ``rgflow.blockmap.combine``.

The parents of ``JOIN_TILE_D3`` members are gathered into structure-of-arrays tiles and joined
by loops over the members that vectorise (per-member calls with array arguments and small heap
scratch arrays cost numba several times the arithmetic); the rows are bit-identical per member
to ``join.join_pair_d3``.  ``join_pairs_d3`` joins consecutive pairs (``combine``, the lattice
mode); ``rgflow.kernels.pool.pool_step_d3`` joins the counter-based random pairs of a pool
generation with the same tile functions, prefetching the next tile's parents.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from rgflow._numba import jit
from rgflow.kernels.join import (
    STATUS_BOTH_DEGENERATE,
    STATUS_OK,
    STATUS_RANK_LOST,
    join_pair_d3,
    join_work,
)
from rgflow.kernels.rng import draw_index

N_CHUNKS = 256  # fixed work split of join_pairs_d3: results never depend on the thread count

# Cache level hint of the software prefetch of the next tile's parents (``llvm.prefetch``
# locality: 3 = all levels, 2 = L2 and outward): the tile is joined from L2.
_PREFETCH_LOCALITY = 2


@intrinsic
def prefetch_row(typingctx, arr, i, offset):
    """Software prefetch (read) of the cache line at byte ``offset`` of ``arr[i]``.

    Parameters
    ----------
    arr : array
        Any numba array; ``arr[i]`` is its ``i``-th sub-array along axis 0.
    i, offset : int
        Index along axis 0 and byte offset from the start of ``arr[i]``.

    Notes
    -----
    numba has no prefetch; the random gather of a large population is latency bound, and
    prefetching the next tile's parents while the current tile is joined overlaps the two.
    A prefetch is only a hint (it never faults) and changes no result.
    """
    if not (
        isinstance(arr, types.Array)
        and isinstance(i, types.Integer)
        and isinstance(offset, types.Integer)
    ):
        return None

    def codegen(context, builder, signature, args):
        aryty, ity, oty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        zero = ir.Constant(cgutils.intp_t, 0)
        first = [context.cast(builder, args[1], ity, types.intp)] + [zero] * (aryty.ndim - 1)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, first)
        off = context.cast(builder, args[2], oty, types.intp)
        byte = builder.gep(builder.bitcast(ptr, cgutils.voidptr_t), [off])
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [cgutils.voidptr_t, i32, i32, i32])
        # the name's pointer suffix ("p0" or "p0i8") follows llvmlite's pointer model
        fn = builder.module.declare_intrinsic("llvm.prefetch", [cgutils.voidptr_t], fnty)
        # (address, read, locality, data cache)
        hint = [ir.Constant(i32, 0), ir.Constant(i32, _PREFETCH_LOCALITY), ir.Constant(i32, 1)]
        builder.call(fn, [byte, *hint])
        return context.get_dummy_value()

    return types.void(arr, i, offset), codegen


@jit(inline="always")
def parents_tile(key, first, count, n, parents):
    """Parent indices ``(2, TILE)`` of members ``first .. first+count-1``.

    A loop of its own (pure arithmetic on two outputs) so that the hashing vectorises in
    every kernel that uses it, whatever else the kernel touches.
    """
    for t in range(count):
        parents[0, t] = draw_index(key, first + t, 0, n)
        parents[1, t] = draw_index(key, first + t, 1, n)


# Members per d = 3 join tile.  Small tiles keep the scratch tiles in L1 and let the prefetch
# of the next tile's parents (one tile ahead) start soon enough (measured: 32 beats 64..256);
# the padding keeps the row stride of the scratch tiles off a power of two.
JOIN_TILE_D3 = 32
JOIN_PAD_D3 = JOIN_TILE_D3 + 8


@jit(inline="always")
def _dot6(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):
    # accumulated from 0.0 in k order, as the loops of join.py (bit-identical, signed zeros too)
    s = 0.0
    s += x0 * y0
    s += x1 * y1
    s += x2 * y2
    s += x3 * y3
    s += x4 * y4
    s += x5 * y5
    return s


@jit(inline="always")
def _sub6(x0, x1, x2, x3, x4, x5, d, y0, y1, y2, y3, y4, y5):
    # x -= d y (the projection step of orthonormalise_work)
    return x0 - d * y0, x1 - d * y1, x2 - d * y2, x3 - d * y3, x4 - d * y4, x5 - d * y5


@jit(inline="always")
def _sel6(c, x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):
    # x if c else y, component-wise (a select, so the loop over the members stays vectorised)
    return (
        x0 if c else y0, x1 if c else y1, x2 if c else y2,
        x3 if c else y3, x4 if c else y4, x5 if c else y5,
    )  # fmt: skip


@jit(inline="always")
def _finish_row(x0, x1, x2, x3, x4, x5, e0, e1, e2, e3, e4, e5, nrm1, nrm2, before, tol2):
    """End of one Gram-Schmidt row of ``orthonormalise_work``: the once-projected row ``x``
    (squared norm ``nrm1``) or the twice-projected ``e`` (``nrm2``) if the first sweep removed
    more than half of ``before``; the rank test; the normalised row and the test's result."""
    once = nrm1 > 0.5 * before
    x0, x1, x2, x3, x4, x5 = _sel6(once, x0, x1, x2, x3, x4, x5, e0, e1, e2, e3, e4, e5)
    nrm = nrm1 if once else nrm2
    ok = (nrm > 0.0) & (nrm >= tol2 * before)
    inv = 1.0 / math.sqrt(nrm)
    return x0 * inv, x1 * inv, x2 * inv, x3 * inv, x4 * inv, x5 * inv, ok


@jit(inline="always")
def gather_soa_d3(pa, pb, parents, count, qa, qb, ahead, count_ahead):
    """Parents ``pa[parents[0, :count]]``, ``pb[parents[1, :count]]`` into structure-of-arrays
    tiles; prefetches the first parents ``pa[ahead[0, :count_ahead]]`` of the next tile.

    Parameters
    ----------
    pa, pb : (N, 3, 6) float64
        Where the first and the second parents are (the population twice in the pool).
    parents : (2, JOIN_TILE_D3) int64
        Parent indices of the tile's members.
    count : int
        Members in the tile.
    qa, qb : (18, JOIN_PAD_D3) float64
        Output: entry ``(a, k)`` of the first / second parent of member ``t`` in
        ``q[6 a + k, t]``.
    ahead : (2, JOIN_TILE_D3) int64
        Parent indices of the next tile.
    count_ahead : int
        Members in the next tile (0: none).

    Notes
    -----
    The load loop has no arithmetic, so its random accesses overlap; the prefetches are
    spread over this loop and the store loop (``store_tile_d3``) rather than issued in one
    burst, which would stall the core on the few line-fill buffers.
    """
    for t in range(count):
        j = parents[0, t]
        k = parents[1, t]
        for a in range(3):
            for r in range(6):
                qa[6 * a + r, t] = pa[j, a, r]
                qb[6 * a + r, t] = pb[k, a, r]
        if t < count_ahead:
            # a 144-byte block spans at most 4 cache lines (not a helper function: a
            # per-member call with array arguments costs reference counting)
            m = ahead[0, t]
            prefetch_row(pa, m, 0)
            prefetch_row(pa, m, 64)
            prefetch_row(pa, m, 128)
            prefetch_row(pa, m, 143)


@jit(inline="always")
def _coefficients_tile_d3(qa, qb, count, tangential, degenerate_tol, coef, swap, degenerate):
    """The coefficients of the closed form of each member of a tile.

    Parameters
    ----------
    qa, qb : (18, JOIN_PAD_D3) float64
        The parents ``A``, ``B`` (see ``gather_soa_d3``).
    count : int
        Members in the tile.
    tangential : (6, 3) float64
        Tangential basis ``T``.
    degenerate_tol : float
        Threshold of ``|det Q_tt|``.
    coef : (10, JOIN_PAD_D3) float64
        Output: ``coef[0] = det(X_tt)`` (the formula of ``join._det_adj3``) and
        ``coef[1 + 3 r + s] = (Y_tt adj(X_tt))_{rs}``.
    swap, degenerate : (JOIN_TILE_D3,) bool
        Output: ``X`` is ``B`` (``|det B_tt| > |det A_tt|``); both ``|det| < degenerate_tol``
        (``_det3``).

    Notes
    -----
    The arithmetic of ``join._tangential_block``, ``_det3`` and ``_closed_form_d3`` in the
    same order, written out in scalars with X, Y chosen by selects, so that the loop vectorises.
    """
    c00, c01, c02 = tangential[0, 0], tangential[0, 1], tangential[0, 2]
    c10, c11, c12 = tangential[1, 0], tangential[1, 1], tangential[1, 2]
    c20, c21, c22 = tangential[2, 0], tangential[2, 1], tangential[2, 2]
    c30, c31, c32 = tangential[3, 0], tangential[3, 1], tangential[3, 2]
    c40, c41, c42 = tangential[4, 0], tangential[4, 1], tangential[4, 2]
    c50, c51, c52 = tangential[5, 0], tangential[5, 1], tangential[5, 2]
    for t in range(count):
        # ta = A T, tb = B T
        a0, a1, a2, a3, a4, a5 = qa[0, t], qa[1, t], qa[2, t], qa[3, t], qa[4, t], qa[5, t]
        ta00 = _dot6(a0, a1, a2, a3, a4, a5, c00, c10, c20, c30, c40, c50)
        ta01 = _dot6(a0, a1, a2, a3, a4, a5, c01, c11, c21, c31, c41, c51)
        ta02 = _dot6(a0, a1, a2, a3, a4, a5, c02, c12, c22, c32, c42, c52)
        a0, a1, a2, a3, a4, a5 = qa[6, t], qa[7, t], qa[8, t], qa[9, t], qa[10, t], qa[11, t]
        ta10 = _dot6(a0, a1, a2, a3, a4, a5, c00, c10, c20, c30, c40, c50)
        ta11 = _dot6(a0, a1, a2, a3, a4, a5, c01, c11, c21, c31, c41, c51)
        ta12 = _dot6(a0, a1, a2, a3, a4, a5, c02, c12, c22, c32, c42, c52)
        a0, a1, a2, a3, a4, a5 = qa[12, t], qa[13, t], qa[14, t], qa[15, t], qa[16, t], qa[17, t]
        ta20 = _dot6(a0, a1, a2, a3, a4, a5, c00, c10, c20, c30, c40, c50)
        ta21 = _dot6(a0, a1, a2, a3, a4, a5, c01, c11, c21, c31, c41, c51)
        ta22 = _dot6(a0, a1, a2, a3, a4, a5, c02, c12, c22, c32, c42, c52)
        b0, b1, b2, b3, b4, b5 = qb[0, t], qb[1, t], qb[2, t], qb[3, t], qb[4, t], qb[5, t]
        tb00 = _dot6(b0, b1, b2, b3, b4, b5, c00, c10, c20, c30, c40, c50)
        tb01 = _dot6(b0, b1, b2, b3, b4, b5, c01, c11, c21, c31, c41, c51)
        tb02 = _dot6(b0, b1, b2, b3, b4, b5, c02, c12, c22, c32, c42, c52)
        b0, b1, b2, b3, b4, b5 = qb[6, t], qb[7, t], qb[8, t], qb[9, t], qb[10, t], qb[11, t]
        tb10 = _dot6(b0, b1, b2, b3, b4, b5, c00, c10, c20, c30, c40, c50)
        tb11 = _dot6(b0, b1, b2, b3, b4, b5, c01, c11, c21, c31, c41, c51)
        tb12 = _dot6(b0, b1, b2, b3, b4, b5, c02, c12, c22, c32, c42, c52)
        b0, b1, b2, b3, b4, b5 = qb[12, t], qb[13, t], qb[14, t], qb[15, t], qb[16, t], qb[17, t]
        tb20 = _dot6(b0, b1, b2, b3, b4, b5, c00, c10, c20, c30, c40, c50)
        tb21 = _dot6(b0, b1, b2, b3, b4, b5, c01, c11, c21, c31, c41, c51)
        tb22 = _dot6(b0, b1, b2, b3, b4, b5, c02, c12, c22, c32, c42, c52)
        # _det3
        det_a = (
            ta00 * (ta11 * ta22 - ta12 * ta21)
            - ta01 * (ta10 * ta22 - ta12 * ta20)
            + ta02 * (ta10 * ta21 - ta11 * ta20)
        )
        det_b = (
            tb00 * (tb11 * tb22 - tb12 * tb21)
            - tb01 * (tb10 * tb22 - tb12 * tb20)
            + tb02 * (tb10 * tb21 - tb11 * tb20)
        )
        s = abs(det_b) > abs(det_a)  # X = B (ties: A), as in join_pair_d3
        swap[t] = s
        degenerate[t] = (abs(det_a) < degenerate_tol) & (abs(det_b) < degenerate_tol)
        x00, x01, x02 = (tb00 if s else ta00), (tb01 if s else ta01), (tb02 if s else ta02)
        x10, x11, x12 = (tb10 if s else ta10), (tb11 if s else ta11), (tb12 if s else ta12)
        x20, x21, x22 = (tb20 if s else ta20), (tb21 if s else ta21), (tb22 if s else ta22)
        y00, y01, y02 = (ta00 if s else tb00), (ta01 if s else tb01), (ta02 if s else tb02)
        y10, y11, y12 = (ta10 if s else tb10), (ta11 if s else tb11), (ta12 if s else tb12)
        y20, y21, y22 = (ta20 if s else tb20), (ta21 if s else tb21), (ta22 if s else tb22)
        # _det_adj3 of X_tt
        j00 = x11 * x22 - x12 * x21
        j01 = x02 * x21 - x01 * x22
        j02 = x01 * x12 - x02 * x11
        j10 = x12 * x20 - x10 * x22
        j11 = x00 * x22 - x02 * x20
        j12 = x02 * x10 - x00 * x12
        j20 = x10 * x21 - x11 * x20
        j21 = x01 * x20 - x00 * x21
        j22 = x00 * x11 - x01 * x10
        coef[0, t] = x00 * j00 + x01 * j10 + x02 * j20
        # prod = Y_tt adj(X_tt), accumulated from 0.0 as in _closed_form_d3
        z = 0.0
        coef[1, t] = z + y00 * j00 + y01 * j10 + y02 * j20
        coef[2, t] = z + y00 * j01 + y01 * j11 + y02 * j21
        coef[3, t] = z + y00 * j02 + y01 * j12 + y02 * j22
        coef[4, t] = z + y10 * j00 + y11 * j10 + y12 * j20
        coef[5, t] = z + y10 * j01 + y11 * j11 + y12 * j21
        coef[6, t] = z + y10 * j02 + y11 * j12 + y12 * j22
        coef[7, t] = z + y20 * j00 + y21 * j10 + y22 * j20
        coef[8, t] = z + y20 * j01 + y21 * j11 + y22 * j21
        coef[9, t] = z + y20 * j02 + y21 * j12 + y22 * j22


@jit(inline="always")
def _closed_form_tile_d3(qa, qb, coef, swap, count, w):
    """``w = det(X_tt) Y + (Y_tt adj(X_tt)) X`` per member (the order of ``_closed_form_d3``)
    into the tile ``w`` ``(18, JOIN_PAD_D3)``."""
    for t in range(count):
        s = swap[t]
        dx = coef[0, t]
        p00, p01, p02 = coef[1, t], coef[2, t], coef[3, t]
        p10, p11, p12 = coef[4, t], coef[5, t], coef[6, t]
        p20, p21, p22 = coef[7, t], coef[8, t], coef[9, t]
        for k in range(6):
            a0, a1, a2 = qa[k, t], qa[6 + k, t], qa[12 + k, t]
            b0, b1, b2 = qb[k, t], qb[6 + k, t], qb[12 + k, t]
            x0, x1, x2 = (b0 if s else a0), (b1 if s else a1), (b2 if s else a2)
            y0, y1, y2 = (a0 if s else b0), (a1 if s else b1), (a2 if s else b2)
            w[k, t] = dx * y0 + p00 * x0 + p01 * x1 + p02 * x2
            w[6 + k, t] = dx * y1 + p10 * x0 + p11 * x1 + p12 * x2
            w[12 + k, t] = dx * y2 + p20 * x0 + p21 * x1 + p22 * x2


@jit(inline="always")
def _orthonormalise_tile_d3(w, count, rank_tol, res, ok):
    """``join.orthonormalise_work`` per member of a tile.

    Parameters
    ----------
    w : (18, JOIN_PAD_D3) float64
        Rows of the members (see ``gather_soa_d3``).
    count : int
        Members in the tile.
    rank_tol : float
        Relative rank tolerance.
    res : (18, JOIN_PAD_D3) float64
        Output: the orthonormalised rows.
    ok : (JOIN_TILE_D3,) bool
        Output: the result of ``orthonormalise_work``.

    Notes
    -----
    The optional second projection sweep of rows 1 and 2 is always computed and selected
    (branch-free).  Where ``ok`` is False the rows in ``res`` differ from those of
    ``orthonormalise_work`` (which stops at the first dependent row): the caller redoes
    those members with ``join_pair_d3``.
    """
    tol2 = rank_tol * rank_tol
    for t in range(count):
        # row 0: one sweep (nothing to project out), nrm2 == before
        u0, u1, u2, u3, u4, u5 = w[0, t], w[1, t], w[2, t], w[3, t], w[4, t], w[5, t]
        nrm2 = _dot6(u0, u1, u2, u3, u4, u5, u0, u1, u2, u3, u4, u5)
        ok0 = (nrm2 > 0.0) & (nrm2 >= tol2 * nrm2)
        inv = 1.0 / math.sqrt(nrm2)
        u0, u1, u2, u3, u4, u5 = u0 * inv, u1 * inv, u2 * inv, u3 * inv, u4 * inv, u5 * inv
        # row 1
        v0, v1, v2, v3, v4, v5 = w[6, t], w[7, t], w[8, t], w[9, t], w[10, t], w[11, t]
        before = _dot6(v0, v1, v2, v3, v4, v5, v0, v1, v2, v3, v4, v5)
        d = _dot6(v0, v1, v2, v3, v4, v5, u0, u1, u2, u3, u4, u5)
        v0, v1, v2, v3, v4, v5 = _sub6(v0, v1, v2, v3, v4, v5, d, u0, u1, u2, u3, u4, u5)
        nrm1 = _dot6(v0, v1, v2, v3, v4, v5, v0, v1, v2, v3, v4, v5)
        d = _dot6(v0, v1, v2, v3, v4, v5, u0, u1, u2, u3, u4, u5)
        e0, e1, e2, e3, e4, e5 = _sub6(v0, v1, v2, v3, v4, v5, d, u0, u1, u2, u3, u4, u5)
        nrm2 = _dot6(e0, e1, e2, e3, e4, e5, e0, e1, e2, e3, e4, e5)
        v0, v1, v2, v3, v4, v5, ok1 = _finish_row(
            v0, v1, v2, v3, v4, v5, e0, e1, e2, e3, e4, e5, nrm1, nrm2, before, tol2
        )
        # row 2
        r0, r1, r2, r3, r4, r5 = w[12, t], w[13, t], w[14, t], w[15, t], w[16, t], w[17, t]
        before = _dot6(r0, r1, r2, r3, r4, r5, r0, r1, r2, r3, r4, r5)
        d = _dot6(r0, r1, r2, r3, r4, r5, u0, u1, u2, u3, u4, u5)
        r0, r1, r2, r3, r4, r5 = _sub6(r0, r1, r2, r3, r4, r5, d, u0, u1, u2, u3, u4, u5)
        d = _dot6(r0, r1, r2, r3, r4, r5, v0, v1, v2, v3, v4, v5)
        r0, r1, r2, r3, r4, r5 = _sub6(r0, r1, r2, r3, r4, r5, d, v0, v1, v2, v3, v4, v5)
        nrm1 = _dot6(r0, r1, r2, r3, r4, r5, r0, r1, r2, r3, r4, r5)
        d = _dot6(r0, r1, r2, r3, r4, r5, u0, u1, u2, u3, u4, u5)
        e0, e1, e2, e3, e4, e5 = _sub6(r0, r1, r2, r3, r4, r5, d, u0, u1, u2, u3, u4, u5)
        d = _dot6(e0, e1, e2, e3, e4, e5, v0, v1, v2, v3, v4, v5)
        e0, e1, e2, e3, e4, e5 = _sub6(e0, e1, e2, e3, e4, e5, d, v0, v1, v2, v3, v4, v5)
        nrm2 = _dot6(e0, e1, e2, e3, e4, e5, e0, e1, e2, e3, e4, e5)
        r0, r1, r2, r3, r4, r5, ok2 = _finish_row(
            r0, r1, r2, r3, r4, r5, e0, e1, e2, e3, e4, e5, nrm1, nrm2, before, tol2
        )
        res[0, t], res[1, t], res[2, t], res[3, t], res[4, t], res[5, t] = u0, u1, u2, u3, u4, u5
        res[6, t], res[7, t], res[8, t], res[9, t], res[10, t], res[11, t] = v0, v1, v2, v3, v4, v5
        res[12, t], res[13, t], res[14, t] = r0, r1, r2
        res[15, t], res[16, t], res[17, t] = r3, r4, r5
        ok[t] = ok0 & ok1 & ok2


@jit(inline="always")
def store_tile_d3(res, ok, degenerate, count, out, status, first, pb, ahead, count_ahead):
    """Rows ``res`` ``(18, JOIN_PAD_D3)`` of members ``first .. first+count-1`` into ``out``
    and their statuses (before ``fix_up_tile_d3``); prefetches the second parents
    ``pb[ahead[1, :count_ahead]]`` of the next tile."""
    for t in range(count):
        i = first + t
        for a in range(3):
            for k in range(6):
                out[i, a, k] = res[6 * a + k, t]
        lost = STATUS_OK if ok[t] else STATUS_RANK_LOST
        status[i] = STATUS_BOTH_DEGENERATE if degenerate[t] else lost
        if t < count_ahead:
            m = ahead[1, t]
            prefetch_row(pb, m, 0)
            prefetch_row(pb, m, 64)
            prefetch_row(pb, m, 128)
            prefetch_row(pb, m, 143)


@jit(inline="always")
def join_tile_d3(qa, qb, count, tangential, degenerate_tol, rank_tol, coef, swap, degenerate,
                 w, res, ok):  # fmt: skip
    """The tile-wise join of gathered parents ``qa``, ``qb``: rows in ``res``, and per member
    ``ok`` (rank kept) and ``degenerate`` (both blocks); ``coef``, ``swap``, ``w`` scratch."""
    _coefficients_tile_d3(qa, qb, count, tangential, degenerate_tol, coef, swap, degenerate)
    _closed_form_tile_d3(qa, qb, coef, swap, count, w)
    _orthonormalise_tile_d3(w, count, rank_tol, res, ok)


@jit(inline="always")
def fix_up_tile_d3(pa, pb, parents, count, first, out, status, tangential, degenerate_tol,
                   rank_tol, work):  # fmt: skip
    """Zero the rows of doubly degenerate members and redo the rank-lost ones with
    ``join.join_pair_d3`` (whose rows then stay as ``orthonormalise_work`` leaves them)."""
    for t in range(count):
        i = first + t
        if status[i] == STATUS_BOTH_DEGENERATE:
            for a in range(3):
                for k in range(6):
                    out[i, a, k] = 0.0
        elif status[i] == STATUS_RANK_LOST:
            status[i] = join_pair_d3(
                pa, parents[0, t], pb, parents[1, t], tangential, out, i,
                degenerate_tol, rank_tol, work,
            )  # fmt: skip


@jit
def join_chunk_d3(pa, pb, drawn, key, lo, hi, tangential, degenerate_tol, rank_tol, out, status):
    """Members ``lo .. hi-1`` of a batch of d = 3 joins, tile by tile: rows into ``out``,
    statuses into ``status`` (one chunk of ``join_pairs_d3`` or of a pool generation).

    Parameters
    ----------
    pa, pb : (N, 3, 6) float64
        Where the first and the second parents are (the population twice in the pool).
    drawn : bool
        True: member ``i`` joins ``pa[draw_index(key, i, 0, N)]`` and
        ``pb[draw_index(key, i, 1, N)]`` (a pool generation; the next tile's parents are
        prefetched); False: it joins ``pa[i]`` and ``pb[i]``.  The callers pass a constant:
        numba then compiles one specialisation per value, each without the branches on it (a
        runtime flag, one compilation, cost the joins 10-20 % of their time).
    key : uint64
        Generation key of the pair draw (unused when ``drawn`` is False).
    lo, hi : int
        The chunk's members.
    tangential : (6, 3) float64
        Tangential basis of the joining normal.
    degenerate_tol, rank_tol : float
        As in ``join.join_pair_d3``.
    out : (N, 3, 6) float64
        Output rows (zero where both blocks are degenerate).
    status : (N,) int8
        Output statuses.

    Notes
    -----
    A plain function called by the parallel kernels, not inlined into their ``prange`` body:
    there numba's parfor passes took about 40 s to compile the tile code, per kernel
    (measured); the plain pipeline takes about a third of that.  The scratch tiles stay local
    to this function, so LLVM knows they alias nothing and the member loops still vectorise
    (a separately compiled tile join taking them as arguments ran 2x slower).
    """
    n = pa.shape[0]
    work = join_work()
    parents = np.empty((2, JOIN_TILE_D3), dtype=np.int64)
    ahead = np.empty((2, JOIN_TILE_D3), dtype=np.int64)
    qa = np.empty((18, JOIN_PAD_D3))
    qb = np.empty((18, JOIN_PAD_D3))
    coef = np.empty((10, JOIN_PAD_D3))
    w = np.empty((18, JOIN_PAD_D3))
    res = np.empty((18, JOIN_PAD_D3))
    swap = np.empty(JOIN_TILE_D3, dtype=np.bool_)
    degenerate = np.empty(JOIN_TILE_D3, dtype=np.bool_)
    ok = np.empty(JOIN_TILE_D3, dtype=np.bool_)
    if drawn:
        parents_tile(key, lo, min(JOIN_TILE_D3, hi - lo), n, ahead)
    for start in range(lo, hi, JOIN_TILE_D3):
        count = min(JOIN_TILE_D3, hi - start)
        count_ahead = 0
        if drawn:
            parents, ahead = ahead, parents
            # the next tile's parents: drawn now, prefetched while this tile is joined
            after = start + JOIN_TILE_D3
            count_ahead = max(0, min(JOIN_TILE_D3, hi - after))
            parents_tile(key, after, count_ahead, n, ahead)
        else:
            for t in range(count):
                parents[0, t] = start + t
                parents[1, t] = start + t
        gather_soa_d3(pa, pb, parents, count, qa, qb, ahead, count_ahead)
        join_tile_d3(
            qa, qb, count, tangential, degenerate_tol, rank_tol, coef, swap, degenerate, w,
            res, ok,
        )  # fmt: skip
        store_tile_d3(res, ok, degenerate, count, out, status, start, pb, ahead, count_ahead)
        fix_up_tile_d3(
            pa, pb, parents, count, start, out, status, tangential, degenerate_tol, rank_tol,
            work,
        )  # fmt: skip


@jit(parallel=True)
def join_pairs_d3(a, b, tangential, out, status, degenerate_tol, rank_tol):
    """Join ``a[i]`` with ``b[i]`` for a batch of canonical d = 3 blocks ``(N, 3, 6)``
    (``combine`` and the lattice mode): the tile-wise join of ``pool_step_d3`` on consecutive
    pairs, bit-identical per member to ``join.join_batch_d3``."""
    n = a.shape[0]
    for c in numba.prange(N_CHUNKS):
        join_chunk_d3(
            a, b, False, np.uint64(0), c * n // N_CHUNKS, (c + 1) * n // N_CHUNKS, tangential,
            degenerate_tol, rank_tol, out, status,
        )  # fmt: skip
