"""Per-member observables of a population as integer sort keys, with their windowed histograms
and candidate lists: the compiled half of the per-generation statistics.

Each member gets ``N_KEYS`` int64 keys whose integer order is the order of an observable:

====  =======================================================================================
key   observable (all non-negative)
====  =======================================================================================
0     ``chi`` two-sided: ``bits(chi)`` if ``chi < 1/2`` else ``2 bits(1/2) - bits(1 - chi)``,
      with ``1 - chi`` computed without cancellation; one key orders both ``chi`` and
      ``1 - chi`` (reversed) at full relative precision near either invariant set
1     projector distance to the population's median constraint, two-sided like key 0 in
      ``t = d^2 / (2c) = |Q (I - P_med)|^2 / c`` and ``1 - t = |Q P_med|^2 / c`` (both sums of
      squares, so ``d`` is accurate near the median and near the farthest constraints)
2     squared distance ``|X - X_med|^2`` in the chart of the own normal (inf if ``Q_tt``
      is singular)
3     the same in the chart of the next normal
====  =======================================================================================

(``bits`` is the IEEE-754 pattern read as an integer: monotone for non-negative doubles.)
Quantiles are order statistics, so those of the distances are the square roots of those of
the keys, exactly.

A pass over the members (fused into the join, or over stored rows) adds every key to a
histogram of ``WINDOW_BINS`` bins per key and appends the keys that fall into *flagged* bins (the
bins a sample predicts to hold the requested ranks) to a candidate list.  A key's bin is
``(key - base) >> shift``, clamped to the window (keys outside go to the edge bins), with a
``binning`` row ``(base, shift)`` per key: ``COARSE_BINNING`` is 8 bins per octave over 128
octaves; ``plan_bins`` fits the window to the span of a sample's brackets, so that the flagged
bins hold little more than the brackets (bins as fine as a few members where the values are
concentrated).  Counts are integers
and the candidates are selected exactly afterwards, so results do not depend on the work split.
Work is split into ``N_STAT_CHUNKS`` fixed chunks, each with its own histogram and list.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.join import _det_adj3
from rgflow.kernels.references import SORT_BELOW, select_key

N_KEYS = 4
N_VALUES = 6  # chi, 1 - chi, t, 1 - t, s_own^2, s_next^2 (keys 0 and 1: two-sided)
N_STAT_CHUNKS = 8
TILE = 512
WINDOW_BINS = 1024  # int32 counts of 4 keys: 16 kB per chunk, L1-resident
KEY_SHIFT = 48
HALF_BITS = np.int64(0x3FE0000000000000)  # bits(0.5)
TWO_HALF_BITS = np.int64(2 * 0x3FE0000000000000)
#: First histogram bin (key >> 48) of each key's window: two-sided keys down to 2^-65 on
#: either side of 1/2; squared chart distances in [2^-64, 2^64).
KEY_BIN_OFFSET = np.array([0x3FE0 - 1024, 0x3FE0 - 1024, 0x3FF0 - 1024, 0x3FF0 - 1024])
#: Shift of the fixed window: 8 bins per octave, 128 octaves from ``KEY_BIN_OFFSET``.
COARSE_SHIFT = KEY_SHIFT + 1
#: ``(base, shift)`` per key of the fixed window.
COARSE_BINNING = np.stack(
    [KEY_BIN_OFFSET << KEY_SHIFT, np.full(N_KEYS, COARSE_SHIFT, dtype=np.int64)], axis=1
)
INV_SQRT2 = 1.0 / math.sqrt(2.0)
INV_SQRT3 = 1.0 / math.sqrt(3.0)


@jit(inline="always")
def key_bin(key, base, shift):
    """Window bin of a key (edge bins collect everything outside the window)."""
    b = (key - base) >> shift
    return min(max(b, 0), WINDOW_BINS - 1)


@jit(inline="always")
def keys_of_tile(vals, keys, count):
    """Keys ``(N_KEYS, TILE)`` of the observable values ``(N_VALUES, TILE)`` of one tile."""
    bits = vals.view(np.int64)
    for q in range(2):
        for t in range(count):
            two_sided = TWO_HALF_BITS - bits[2 * q + 1, t]
            keys[q, t] = bits[2 * q, t] if vals[2 * q, t] < 0.5 else two_sided
    for q in range(2, N_KEYS):
        for t in range(count):
            keys[q, t] = bits[q + 2, t]


@jit(inline="always")
def accumulate_tile(keys, count, binning, flags, hist_c, cand, base, pos_c):
    """Histogram the keys ``(K, TILE)`` of one tile and append those in flagged bins to the
    candidates.

    The flagged keys are first compacted in place in the (L1-resident) key tile, branch-free,
    then copied out: per-member stores into the large candidate array cost several times more.
    """
    for q in range(keys.shape[0]):
        lowest = binning[q, 0]
        shift = binning[q, 1]
        p = 0
        for t in range(count):
            k = keys[q, t]
            b = key_bin(k, lowest, shift)
            hist_c[q, b] += 1
            keys[q, p] = k
            p += flags[q, b]
        first = base + pos_c[q]
        for i in range(p):
            cand[q, first + i] = keys[q, i]
        pos_c[q] += p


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
def begin_stat_chunk(c, n, n_chunks, hist, pos):
    """Members ``lo .. hi - 1`` of statistics chunk ``c``; its histogram and candidate count
    reset."""
    hist[c] = 0
    pos[c] = 0
    return c * n // n_chunks, (c + 1) * n // n_chunks


@jit(inline="always")
def chunk_workspace(n_keys_tile=N_KEYS):
    """Value and key tiles of one chunk."""
    return np.empty((N_VALUES, TILE)), np.empty((n_keys_tile, TILE), dtype=np.int64)


@jit(parallel=True)
def keys_pass_d2(rows, median_row, charts, refs, binning, flags, hist, cand, pos, hyperbolic):
    """Statistics pass over stored d = 2 rows ``(N, 3)``: histograms ``hist`` ``(C, K, W)``,
    flagged candidates in ``cand`` ``(K, N + C)`` (chunk ``c`` from ``c N // C + c``), their
    counts ``pos`` ``(C, K)``, and hyperbolic counts ``(C,)``."""
    n = rows.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo, hi = begin_stat_chunk(c, n, N_STAT_CHUNKS, hist, pos)
        hyper = 0
        tile = np.empty((3, TILE))
        vals, keys = chunk_workspace()
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                for r in range(3):
                    tile[r, t] = rows[start + t, r]
            hyper += observables_tile_d2(tile, count, median_row, charts, refs, vals)
            keys_of_tile(vals, keys, count)
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])
        hyperbolic[c] = hyper


@jit(parallel=True)
def keys_pass_d3(
    rows, tangentials, complements, columns, refs, median_basis, binning, flags, hist, cand, pos
):
    """Statistics pass over stored d = 3 rows ``(N, 3, 6)`` (see ``keys_pass_d2``)."""
    n = rows.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo, hi = begin_stat_chunk(c, n, N_STAT_CHUNKS, hist, pos)
        vals, keys = chunk_workspace()
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            observables_tile_d3(
                rows, start, count, tangentials, complements, columns, refs, median_basis, vals
            )
            keys_of_tile(vals, keys, count)
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])


@jit(parallel=True)
def value_pass(bits, binning, flags, hist, cand, pos):
    """Statistics pass over given keys ``bits`` ``(K, N)`` (e.g. the bit patterns of
    non-negative doubles), split into ``hist.shape[0]`` chunks (see ``keys_pass_d2``)."""
    n_keys, n = bits.shape
    n_chunks = hist.shape[0]
    for c in numba.prange(n_chunks):
        lo, hi = begin_stat_chunk(c, n, n_chunks, hist, pos)
        keys = np.empty((n_keys, TILE), dtype=np.int64)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for q in range(n_keys):
                for t in range(count):
                    keys[q, t] = bits[q, start + t]
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])


def chunk_bases(n: int, n_chunks: int) -> np.ndarray:
    """First candidate slot of each chunk: chunk ``c`` starts at ``c N // C + c``."""
    return np.array([c * n // n_chunks + c for c in range(n_chunks)], dtype=np.int64)


def all_keys(cand: np.ndarray, pos: np.ndarray, n: int) -> np.ndarray:
    """Keys ``(K, N)`` in member order from a pass with every bin flagged."""
    if not np.all(pos.sum(axis=0) == n):
        raise ValueError("all_keys: the pass did not collect every member")
    bases = chunk_bases(n, pos.shape[0])
    return np.concatenate(
        [cand[:, b : b + p] for b, p in zip(bases, pos[:, 0], strict=True)], axis=1
    )


def target_flags(hist: np.ndarray, ranks: np.ndarray) -> np.ndarray:
    """Flags ``(K, WINDOW_BINS)`` of exactly the bins that hold the ranks ``(K, R)``."""
    flags = np.zeros((hist.shape[1], hist.shape[2]), dtype=np.uint8)
    _, target_bin, _, _ = plan_targets(hist, flags, ranks)
    for q in range(flags.shape[0]):
        flags[q, target_bin[q]] = 1
    return flags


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


@jit(parallel=True)
def reference_columns_d3(rows, upper_k, upper_l, tangentials, complements):
    """Columns whose medians are the reference points of a d = 3 sample ``(s, 3, 6)``: the
    projector's upper triangle (21), then the chart coordinates ``X`` (row-major, 9 per
    chart, all inf where ``Q_tt`` is singular) in both charts, members in parallel."""
    n = rows.shape[0]
    k = upper_k.shape[0]
    out = np.empty((n, k + 18))
    n_chunks = 8
    for c in numba.prange(n_chunks):
        scratch = np.empty((3, 3, 3))
        x = np.empty((3, 3))
        for i in range(c * n // n_chunks, (c + 1) * n // n_chunks):
            _projector_row(rows, i, upper_k, upper_l, out, 0)
            for h in range(2):
                regular = chart_d3(rows, i, tangentials[h], complements[h], x, scratch)
                for a in range(3):
                    for b in range(3):
                        out[i, k + 9 * h + 3 * a + b] = x[a, b] if regular else math.inf
    return out


# ------------------------------------------------------------------------------ selection
@jit
def plan_bins(sample_keys, lo, hi, extend_edges):
    """Binning ``(K, 2)`` and flagged bins ``(K, WINDOW_BINS)`` for sample brackets: the sample's
    order statistics of ranks ``lo .. hi`` ``(K, R)``.

    Each key's window spans the sample's keys from its lowest bracket's start to its highest
    bracket's end in bins as fine as that allows (integer shifts of the key); the flags are the
    bins holding each bracket's sample members, found from the sample's histogram.  With
    ``extend_edges`` a bracket that reaches the sample's minimum (maximum) extends to the
    window's edge, where everything beyond lands.
    """
    n_keys, s = sample_keys.shape
    binning = np.empty((n_keys, 2), dtype=np.int64)
    flags = np.zeros((n_keys, WINDOW_BINS), dtype=np.uint8)
    cum = np.zeros(WINDOW_BINS + 1, dtype=np.int64)
    work = np.empty(s, dtype=np.int64)
    for q in range(n_keys):
        first_key = select_key(sample_keys[q], lo[q].min(), work)
        last_key = select_key(sample_keys[q], hi[q].max(), work)
        span = last_key - first_key  # keys are non-negative: no overflow
        shift = 0
        while (span >> shift) >= WINDOW_BINS - 3:
            shift += 1
        # the first bracket starts in bin 1 (bin 0 collects everything below)
        lowest = max(first_key - (np.int64(1) << shift), 0)
        binning[q, 0] = lowest
        binning[q, 1] = shift
        cum[:] = 0
        for i in range(s):
            cum[key_bin(sample_keys[q, i], lowest, shift) + 1] += 1
        for b in range(WINDOW_BINS):
            cum[b + 1] += cum[b]
        for j in range(lo.shape[1]):
            first = 0
            while cum[first + 1] <= lo[q, j]:
                first += 1
            last = first
            while cum[last + 1] <= hi[q, j]:
                last += 1
            if extend_edges and lo[q, j] == 0:
                first = 0
            if extend_edges and hi[q, j] == s - 1:
                last = WINDOW_BINS - 1
            flags[q, first : last + 1] = 1
    return binning, flags


@jit
def plan_targets(hist, flags, ranks):
    """Bins and in-bin offsets of the requested ranks ``(K, R)`` (ascending per key).

    Returns ``(total, target_bin, target_offset, all_flagged)``; ``all_flagged`` is False when
    some requested rank lies in a bin whose members were not collected.
    """
    n_chunks, n_keys, n_bins = hist.shape
    total = np.zeros((n_keys, n_bins), dtype=np.int64)
    for c in range(n_chunks):
        for q in range(n_keys):
            for b in range(n_bins):
                total[q, b] += hist[c, q, b]
    n_ranks = ranks.shape[1]
    target_bin = np.empty((n_keys, n_ranks), dtype=np.int64)
    target_off = np.empty((n_keys, n_ranks), dtype=np.int64)
    all_flagged = True
    for q in range(n_keys):
        cum = 0
        b = 0
        for j in range(n_ranks):
            k = ranks[q, j]
            while cum + total[q, b] <= k:
                cum += total[q, b]
                b += 1
            target_bin[q, j] = b
            target_off[q, j] = k - cum
            if flags[q, b] == 0:
                all_flagged = False
    return total, target_bin, target_off, all_flagged


@jit(parallel=True)
def _gather_slots(cand, pos, chunk_base, binning, slot_of_bin, slot_start, chunk_offset, buf):
    n_chunks, n_keys = pos.shape
    for c in numba.prange(n_chunks):
        fill = chunk_offset[c].copy()
        for q in range(n_keys):
            lowest = binning[q, 0]
            shift = binning[q, 1]
            base = chunk_base[c]
            for i in range(pos[c, q]):
                k = cand[q, base + i]
                s = slot_of_bin[q, key_bin(k, lowest, shift)]
                if s >= 0:
                    buf[slot_start[s] + fill[s]] = k
                    fill[s] += 1


@jit
def _select_in_slot(seg, offsets, out):
    """Order statistics ``offsets`` (ascending) of one bin's keys ``seg``.

    Small bins are sorted; larger ones get a radix select per distinct offset (a few passes
    over the bin instead of a sort's ``log n``: target bins hold up to a few thousand keys).
    """
    lo_key = seg.min()
    if lo_key == seg.max():  # e.g. exact zeros on an invariant set
        out[:] = lo_key
        return
    if seg.shape[0] <= SORT_BELOW:
        seg.sort()
        for j in range(offsets.shape[0]):
            out[j] = seg[offsets[j]]
        return
    work = np.empty(seg.shape[0], dtype=np.int64)
    for j in range(offsets.shape[0]):
        if j > 0 and offsets[j] == offsets[j - 1]:
            out[j] = out[j - 1]
        else:
            out[j] = select_key(seg, offsets[j], work)


@jit(parallel=True)
def _select_slots(buf, slot_start, slot_q, slot_b, target_bin, target_off, out):
    n_slots = slot_q.shape[0]
    n_ranks = target_bin.shape[1]
    for s in numba.prange(n_slots):
        q = slot_q[s]
        b = slot_b[s]
        m = 0
        for j in range(n_ranks):
            m += target_bin[q, j] == b
        offsets = np.empty(m, dtype=np.int64)
        which = np.empty(m, dtype=np.int64)
        m = 0
        for j in range(n_ranks):
            if target_bin[q, j] == b:
                offsets[m] = target_off[q, j]
                which[m] = j
                m += 1
        got = np.empty(m, dtype=np.int64)
        seg = buf[slot_start[s] : slot_start[s + 1]]
        _select_in_slot(seg, offsets, got)
        for i in range(m):
            out[q, which[i]] = got[i]


@jit
def select_ranks(hist, cand, pos, chunk_base, binning, total, target_bin, target_off):
    """Keys ``(K, R)`` at the planned ranks, from the candidates of the target bins (exact)."""
    n_chunks, n_keys, n_bins = hist.shape
    n_ranks = target_bin.shape[1]
    slot_of_bin = -np.ones((n_keys, n_bins), dtype=np.int64)
    n_slots = 0
    for q in range(n_keys):
        for j in range(n_ranks):
            b = target_bin[q, j]
            if slot_of_bin[q, b] < 0:
                slot_of_bin[q, b] = n_slots
                n_slots += 1
    slot_q = np.empty(n_slots, dtype=np.int64)
    slot_b = np.empty(n_slots, dtype=np.int64)
    for q in range(n_keys):
        for j in range(n_ranks):
            s = slot_of_bin[q, target_bin[q, j]]
            slot_q[s] = q
            slot_b[s] = target_bin[q, j]
    slot_start = np.zeros(n_slots + 1, dtype=np.int64)
    for s in range(n_slots):
        slot_start[s + 1] = slot_start[s] + total[slot_q[s], slot_b[s]]
    chunk_offset = np.zeros((n_chunks, n_slots), dtype=np.int64)
    for s in range(n_slots):
        acc = 0
        for c in range(n_chunks):
            chunk_offset[c, s] = acc
            acc += hist[c, slot_q[s], slot_b[s]]
    buf = np.empty(slot_start[n_slots], dtype=np.int64)
    _gather_slots(cand, pos, chunk_base, binning, slot_of_bin, slot_start, chunk_offset, buf)
    out = np.empty((n_keys, n_ranks), dtype=np.int64)
    _select_slots(buf, slot_start, slot_q, slot_b, target_bin, target_off, out)
    return out
