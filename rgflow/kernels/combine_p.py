"""``rgflow.combine`` on full ``p`` arrays in one compiled pass, tile by tile.

Each chunk of pairs is processed in tiles of ``TILE`` consecutive pairs.  Per member, read
straight from its row of the flat ``p`` arrays: the input checks of ``convert.check_p`` (a fast
test that proves the result CODE_OK, the exact check otherwise) and the Mandel rows
(``convert.p_to_rows_*``), stored into structure-of-arrays tiles (entry ``e`` of member ``t``
in ``buf[e, t]``).  Per tile, as loops over the members that vectorise: the canonical gauge
(``join.canonicalise_row_d2`` / ``join.orthonormalise_work``, in d = 3 by
``tiles._orthonormalise_tile_d3``), the closed-form join (``join.join_pair_d2`` /
``tiles.join_tile_d3``) and the Mandel scaling of the composite; then the full composite
tensors (``convert.rows_to_p_*``), member by member.  Every member gets the same arithmetic in
the same order as in the separate passes, so the result is bit-identical to them.  Each full
tensor is read once and the composite written once: the memory traffic of reading two and
writing one ``p`` array.

A pair whose check fails, or that leaves the closed form, gets a nonzero code and is finished
(or reported) by the caller; its row of ``out`` is then undefined.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.convert import (
    CODE_OK,
    PAIRS3,
    SQRT2,
    check_member,
)
from rgflow.kernels.tiles import _orthonormalise_tile_d3, join_tile_d3, prefetch_row

CODE_RANK = 5  # the rows of an input are zero or dependent (canonical_rows would raise)
CODE_SPECIAL = 6  # the pair leaves the closed form (both degenerate, or rank lost)
N_CHUNKS = 256  # fixed work split: results never depend on the thread count

# Members per tile (the tiles of rows and scratch stay in L1); the padding keeps the row
# stride of the tiles off a power of two.
TILE = 32
TILE_PAD = TILE + 8


# Mandel weight of d = 3 row entry 6 a + r: off-diagonal components carry sqrt 2
OFFDIAG3 = np.array([PAIRS3[r, 0] != PAIRS3[r, 1] for a in range(3) for r in range(6)])


# ------------------------------------------------------------------------------- the checks
# The check of a member is read straight from its row of ``p`` (no transpose): a fast test,
# straight-line code over groups of entries, that proves ``check_member`` would return
# CODE_OK; members it cannot prove (invalid inputs, in practice) get the exact check.
#
# Fast test, per member: the anti sums |p_abkl + p_bakl| (a <= b) cover every entry, so their
# sum is finite iff every entry is finite and no sum overflows; L = max |p_abkl| (a < b) is a
# lower bound of max |p|.  If the sum is finite, L > 0 and every anti and sym value is at most
# tol * L (<= tol * max |p|), check_member finds nothing: CODE_OK.  Two sets of accumulators
# halve the dependency chains of the maxima and the sum.


@jit
def _max(a, m):
    return a if a > m else m


@jit
def _g4(x1, x2, x3, x4, am, su, sm, lm):
    # (a,b,k,l), (b,a,k,l), (a,b,l,k), (b,a,l,k) with a < b, k < l
    a1 = abs(x1 + x2)
    a2 = abs(x3 + x4)
    am = _max(_max(a1, a2), am)
    su += a1 + a2
    sm = _max(_max(abs(x1 - x3), abs(x2 - x4)), sm)
    lm = _max(_max(abs(x1), abs(x3)), lm)
    return am, su, sm, lm


@jit
def _g2(x1, x2, am, su, sm, lm):
    # (a,b,k,k), (b,a,k,k) with a < b
    a1 = abs(x1 + x2)
    am = _max(a1, am)
    su += a1
    lm = _max(abs(x1), lm)
    return am, su, sm, lm


@jit
def _gd2(x1, x3, am, su, sm, lm):
    # (a,a,k,l), (a,a,l,k) with k < l
    a1 = abs(x1 + x1)
    a2 = abs(x3 + x3)
    am = _max(_max(a1, a2), am)
    su += a1 + a2
    sm = _max(abs(x1 - x3), sm)
    return am, su, sm, lm


@jit
def _gd1(x1, am, su, sm, lm):
    # (a,a,k,k)
    a1 = abs(x1 + x1)
    am = _max(a1, am)
    su += a1
    return am, su, sm, lm


@jit
def _fast_ok(tol, am, su, sm, lm, bm, sv, tm, mm):
    am = _max(bm, am)
    sm = _max(tm, sm)
    lm = _max(mm, lm)
    limit = tol * lm
    return (su + sv < np.inf) & (lm > 0.0) & (am <= limit) & (sm <= limit)


@jit
def _fast_check_d2(p, i, tol):
    """True if ``check_member`` of row ``i`` of flat ``p`` ``(N, 16)`` is surely CODE_OK."""
    am = su = sm = lm = bm = sv = tm = mm = 0.0
    am, su, sm, lm = _gd1(p[i, 0], am, su, sm, lm)
    am, su, sm, lm = _gd2(p[i, 1], p[i, 2], am, su, sm, lm)
    am, su, sm, lm = _gd1(p[i, 3], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 4], p[i, 8], am, su, sm, lm)
    bm, sv, tm, mm = _g4(p[i, 5], p[i, 9], p[i, 6], p[i, 10], bm, sv, tm, mm)
    bm, sv, tm, mm = _g2(p[i, 7], p[i, 11], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 12], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 13], p[i, 14], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 15], bm, sv, tm, mm)
    return _fast_ok(tol, am, su, sm, lm, bm, sv, tm, mm)


@jit
def _fast_check_d3(p, i, tol):
    """True if ``check_member`` of row ``i`` of flat ``p`` ``(N, 81)`` is surely CODE_OK."""
    am = su = sm = lm = bm = sv = tm = mm = 0.0
    am, su, sm, lm = _gd1(p[i, 0], am, su, sm, lm)
    am, su, sm, lm = _gd2(p[i, 1], p[i, 3], am, su, sm, lm)
    am, su, sm, lm = _gd2(p[i, 2], p[i, 6], am, su, sm, lm)
    am, su, sm, lm = _gd1(p[i, 4], am, su, sm, lm)
    am, su, sm, lm = _gd2(p[i, 5], p[i, 7], am, su, sm, lm)
    am, su, sm, lm = _gd1(p[i, 8], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 9], p[i, 27], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 10], p[i, 28], p[i, 12], p[i, 30], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 11], p[i, 29], p[i, 15], p[i, 33], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 13], p[i, 31], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 14], p[i, 32], p[i, 16], p[i, 34], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 17], p[i, 35], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 18], p[i, 54], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 19], p[i, 55], p[i, 21], p[i, 57], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 20], p[i, 56], p[i, 24], p[i, 60], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 22], p[i, 58], am, su, sm, lm)
    am, su, sm, lm = _g4(p[i, 23], p[i, 59], p[i, 25], p[i, 61], am, su, sm, lm)
    am, su, sm, lm = _g2(p[i, 26], p[i, 62], am, su, sm, lm)
    bm, sv, tm, mm = _gd1(p[i, 36], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 37], p[i, 39], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 38], p[i, 42], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 40], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 41], p[i, 43], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 44], bm, sv, tm, mm)
    bm, sv, tm, mm = _g2(p[i, 45], p[i, 63], bm, sv, tm, mm)
    bm, sv, tm, mm = _g4(p[i, 46], p[i, 64], p[i, 48], p[i, 66], bm, sv, tm, mm)
    bm, sv, tm, mm = _g4(p[i, 47], p[i, 65], p[i, 51], p[i, 69], bm, sv, tm, mm)
    bm, sv, tm, mm = _g2(p[i, 49], p[i, 67], bm, sv, tm, mm)
    bm, sv, tm, mm = _g4(p[i, 50], p[i, 68], p[i, 52], p[i, 70], bm, sv, tm, mm)
    bm, sv, tm, mm = _g2(p[i, 53], p[i, 71], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 72], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 73], p[i, 75], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 74], p[i, 78], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 76], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd2(p[i, 77], p[i, 79], bm, sv, tm, mm)
    bm, sv, tm, mm = _gd1(p[i, 80], bm, sv, tm, mm)
    return _fast_ok(tol, am, su, sm, lm, bm, sv, tm, mm)


@jit
def _check_exact(p, i, d, tol):
    """``convert.check_member`` of row ``i`` of flat ``p`` ``(N, d**4)``: its codes, by calling
    it on the full-tensor view (compiled once here, not inlined at every call site)."""
    return check_member(p.reshape((p.shape[0], d, d, d, d)), i, tol)


@jit(inline="always")
def _put9(out, i, base, x0, x1, x2, x3, x4, x5):
    # entries (k, l) of one (i, j) of the composite from its Mandel-scaled row: kl order
    # 00 01 02 10 11 12 20 21 22 is Mandel 0 5 4 5 1 3 4 3 2 (PAIRS3); straight-line stores
    out[i, base] = x0
    out[i, base + 1] = x5
    out[i, base + 2] = x4
    out[i, base + 3] = x5
    out[i, base + 4] = x1
    out[i, base + 5] = x3
    out[i, base + 6] = x4
    out[i, base + 7] = x3
    out[i, base + 8] = x2


@jit(inline="always")
def _store_tile_d3(vals, count, start, out):
    """Composite ``p_ijkl = eps_ija q_akl`` of each member (``convert.rows_to_p_d3``) from
    the Mandel-scaled rows ``vals`` ``(18, .)``; each composite written once, in order."""
    for t in range(count):
        i = start + t
        # plane a = 0: (1, 2); a = 1: (2, 0); a = 2: (0, 1) (ROW_PLANE3)
        a0, a1, a2 = vals[0, t], vals[1, t], vals[2, t]
        a3, a4, a5 = vals[3, t], vals[4, t], vals[5, t]
        b0, b1, b2 = vals[6, t], vals[7, t], vals[8, t]
        b3, b4, b5 = vals[9, t], vals[10, t], vals[11, t]
        c0, c1, c2 = vals[12, t], vals[13, t], vals[14, t]
        c3, c4, c5 = vals[15, t], vals[16, t], vals[17, t]
        _put9(out, i, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (0, 0)
        _put9(out, i, 9, c0, c1, c2, c3, c4, c5)  # (0, 1)
        _put9(out, i, 18, -b0, -b1, -b2, -b3, -b4, -b5)  # (0, 2)
        _put9(out, i, 27, -c0, -c1, -c2, -c3, -c4, -c5)  # (1, 0)
        _put9(out, i, 36, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (1, 1)
        _put9(out, i, 45, a0, a1, a2, a3, a4, a5)  # (1, 2)
        _put9(out, i, 54, b0, b1, b2, b3, b4, b5)  # (2, 0)
        _put9(out, i, 63, -a0, -a1, -a2, -a3, -a4, -a5)  # (2, 1)
        _put9(out, i, 72, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (2, 2)


@jit(inline="always")
def _store_tile_d2(vals, count, start, out):
    """Composite ``p_ijkl = eps_ij q_kl`` of each member (``convert.rows_to_p_d2``) from the
    Mandel-scaled row ``vals`` ``(3, .)``; each composite written once, in order."""
    for t in range(count):
        i = start + t
        x0, x1, x2 = vals[0, t], vals[1, t], vals[2, t]
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
        out[i, 3] = 0.0
        out[i, 4] = x0
        out[i, 5] = x2
        out[i, 6] = x2
        out[i, 7] = x1
        out[i, 8] = -x0
        out[i, 9] = -x2
        out[i, 10] = -x2
        out[i, 11] = -x1
        out[i, 12] = 0.0
        out[i, 13] = 0.0
        out[i, 14] = 0.0
        out[i, 15] = 0.0


# ------------------------------------------------------------------------------------ d = 2
@jit(inline="always")
def _rows_d2(p, i, q, t):
    """Mandel row ``q = p_01`` (``convert.p_to_rows_d2``) of row ``i`` of flat ``p`` into
    ``q[:, t]``: entries (0, 1, 0, 0), (0, 1, 1, 1), (0, 1, 0, 1)."""
    q[0, t] = 1.0 * p[i, 4]
    q[1, t] = 1.0 * p[i, 7]
    q[2, t] = SQRT2 * p[i, 5]


@jit(inline="always")
def _canonicalise_tile_d2(q, count, ok):
    """``join.canonicalise_row_d2`` of each member (rows where ``ok`` is False are garbage)."""
    for t in range(count):
        r0 = q[0, t]
        r1 = q[1, t]
        r2 = q[2, t]
        nrm2 = r0 * r0 + r1 * r1 + r2 * r2
        big = r0
        big = r1 if abs(r1) > abs(big) else big
        big = r2 if abs(r2) > abs(big) else big
        scale = math.copysign(1.0 / math.sqrt(nrm2), big)
        q[0, t] = r0 * scale
        q[1, t] = r1 * scale
        q[2, t] = r2 * scale
        ok[t] = nrm2 > 0.0


@jit(inline="always")
def _join_tile_d2(qa, qb, count, tangential, degenerate_tol, res, degenerate):
    """The closed form of ``join.join_pair_d2`` before its final gauge, into ``res``."""
    c0 = tangential[0]
    c1 = tangential[1]
    c2 = tangential[2]
    for t in range(count):
        a0, a1, a2 = qa[0, t], qa[1, t], qa[2, t]
        b0, b1, b2 = qb[0, t], qb[1, t], qb[2, t]
        a_tt = a0 * c0 + a1 * c1 + a2 * c2
        b_tt = b0 * c0 + b1 * c1 + b2 * c2
        degenerate[t] = (abs(a_tt) < degenerate_tol) & (abs(b_tt) < degenerate_tol)
        res[0, t] = b_tt * a0 + a_tt * b0
        res[1, t] = b_tt * a1 + a_tt * b1
        res[2, t] = b_tt * a2 + a_tt * b2


@jit(parallel=True)
def combine_p_d2(p1, p2, tangential, degenerate_tol, symmetry_tol, out, codes):
    """``out[i]`` = composite ``p`` of ``p1[i]``, ``p2[i]`` (flat ``(N, 16)``); ``codes[i]``."""
    n = p1.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        lo = chunk * n // N_CHUNKS
        hi = (chunk + 1) * n // N_CHUNKS
        qa = np.empty((3, TILE_PAD))
        qb = np.empty((3, TILE_PAD))
        vals = np.empty((3, TILE_PAD))
        code1 = np.empty(TILE, dtype=np.int8)
        code2 = np.empty(TILE, dtype=np.int8)
        ok1 = np.empty(TILE, dtype=np.bool_)
        ok2 = np.empty(TILE, dtype=np.bool_)
        ok = np.empty(TILE, dtype=np.bool_)
        degenerate = np.empty(TILE, dtype=np.bool_)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                i = start + t
                sure = _fast_check_d2(p1, i, symmetry_tol)
                code1[t] = CODE_OK if sure else _check_exact(p1, i, 2, symmetry_tol)
                sure = _fast_check_d2(p2, i, symmetry_tol)
                code2[t] = CODE_OK if sure else _check_exact(p2, i, 2, symmetry_tol)
                _rows_d2(p1, i, qa, t)
                _rows_d2(p2, i, qb, t)
                if i + TILE < n:
                    # the members of the next tile (a prefetch is only a hint, never faults)
                    prefetch_row(p1, i + TILE, 0)
                    prefetch_row(p1, i + TILE, 64)
                    prefetch_row(p2, i + TILE, 0)
                    prefetch_row(p2, i + TILE, 64)
            _canonicalise_tile_d2(qa, count, ok1)
            _canonicalise_tile_d2(qb, count, ok2)
            _join_tile_d2(qa, qb, count, tangential, degenerate_tol, vals, degenerate)
            _canonicalise_tile_d2(vals, count, ok)
            for t in range(count):
                # composite entries: q_00, q_11, q_01 / sqrt2 (rows_to_p_d2)
                vals[2, t] = vals[2, t] / SQRT2
                c = code1[t] if code1[t] != CODE_OK else code2[t]
                if c == CODE_OK and not (ok1[t] and ok2[t]):
                    c = CODE_RANK
                if c == CODE_OK and (degenerate[t] or not ok[t]):
                    c = CODE_SPECIAL
                codes[start + t] = c
            _store_tile_d2(vals, count, start, out)


# ------------------------------------------------------------------------------------ d = 3
@jit(inline="always")
def _rows_d3(p, i, q, t):
    """Mandel rows ``q_a = 1/2 eps_ija p_ij`` (``convert.p_to_rows_d3``) of row ``i`` of flat
    ``p`` into ``q[:, t]``: ``w 1/2 (p_uvkl - p_vukl)``, written out (a loop over
    the rows vectorises into gathers and scatters)."""
    q[0, t] = 0.5 * (p[i, 45] - p[i, 63])
    q[1, t] = 0.5 * (p[i, 49] - p[i, 67])
    q[2, t] = 0.5 * (p[i, 53] - p[i, 71])
    q[3, t] = SQRT2 * 0.5 * (p[i, 50] - p[i, 68])
    q[4, t] = SQRT2 * 0.5 * (p[i, 47] - p[i, 65])
    q[5, t] = SQRT2 * 0.5 * (p[i, 46] - p[i, 64])
    q[6, t] = 0.5 * (p[i, 54] - p[i, 18])
    q[7, t] = 0.5 * (p[i, 58] - p[i, 22])
    q[8, t] = 0.5 * (p[i, 62] - p[i, 26])
    q[9, t] = SQRT2 * 0.5 * (p[i, 59] - p[i, 23])
    q[10, t] = SQRT2 * 0.5 * (p[i, 56] - p[i, 20])
    q[11, t] = SQRT2 * 0.5 * (p[i, 55] - p[i, 19])
    q[12, t] = 0.5 * (p[i, 9] - p[i, 27])
    q[13, t] = 0.5 * (p[i, 13] - p[i, 31])
    q[14, t] = 0.5 * (p[i, 17] - p[i, 35])
    q[15, t] = SQRT2 * 0.5 * (p[i, 14] - p[i, 32])
    q[16, t] = SQRT2 * 0.5 * (p[i, 11] - p[i, 29])
    q[17, t] = SQRT2 * 0.5 * (p[i, 10] - p[i, 28])


@jit(parallel=True)
def combine_p_d3(p1, p2, tangential, degenerate_tol, rank_tol, symmetry_tol, out, codes):
    """``out[i]`` = composite ``p`` of ``p1[i]``, ``p2[i]`` (flat ``(N, 81)``); ``codes[i]``."""
    n = p1.shape[0]
    for chunk in numba.prange(N_CHUNKS):
        lo = chunk * n // N_CHUNKS
        hi = (chunk + 1) * n // N_CHUNKS
        raw1 = np.empty((18, TILE_PAD))
        raw2 = np.empty((18, TILE_PAD))
        qa = np.empty((18, TILE_PAD))
        qb = np.empty((18, TILE_PAD))
        coef = np.empty((10, TILE_PAD))
        w = np.empty((18, TILE_PAD))
        vals = np.empty((18, TILE_PAD))
        code1 = np.empty(TILE, dtype=np.int8)
        code2 = np.empty(TILE, dtype=np.int8)
        ok1 = np.empty(TILE, dtype=np.bool_)
        ok2 = np.empty(TILE, dtype=np.bool_)
        ok = np.empty(TILE, dtype=np.bool_)
        swap = np.empty(TILE, dtype=np.bool_)
        degenerate = np.empty(TILE, dtype=np.bool_)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                i = start + t
                sure = _fast_check_d3(p1, i, symmetry_tol)
                code1[t] = CODE_OK if sure else _check_exact(p1, i, 3, symmetry_tol)
                sure = _fast_check_d3(p2, i, symmetry_tol)
                code2[t] = CODE_OK if sure else _check_exact(p2, i, 3, symmetry_tol)
                _rows_d3(p1, i, raw1, t)
                _rows_d3(p2, i, raw2, t)
                if i + TILE < n:
                    # the members of the next tile: 648 bytes span at most 11 cache lines
                    # (a prefetch is only a hint, never faults)
                    for off in range(0, 648, 64):
                        prefetch_row(p1, i + TILE, off)
                        prefetch_row(p2, i + TILE, off)
                    prefetch_row(p1, i + TILE, 647)
                    prefetch_row(p2, i + TILE, 647)
            _orthonormalise_tile_d3(raw1, count, rank_tol, qa, ok1)
            _orthonormalise_tile_d3(raw2, count, rank_tol, qb, ok2)
            join_tile_d3(
                qa, qb, count, tangential, degenerate_tol, rank_tol, coef, swap, degenerate, w,
                vals, ok,
            )  # fmt: skip
            for j in range(18):
                if OFFDIAG3[j]:
                    # composite entries: q_akl, off-diagonal kl / sqrt2 (rows_to_p_d3)
                    for t in range(count):
                        vals[j, t] = vals[j, t] / SQRT2
            for t in range(count):
                c = code1[t] if code1[t] != CODE_OK else code2[t]
                if c == CODE_OK and not (ok1[t] and ok2[t]):
                    c = CODE_RANK
                if c == CODE_OK and (degenerate[t] or not ok[t]):
                    c = CODE_SPECIAL
                codes[start + t] = c
            _store_tile_d3(vals, count, start, out)
