"""Compiled kernels of one pool generation and its per-member observables.

A population is an array of canonical Mandel rows: ``(N, 3)`` in d = 2, ``(N, 3, 6)`` in d = 3.
Member ``i`` of a new generation joins the members ``draw_index(key, i, 0, N)`` and
``draw_index(key, i, 1, N)`` of the previous one, so the whole generation is a function of
(seed, generation) only.  Work is split into a fixed number of chunks, never by thread.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.join import (
    STATUS_BOTH_DEGENERATE,
    STATUS_OK,
    _det_adj3,
    join_pair_d3,
    join_work,
)
from rgflow.kernels.quantiles import bin_of
from rgflow.kernels.rng import draw_index

N_CHUNKS = 256
INV_SQRT2 = 1.0 / math.sqrt(2.0)
INV_SQRT3 = 1.0 / math.sqrt(3.0)


TILE = 512  # members per gather tile


@jit(parallel=True)
def pool_step_d2(pop, out, status, key, tangential, degenerate_tol):
    """One pool generation in d = 2: ``out[i] = join(pop[j_i], pop[k_i])``.

    Parents are gathered tile by tile into structure-of-arrays buffers: the gather loop has no
    arithmetic between loads, so the random accesses overlap (memory-level parallelism), and the
    join loop over a tile has no branches, so it vectorises.  The arithmetic is that of
    ``join.join_pair_d2``; pairs with both blocks degenerate (or a zero composite) get status
    ``STATUS_BOTH_DEGENERATE`` and are finished by the caller.
    """
    n = pop.shape[0]
    t0 = tangential[0]
    t1 = tangential[1]
    t2 = tangential[2]
    for c in numba.prange(N_CHUNKS):
        lo = c * n // N_CHUNKS
        hi = (c + 1) * n // N_CHUNKS
        tile_a = np.empty((3, TILE))
        tile_b = np.empty((3, TILE))
        tile_o = np.empty((3, TILE))
        flags = np.empty(TILE, dtype=np.int8)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                j = draw_index(key, start + t, 0, n)
                k = draw_index(key, start + t, 1, n)
                for r in range(3):
                    tile_a[r, t] = pop[j, r]
                    tile_b[r, t] = pop[k, r]
            for t in range(count):
                a0 = tile_a[0, t]
                a1 = tile_a[1, t]
                a2 = tile_a[2, t]
                b0 = tile_b[0, t]
                b1 = tile_b[1, t]
                b2 = tile_b[2, t]
                a_tt = a0 * t0 + a1 * t1 + a2 * t2
                b_tt = b0 * t0 + b1 * t1 + b2 * t2
                r0 = b_tt * a0 + a_tt * b0
                r1 = b_tt * a1 + a_tt * b1
                r2 = b_tt * a2 + a_tt * b2
                nrm2 = r0 * r0 + r1 * r1 + r2 * r2
                big = r0
                big = r1 if abs(r1) > abs(big) else big
                big = r2 if abs(r2) > abs(big) else big
                scale = math.copysign(1.0 / math.sqrt(nrm2), big)
                tile_o[0, t] = r0 * scale
                tile_o[1, t] = r1 * scale
                tile_o[2, t] = r2 * scale
                degenerate = (abs(a_tt) < degenerate_tol) & (abs(b_tt) < degenerate_tol)
                flags[t] = STATUS_BOTH_DEGENERATE if degenerate | (not nrm2 > 0.0) else STATUS_OK
            for t in range(count):
                for r in range(3):
                    out[start + t, r] = tile_o[r, t]
                status[start + t] = flags[t]


@jit(parallel=True)
def pool_step_d3(pop, out, status, key, tangential, degenerate_tol, rank_tol):
    """One pool generation in d = 3 (tiled gather as in ``pool_step_d2``)."""
    n = pop.shape[0]
    for c in numba.prange(N_CHUNKS):
        lo = c * n // N_CHUNKS
        hi = (c + 1) * n // N_CHUNKS
        work = join_work()
        tile_a = np.empty((TILE, 3, 6))
        tile_b = np.empty((TILE, 3, 6))
        for start in range(lo, hi, TILE):
            stop = min(start + TILE, hi)
            for i in range(start, stop):
                j = draw_index(key, i, 0, n)
                k = draw_index(key, i, 1, n)
                t = i - start
                for a in range(3):
                    for r in range(6):
                        tile_a[t, a, r] = pop[j, a, r]
                        tile_b[t, a, r] = pop[k, a, r]
            for i in range(start, stop):
                t = i - start
                status[i] = join_pair_d3(
                    tile_a, t, tile_b, t, tangential, out, i, degenerate_tol, rank_tol, work
                )


@jit
def parent_indices(n, key, first, count):
    """The two parents of members ``first .. first+count-1`` (for tests and degenerate pairs)."""
    out = np.empty((count, 2), dtype=np.int64)
    for i in range(count):
        out[i, 0] = draw_index(key, first + i, 0, n)
        out[i, 1] = draw_index(key, first + i, 1, n)
    return out


@jit(parallel=True)
def roofline_step(pop, out, key):
    """Memory-access limit of a pool step: gather two random members, write their sum."""
    n = pop.shape[0]
    width = pop.shape[1]
    for c in numba.prange(N_CHUNKS):
        for i in range(c * n // N_CHUNKS, (c + 1) * n // N_CHUNKS):
            j = draw_index(key, i, 0, n)
            k = draw_index(key, i, 1, n)
            for r in range(width):
                out[i, r] = pop[j, r] + pop[k, r]


# ------------------------------------------------------------------------------ observables
N_STAT_CHUNKS = 4  # chunks of the statistics pass (each keeps its own histograms)
N_OBSERVABLES = 5


@jit(parallel=True)
def observables_d2(rows, charts, refs, median_row, values, bits, hist, hyperbolic):
    """Per-member observables of d = 2 canonical rows ``(N, 3)`` and their histograms.

    ``charts``: ``(2, 3, 3)``, for the own and the next chart the tangential unit vector
    (column 0) and the complement basis (columns 1, 2); ``refs``: ``(2, 2)`` chart medians.
    ``values[0]`` chi; ``[1]`` 1 - chi without cancellation; ``[2]`` projector distance to the
    median constraint; ``[3]``, ``[4]`` ``|X - X_med|`` in the own and next chart (inf where
    ``q_tt = 0``).  ``bits`` is ``values.view(int64)``; ``hist`` ``(N_STAT_CHUNKS, 5, N_BINS)``
    receives the counts; ``hyperbolic[i]``: ``det q < 0``.  The arithmetic loop is branch-free
    (selects only) so that it vectorises; the histogram loop follows tile by tile.
    """
    n = rows.shape[0]
    m0 = median_row[0]
    m1 = median_row[1]
    m2 = median_row[2]
    # own chart (0) and next chart (1): tangential t, complement columns u and v, references
    t00, t01, t02 = charts[0, 0, 0], charts[0, 1, 0], charts[0, 2, 0]
    u00, u01, u02 = charts[0, 0, 1], charts[0, 1, 1], charts[0, 2, 1]
    v00, v01, v02 = charts[0, 0, 2], charts[0, 1, 2], charts[0, 2, 2]
    t10, t11, t12 = charts[1, 0, 0], charts[1, 1, 0], charts[1, 2, 0]
    u10, u11, u12 = charts[1, 0, 1], charts[1, 1, 1], charts[1, 2, 1]
    v10, v11, v12 = charts[1, 0, 2], charts[1, 1, 2], charts[1, 2, 2]
    x0, y0, x1, y1 = refs[0, 0], refs[0, 1], refs[1, 0], refs[1, 1]
    for c in numba.prange(N_STAT_CHUNKS):
        hist[c] = 0
        lo = c * n // N_STAT_CHUNKS
        hi = (c + 1) * n // N_STAT_CHUNKS
        for start in range(lo, hi, TILE):
            stop = min(start + TILE, hi)
            for i in range(start, stop):
                r0 = rows[i, 0]
                r1 = rows[i, 1]
                r2 = rows[i, 2]
                iso = (r0 + r1) * INV_SQRT2
                dev = (r0 - r1) * INV_SQRT2
                values[0, i] = iso * iso
                values[1, i] = dev * dev + r2 * r2
                ov = r0 * m0 + r1 * m1 + r2 * m2
                values[2, i] = math.sqrt(max(2.0 - 2.0 * ov * ov, 0.0))
                tt0 = r0 * t00 + r1 * t01 + r2 * t02
                e0 = (r0 * u00 + r1 * u01 + r2 * u02) / tt0 - x0
                f0 = (r0 * v00 + r1 * v01 + r2 * v02) / tt0 - y0
                values[3, i] = math.inf if tt0 == 0.0 else math.sqrt(e0 * e0 + f0 * f0)
                tt1 = r0 * t10 + r1 * t11 + r2 * t12
                e1 = (r0 * u10 + r1 * u11 + r2 * u12) / tt1 - x1
                f1 = (r0 * v10 + r1 * v11 + r2 * v12) / tt1 - y1
                values[4, i] = math.inf if tt1 == 0.0 else math.sqrt(e1 * e1 + f1 * f1)
                hyperbolic[i] = r0 * r1 - 0.5 * r2 * r2 < 0.0
            for q in range(N_OBSERVABLES):
                for i in range(start, stop):
                    hist[c, q, bin_of(bits[q, i])] += 1


@jit(inline="always")
def _chart_d3(block, tangential, complement, x, scratch):
    """Chart coordinates ``X = (Q T)^{-1} (Q N)`` (3 x 3) of one block; False if singular."""
    t = scratch[0]
    adj = scratch[1]
    for a in range(3):
        for b in range(3):
            s = 0.0
            u = 0.0
            for k in range(6):
                s += block[a, k] * tangential[k, b]
                u += block[a, k] * complement[k, b]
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


@jit(parallel=True)
def observables_d3(rows, tangentials, complements, refs, median_basis, values, bits, hist):
    """Per-member observables of d = 3 canonical rows ``(N, 3, 6)`` (see ``observables_d2``).

    ``tangentials``, ``complements``: ``(2, 6, 3)`` bases of the own and next chart; ``refs``:
    ``(2, 3, 3)`` chart medians; ``median_basis``: orthonormal ``(6, 3)`` basis of the median
    constraint's row space.
    """
    n = rows.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        hist[c] = 0
        scratch = np.empty((3, 3, 3))
        x = np.empty((3, 3))
        resid = np.empty(6)
        for i in range(c * n // N_STAT_CHUNKS, (c + 1) * n // N_STAT_CHUNKS):
            block = rows[i]
            chi = 0.0
            for k in range(6):
                resid[k] = INV_SQRT3 if k < 3 else 0.0
            for a in range(3):
                ov = (block[a, 0] + block[a, 1] + block[a, 2]) * INV_SQRT3
                chi += ov * ov
                for k in range(6):
                    resid[k] -= ov * block[a, k]
            values[0, i] = chi
            omc = 0.0
            for k in range(6):
                omc += resid[k] * resid[k]
            values[1, i] = omc
            overlap = 0.0
            for a in range(3):
                for b in range(3):
                    s = 0.0
                    for k in range(6):
                        s += block[a, k] * median_basis[k, b]
                    overlap += s * s
            values[2, i] = math.sqrt(max(6.0 - 2.0 * overlap, 0.0))
            for h in range(2):
                if _chart_d3(block, tangentials[h], complements[h], x, scratch):
                    acc = 0.0
                    for a in range(3):
                        for b in range(3):
                            acc += (x[a, b] - refs[h, a, b]) ** 2
                    values[3 + h, i] = math.sqrt(acc)
                else:
                    values[3 + h, i] = math.inf
            for q in range(N_OBSERVABLES):
                hist[c, q, bin_of(bits[q, i])] += 1


@jit  # serial: used on reference samples, too small to pay for a parallel launch
def chart_coordinates_d2(rows, tangential, complement, out):
    """Chart coordinates ``(N, 2)`` of d = 2 rows (inf where ``q_tt = 0``)."""
    for i in range(rows.shape[0]):
        tt = rows[i, 0] * tangential[0] + rows[i, 1] * tangential[1] + rows[i, 2] * tangential[2]
        for b in range(2):
            u = (
                rows[i, 0] * complement[0, b]
                + rows[i, 1] * complement[1, b]
                + rows[i, 2] * complement[2, b]
            )
            out[i, b] = u / tt if tt != 0.0 else math.inf


@jit  # serial: used on reference samples
def chart_coordinates_d3(rows, tangential, complement, out):
    """Chart coordinates ``(N, 3, 3)`` of d = 3 rows (inf where ``Q_tt`` is singular)."""
    n = rows.shape[0]
    for c in range(N_CHUNKS):
        scratch = np.empty((3, 3, 3))
        for i in range(c * n // N_CHUNKS, (c + 1) * n // N_CHUNKS):
            if not _chart_d3(rows[i], tangential, complement, out[i], scratch):
                out[i, :, :] = math.inf


@jit
def columnwise_median(x):
    """Median of each column of a finite ``(n, k)`` array (mean of the two middle values)."""
    n, k = x.shape
    out = np.empty(k)
    col = np.empty(n)
    for j in range(k):
        for i in range(n):
            col[i] = x[i, j]
        col.sort()
        out[j] = col[n // 2] if n % 2 else 0.5 * (col[n // 2 - 1] + col[n // 2])
    return out
