"""Per-member physics observables of a population, compiled: the values whose quantiles the
per-generation statistics report (``rgflow.statistics``), and the columns whose medians are
its reference points.

Per member, ``N_VALUES`` non-negative doubles (``vals[:, t]`` of a tile of ``TILE`` members):

=====  ======================================================================================
value  observable
=====  ======================================================================================
0, 1   ``chi = |P_q (I / sqrt d)|^2`` and ``1 - chi``, each a sum of squares (``1 - chi`` is
       computed without cancellation, so both are accurate near either invariant set)
2, 3   ``t = d^2 / (2c) = |Q (I - P_med)|^2 / c`` and ``1 - t = |Q P_med|^2 / c``, ``d`` the
       projector distance to the population's median constraint ``P_med``
4      squared distance ``|X - X_med|^2`` in the chart ``Q_tt = I`` of the own normal (inf if
       ``Q_tt`` is singular)
5      the same in the chart of the next normal
=====  ======================================================================================

The order-preserving integer keys of these values, their histograms and the exact selection
of their order statistics are in ``rgflow.kernels.statistics``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.join import _det_adj3

N_VALUES = 6  # chi, 1 - chi, t, 1 - t, s_own^2, s_next^2
#: Members per tile of the observable kernels (``vals`` has shape ``(N_VALUES, TILE)``).
TILE = 512
INV_SQRT2 = 1.0 / math.sqrt(2.0)
INV_SQRT3 = 1.0 / math.sqrt(3.0)


@jit(inline="always")
def observables_tile_d2(tile, count, median_row, charts, refs, vals):
    """Observable values of the unit d = 2 rows of a tile ``(3, TILE)``; hyperbolic count.

    ``charts`` ``(2, 3, 3)``: for the own and the next normal the tangential unit vector
    (column 0) and the complement basis (columns 1, 2); ``refs`` ``(2, 2)``: chart medians.
    """
    m0, m1, m2 = median_row[0], median_row[1], median_row[2]
    t00, t01, t02 = charts[0, 0, 0], charts[0, 1, 0], charts[0, 2, 0]
    u00, u01, u02 = charts[0, 0, 1], charts[0, 1, 1], charts[0, 2, 1]
    v00, v01, v02 = charts[0, 0, 2], charts[0, 1, 2], charts[0, 2, 2]
    t10, t11, t12 = charts[1, 0, 0], charts[1, 1, 0], charts[1, 2, 0]
    u10, u11, u12 = charts[1, 0, 1], charts[1, 1, 1], charts[1, 2, 1]
    v10, v11, v12 = charts[1, 0, 2], charts[1, 1, 2], charts[1, 2, 2]
    x0, y0, x1, y1 = refs[0, 0], refs[0, 1], refs[1, 0], refs[1, 1]
    hyperbolic = 0
    for t in range(count):
        r0 = tile[0, t]
        r1 = tile[1, t]
        r2 = tile[2, t]
        iso = (r0 + r1) * INV_SQRT2
        dev = (r0 - r1) * INV_SQRT2
        vals[0, t] = iso * iso
        vals[1, t] = dev * dev + r2 * r2
        ov = r0 * m0 + r1 * m1 + r2 * m2
        d0 = r0 - ov * m0
        d1 = r1 - ov * m1
        d2 = r2 - ov * m2
        vals[2, t] = d0 * d0 + d1 * d1 + d2 * d2
        vals[3, t] = ov * ov
        tt0 = r0 * t00 + r1 * t01 + r2 * t02
        inv0 = 1.0 / tt0
        e0 = (r0 * u00 + r1 * u01 + r2 * u02) * inv0 - x0
        f0 = (r0 * v00 + r1 * v01 + r2 * v02) * inv0 - y0
        vals[4, t] = math.inf if tt0 == 0.0 else e0 * e0 + f0 * f0
        tt1 = r0 * t10 + r1 * t11 + r2 * t12
        inv1 = 1.0 / tt1
        e1 = (r0 * u10 + r1 * u11 + r2 * u12) * inv1 - x1
        f1 = (r0 * v10 + r1 * v11 + r2 * v12) * inv1 - y1
        vals[5, t] = math.inf if tt1 == 0.0 else e1 * e1 + f1 * f1
        hyperbolic += r0 * r1 - 0.5 * r2 * r2 < 0.0
    return hyperbolic


@jit(inline="always")
def chart_d3(rows, i, tangential, complement, x, scratch):
    """Chart coordinates ``X = (Q T)^{-1} (Q N)`` (3 x 3) of block ``rows[i]``; False if
    singular.  (Array and index, not a row view: views in a hot loop cost more than the
    arithmetic.)"""
    t = scratch[0]
    adj = scratch[1]
    for a in range(3):
        for b in range(3):
            s = 0.0
            u = 0.0
            for k in range(6):
                s += rows[i, a, k] * tangential[k, b]
                u += rows[i, a, k] * complement[k, b]
            t[a, b] = s
            scratch[2, a, b] = u
    det = _det_adj3(t, adj)
    if det == 0.0:
        return False
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(3):
                s += adj[a, k] * scratch[2, k, b]
            x[a, b] = s / det
    return True


# Row length of the d = 3 scratch tiles: a row stride of TILE doubles (4 kB) would put all
# 18 rows into the same L1 cache set (measured: the transposition 7x slower).
_TILE_PAD = TILE + 8


@jit(inline="always")
def _member_tile_d3(rows, first, count, q):
    """Structure of arrays ``q`` ``(18, _TILE_PAD)``: entry ``(a, k)`` of block ``rows[first + t]``
    in ``q[6 a + k, t]``, so that the loops over the members below vectorise."""
    for t in range(count):
        i = first + t
        for a in range(3):
            for k in range(6):
                q[6 * a + k, t] = rows[i, a, k]


@jit(inline="always")
def _median_tile_d3(q, count, median_basis, vals):
    """``vals[0:4, :count]`` (``chi``, ``1 - chi``, ``t``, ``1 - t``) of the member tile ``q``."""
    for t in range(count):
        ov0 = (q[0, t] + q[1, t] + q[2, t]) * INV_SQRT3
        ov1 = (q[6, t] + q[7, t] + q[8, t]) * INV_SQRT3
        ov2 = (q[12, t] + q[13, t] + q[14, t]) * INV_SQRT3
        vals[0, t] = ov0 * ov0 + ov1 * ov1 + ov2 * ov2
        omc = 0.0
        for k in range(6):
            r = (INV_SQRT3 if k < 3 else 0.0) - ov0 * q[k, t] - ov1 * q[6 + k, t]
            r -= ov2 * q[12 + k, t]
            omc += r * r
        vals[1, t] = omc
        # projection onto the median constraint and its residual, both as sums of squares
        overlap = 0.0
        far = 0.0
        for a in range(3):
            p0 = 0.0
            p1 = 0.0
            p2 = 0.0
            for k in range(6):
                x = q[6 * a + k, t]
                p0 += x * median_basis[k, 0]
                p1 += x * median_basis[k, 1]
                p2 += x * median_basis[k, 2]
            overlap += p0 * p0
            overlap += p1 * p1
            overlap += p2 * p2
            for k in range(6):
                s = q[6 * a + k, t] - p0 * median_basis[k, 0] - p1 * median_basis[k, 1]
                s -= p2 * median_basis[k, 2]
                far += s * s
        vals[2, t] = far / 3.0
        vals[3, t] = overlap / 3.0


@jit(inline="always")
def _chart_basis_tile_d3(q, count, tangential, complement, out):
    """Member tile ``q`` in the chart's basis ``[T N]``: ``out[6 a + j] = (Q [T N])_{a j}``
    (oblique normals: ``Q T`` and ``Q N`` become selections)."""
    for j in range(6):
        b = j % 3
        basis = tangential if j < 3 else complement
        c0 = basis[0, b]
        c1 = basis[1, b]
        c2 = basis[2, b]
        c3 = basis[3, b]
        c4 = basis[4, b]
        c5 = basis[5, b]
        for a in range(3):
            r = 6 * a
            for t in range(count):
                out[r + j, t] = (
                    q[r, t] * c0 + q[r + 1, t] * c1 + q[r + 2, t] * c2 + q[r + 3, t] * c3
                    + q[r + 4, t] * c4 + q[r + 5, t] * c5
                )  # fmt: skip


@jit(inline="always")
def _chart_tile_d3(q, count, ct0, ct1, ct2, st0, st1, st2, cn0, cn1, cn2, sn0, sn1, sn2, ref, out):
    """Squared chart distances ``out[:count]`` of the member tile ``q`` whose ``Q T``, ``Q N``
    select the components ``ct``, ``cn`` with signs ``st``, ``sn``; inf where ``det(Q T) = 0``.

    With ``Q T = T' S``, ``Q N = U' W`` (``S``, ``W`` the diagonal signs) the distance is
    ``|adj(T') U' - det(T') S X_ref W|^2 / det(T')^2``: the signs move onto the reference,
    and every rounded term only changes sign, so the result is that of ``Q T``, ``Q N``.
    """
    x00, x01, x02 = st0 * ref[0, 0] * sn0, st0 * ref[0, 1] * sn1, st0 * ref[0, 2] * sn2
    x10, x11, x12 = st1 * ref[1, 0] * sn0, st1 * ref[1, 1] * sn1, st1 * ref[1, 2] * sn2
    x20, x21, x22 = st2 * ref[2, 0] * sn0, st2 * ref[2, 1] * sn1, st2 * ref[2, 2] * sn2
    for t in range(count):
        t00, t01, t02 = q[ct0, t], q[ct1, t], q[ct2, t]
        t10, t11, t12 = q[6 + ct0, t], q[6 + ct1, t], q[6 + ct2, t]
        t20, t21, t22 = q[12 + ct0, t], q[12 + ct1, t], q[12 + ct2, t]
        u00, u01, u02 = q[cn0, t], q[cn1, t], q[cn2, t]
        u10, u11, u12 = q[6 + cn0, t], q[6 + cn1, t], q[6 + cn2, t]
        u20, u21, u22 = q[12 + cn0, t], q[12 + cn1, t], q[12 + cn2, t]
        # adjugate of T', written out
        a00 = t11 * t22 - t12 * t21
        a01 = t02 * t21 - t01 * t22
        a02 = t01 * t12 - t02 * t11
        a10 = t12 * t20 - t10 * t22
        a11 = t00 * t22 - t02 * t20
        a12 = t02 * t10 - t00 * t12
        a20 = t10 * t21 - t11 * t20
        a21 = t01 * t20 - t00 * t21
        a22 = t00 * t11 - t01 * t10
        det = t00 * a00 + t01 * a10 + t02 * a20
        y0 = a00 * u00 + a01 * u10 + a02 * u20 - det * x00
        y1 = a10 * u00 + a11 * u10 + a12 * u20 - det * x10
        y2 = a20 * u00 + a21 * u10 + a22 * u20 - det * x20
        acc = y0 * y0 + y1 * y1 + y2 * y2
        y0 = a00 * u01 + a01 * u11 + a02 * u21 - det * x01
        y1 = a10 * u01 + a11 * u11 + a12 * u21 - det * x11
        y2 = a20 * u01 + a21 * u11 + a22 * u21 - det * x21
        acc += y0 * y0 + y1 * y1 + y2 * y2
        y0 = a00 * u02 + a01 * u12 + a02 * u22 - det * x02
        y1 = a10 * u02 + a11 * u12 + a12 * u22 - det * x12
        y2 = a20 * u02 + a21 * u12 + a22 * u22 - det * x22
        acc += y0 * y0 + y1 * y1 + y2 * y2
        out[t] = math.inf if det == 0.0 else acc / (det * det)


@jit(inline="always")
def observables_tile_d3(
    rows, first, count, tangentials, complements, columns, refs, median_basis, vals
):  # fmt: skip
    """Observable values of the orthonormal d = 3 blocks ``rows[first : first + count]`` into
    ``vals[:, :count]``.

    Parameters
    ----------
    rows : (N, 3, 6) float64
        Orthonormal Mandel rows ``Q`` of the members.
    first, count : int
        The tile's members, ``count <= TILE``.
    tangentials, complements : (2, 6, 3) float64
        Bases ``T``, ``N`` of the own and the next chart.
    columns : (2, 2, 3) int64
        For an axis-aligned chart the Mandel component of each (signed unit) column of ``T``
        and ``N``, so that ``Q T`` and ``Q N`` are selections, else -1.
    refs : (2, 3, 3) float64
        Chart medians.
    median_basis : (6, 3) float64
        Orthonormal basis of the median constraint's row space.
    vals : (N_VALUES, TILE) float64
        Output: ``chi``, ``1 - chi``, ``t``, ``1 - t``, ``s_own^2``, ``s_next^2``.

    Notes
    -----
    One call per tile: a per-member call with array arguments costs more (reference counting)
    than the arithmetic.  The tile is first transposed to a structure of arrays so that every
    loop over its members vectorises; an oblique chart is applied by rotating the tile into
    the chart's basis ``[T N]``, after which both paths share the selection kernel.  The
    chart distance uses one division: ``|adj(Q T) (Q N) - det(Q T) X_ref|^2 / det^2``.
    """
    # Fresh scratch arrays: LLVM then knows that the loops' stores alias none of their loads
    # (with ``vals`` from the caller the loops may stay scalar); 4 kB row strides avoided.
    oblique = columns[0, 0, 0] < 0 or columns[1, 0, 0] < 0
    q = np.empty((18, _TILE_PAD))
    rotated = np.empty((18 if oblique else 0, _TILE_PAD))
    res = np.empty((N_VALUES, _TILE_PAD))
    _member_tile_d3(rows, first, count, q)
    _median_tile_d3(q, count, median_basis, res)
    for h in range(2):
        ct = columns[h, 0]
        cn = columns[h, 1]
        if ct[0] >= 0:
            _chart_tile_d3(
                q, count, ct[0], ct[1], ct[2], tangentials[h, ct[0], 0],
                tangentials[h, ct[1], 1], tangentials[h, ct[2], 2], cn[0], cn[1], cn[2],
                complements[h, cn[0], 0], complements[h, cn[1], 1], complements[h, cn[2], 2],
                refs[h], res[4 + h],
            )  # fmt: skip
        else:
            _chart_basis_tile_d3(q, count, tangentials[h], complements[h], rotated)
            _chart_tile_d3(
                rotated, count, 0, 1, 2, 1.0, 1.0, 1.0, 3, 4, 5, 1.0, 1.0, 1.0, refs[h],
                res[4 + h],
            )  # fmt: skip
    for v in range(N_VALUES):
        for t in range(count):
            vals[v, t] = res[v, t]


@jit(inline="always")
def _projector_row(rows, i, upper_k, upper_l, out, j0):
    """Upper-triangle entries of the projector ``Q^T Q`` of member ``i`` of orthonormal rows
    ``(N, c, m)`` into ``out[i, j0:]``."""
    for e in range(upper_k.shape[0]):
        k = upper_k[e]
        l_ = upper_l[e]
        s = 0.0
        for a in range(rows.shape[1]):
            s += rows[i, a, k] * rows[i, a, l_]
        out[i, j0 + e] = s


@jit
def reference_columns_d2(rows, upper_k, upper_l, charts):
    """Columns whose medians are the reference points of a d = 2 sample ``(s, 1, 3)``: the
    projector's upper triangle (6), then the chart coordinates ``(u, v) / t`` in both charts
    ``(2, 3, 3)`` (tangential, complement; inf where ``t = 0``)."""
    n = rows.shape[0]
    k = upper_k.shape[0]
    out = np.empty((n, k + 4))
    for i in range(n):
        _projector_row(rows, i, upper_k, upper_l, out, 0)
        for h in range(2):
            tt = 0.0
            for r in range(3):
                tt += rows[i, 0, r] * charts[h, r, 0]
            for b in range(2):
                u = 0.0
                for r in range(3):
                    u += rows[i, 0, r] * charts[h, r, 1 + b]
                out[i, k + 2 * h + b] = u / tt if tt != 0.0 else math.inf
    return out


@jit(inline="always")
def _chart_columns_tile_d3(q, count, tangential, complement, res):
    """Chart coordinates ``X = adj(Q T) (Q N) / det(Q T)`` of the member tile ``q`` into
    ``res[0:9, :count]`` (row-major entries of ``X``; all inf where ``det(Q T) = 0``).

    The arithmetic of ``chart_d3`` in the same order (products summed from 0.0 over all six
    components, the adjugate of ``join._det_adj3``), written per member on scalars so that
    the loop over the tile's members vectorises: the values are bit-identical.
    """
    for t in range(count):
        t00 = 0.0
        t01 = 0.0
        t02 = 0.0
        t10 = 0.0
        t11 = 0.0
        t12 = 0.0
        t20 = 0.0
        t21 = 0.0
        t22 = 0.0
        u00 = 0.0
        u01 = 0.0
        u02 = 0.0
        u10 = 0.0
        u11 = 0.0
        u12 = 0.0
        u20 = 0.0
        u21 = 0.0
        u22 = 0.0
        for k in range(6):
            r0 = q[k, t]
            r1 = q[6 + k, t]
            r2 = q[12 + k, t]
            b0 = tangential[k, 0]
            b1 = tangential[k, 1]
            b2 = tangential[k, 2]
            c0 = complement[k, 0]
            c1 = complement[k, 1]
            c2 = complement[k, 2]
            t00 += r0 * b0
            t01 += r0 * b1
            t02 += r0 * b2
            t10 += r1 * b0
            t11 += r1 * b1
            t12 += r1 * b2
            t20 += r2 * b0
            t21 += r2 * b1
            t22 += r2 * b2
            u00 += r0 * c0
            u01 += r0 * c1
            u02 += r0 * c2
            u10 += r1 * c0
            u11 += r1 * c1
            u12 += r1 * c2
            u20 += r2 * c0
            u21 += r2 * c1
            u22 += r2 * c2
        a00 = t11 * t22 - t12 * t21
        a01 = t02 * t21 - t01 * t22
        a02 = t01 * t12 - t02 * t11
        a10 = t12 * t20 - t10 * t22
        a11 = t00 * t22 - t02 * t20
        a12 = t02 * t10 - t00 * t12
        a20 = t10 * t21 - t11 * t20
        a21 = t01 * t20 - t00 * t21
        a22 = t00 * t11 - t01 * t10
        det = t00 * a00 + t01 * a10 + t02 * a20
        singular = det == 0.0
        res[0, t] = math.inf if singular else (((0.0 + a00 * u00) + a01 * u10) + a02 * u20) / det
        res[1, t] = math.inf if singular else (((0.0 + a00 * u01) + a01 * u11) + a02 * u21) / det
        res[2, t] = math.inf if singular else (((0.0 + a00 * u02) + a01 * u12) + a02 * u22) / det
        res[3, t] = math.inf if singular else (((0.0 + a10 * u00) + a11 * u10) + a12 * u20) / det
        res[4, t] = math.inf if singular else (((0.0 + a10 * u01) + a11 * u11) + a12 * u21) / det
        res[5, t] = math.inf if singular else (((0.0 + a10 * u02) + a11 * u12) + a12 * u22) / det
        res[6, t] = math.inf if singular else (((0.0 + a20 * u00) + a21 * u10) + a22 * u20) / det
        res[7, t] = math.inf if singular else (((0.0 + a20 * u01) + a21 * u11) + a22 * u21) / det
        res[8, t] = math.inf if singular else (((0.0 + a20 * u02) + a21 * u12) + a22 * u22) / det


@jit(parallel=True)
def reference_columns_d3(rows, upper_k, upper_l, tangentials, complements):
    """Columns whose medians are the reference points of a d = 3 sample ``(s, 3, 6)``: the
    projector's upper triangle (21), then the chart coordinates ``X`` (row-major, 9 per
    chart, all inf where ``Q_tt`` is singular) in both charts, members in parallel, tile by
    tile (``_chart_columns_tile_d3``: the values of ``chart_d3``)."""
    n = rows.shape[0]
    k = upper_k.shape[0]
    out = np.empty((n, k + 18))
    n_chunks = 8
    for c in numba.prange(n_chunks):
        q = np.empty((18, _TILE_PAD))
        res = np.empty((k + 18, _TILE_PAD))
        lo = c * n // n_chunks
        hi = (c + 1) * n // n_chunks
        for first in range(lo, hi, TILE):
            count = min(TILE, hi - first)
            _member_tile_d3(rows, first, count, q)
            for e in range(k):
                kk = upper_k[e]
                ll = upper_l[e]
                for t in range(count):  # the sum of _projector_row, in its order
                    res[e, t] = ((0.0 + q[kk, t] * q[ll, t]) + q[6 + kk, t] * q[6 + ll, t]) + (
                        q[12 + kk, t] * q[12 + ll, t]
                    )
            for h in range(2):
                _chart_columns_tile_d3(
                    q, count, tangentials[h], complements[h], res[k + 9 * h : k + 9 * h + 9]
                )
            for t in range(count):
                for e in range(k + 18):
                    out[first + t, e] = res[e, t]
    return out
