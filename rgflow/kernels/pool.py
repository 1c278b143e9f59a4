"""Compiled kernels of one pool generation (and the d = 2 generation fused with the
statistics pass).

A population is an array of canonical Mandel rows: ``(N, 3)`` in d = 2, ``(N, 3, 6)`` in d = 3.
Member ``i`` of a new generation joins the members ``draw_index(key, i, 0, N)`` and
``draw_index(key, i, 1, N)`` of the previous one, so the whole generation is a function of
(seed, generation) only.  Work is split into a fixed number of chunks, never by thread.  The
d = 3 tile join is in ``rgflow.kernels.tiles`` (shared with ``combine``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.join import STATUS_BOTH_DEGENERATE, STATUS_OK
from rgflow.kernels.observables import TILE, observables_tile_d2
from rgflow.kernels.rng import draw_index
from rgflow.kernels.statistics import (
    N_STAT_CHUNKS,
    accumulate_tile,
    begin_stat_chunk,
    chunk_workspace,
    keys_of_tile,
)
from rgflow.kernels.tiles import join_chunk_d3, parents_tile

N_CHUNKS = 256


@jit(inline="always")
def gather_tile_d2(pop, key, first, count, n, tile_a, tile_b, parents):
    """Parents of members ``first .. first+count-1`` into structure-of-arrays tiles.

    The load loop has no arithmetic between loads, so the random accesses overlap
    (memory-level parallelism)."""
    parents_tile(key, first, count, n, parents)
    for t in range(count):
        j = parents[0, t]
        k = parents[1, t]
        for r in range(3):
            tile_a[r, t] = pop[j, r]
            tile_b[r, t] = pop[k, r]


@jit(inline="always")
def join_tile_d2(tile_a, tile_b, count, tangential, degenerate_tol, tile_o, flags):
    """Branch-free d = 2 joins of a tile (the arithmetic of ``join.join_pair_d2``).

    Pairs with both blocks degenerate (or a zero composite) get ``STATUS_BOTH_DEGENERATE``.
    """
    t0 = tangential[0]
    t1 = tangential[1]
    t2 = tangential[2]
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


@jit(inline="always")
def store_tile_d2(tile_o, flags, count, out, status, first):
    for t in range(count):
        for r in range(3):
            out[first + t, r] = tile_o[r, t]
        status[first + t] = flags[t]


@jit(parallel=True)
def pool_step_d2(pop, out, status, key, tangential, degenerate_tol):
    """One pool generation in d = 2: ``out[i] = join(pop[j_i], pop[k_i])``.

    Parents are gathered tile by tile into structure-of-arrays buffers, then joined by a loop
    without branches (it vectorises); pairs with both blocks degenerate (or a zero composite)
    get status ``STATUS_BOTH_DEGENERATE`` and are finished by the caller.
    """
    n = pop.shape[0]
    for c in numba.prange(N_CHUNKS):
        lo = c * n // N_CHUNKS
        hi = (c + 1) * n // N_CHUNKS
        tile_a = np.empty((3, TILE))
        tile_b = np.empty((3, TILE))
        tile_o = np.empty((3, TILE))
        flags = np.empty(TILE, dtype=np.int8)
        parents = np.empty((2, TILE), dtype=np.int64)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            gather_tile_d2(pop, key, start, count, n, tile_a, tile_b, parents)
            join_tile_d2(tile_a, tile_b, count, tangential, degenerate_tol, tile_o, flags)
            store_tile_d2(tile_o, flags, count, out, status, start)


@jit(parallel=True)
def pool_step_stats_d2(
    pop, out, status, key, tangential, degenerate_tol,
    median_row, charts, refs, binning, flags, hist, cand, pos, hyperbolic,
):  # fmt: skip
    """``pool_step_d2`` fused with the statistics pass of ``statistics.keys_pass_d2``: the
    observables of each new member are computed while its row is still in registers/L1."""
    n = pop.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo, hi = begin_stat_chunk(c, n, N_STAT_CHUNKS, hist, pos)
        hyper = 0
        tile_a = np.empty((3, TILE))
        tile_b = np.empty((3, TILE))
        tile_o = np.empty((3, TILE))
        status_t = np.empty(TILE, dtype=np.int8)
        parents = np.empty((2, TILE), dtype=np.int64)
        vals, keys = chunk_workspace()
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            gather_tile_d2(pop, key, start, count, n, tile_a, tile_b, parents)
            join_tile_d2(tile_a, tile_b, count, tangential, degenerate_tol, tile_o, status_t)
            hyper += observables_tile_d2(tile_o, count, median_row, charts, refs, vals)
            keys_of_tile(vals, keys, count)
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])
            store_tile_d2(tile_o, status_t, count, out, status, start)
        hyperbolic[c] = hyper


@jit(parallel=True)
def join_members_d2(pop, members, key, tangential, degenerate_tol, out, status):
    """Members ``members`` of the next generation only (the arithmetic of ``pool_step_d2``):
    a sample of the new generation before the full step."""
    n = pop.shape[0]
    m = members.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo = c * m // N_STAT_CHUNKS
        hi = (c + 1) * m // N_STAT_CHUNKS
        tile_a = np.empty((3, TILE))
        tile_b = np.empty((3, TILE))
        tile_o = np.empty((3, TILE))
        flags = np.empty(TILE, dtype=np.int8)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                i = members[start + t]
                j = draw_index(key, i, 0, n)
                k = draw_index(key, i, 1, n)
                for r in range(3):
                    tile_a[r, t] = pop[j, r]
                    tile_b[r, t] = pop[k, r]
            join_tile_d2(tile_a, tile_b, count, tangential, degenerate_tol, tile_o, flags)
            store_tile_d2(tile_o, flags, count, out, status, start)


@jit(parallel=True)
def pool_step_d3(pop, out, status, key, tangential, degenerate_tol, rank_tol):
    """One pool generation in d = 3: ``out[i] = join(pop[j_i], pop[k_i])``, ``status[i]``.

    Parameters
    ----------
    pop : (N, 3, 6) float64
        Canonical rows of the population.
    out : (N, 3, 6) float64
        Output: the new generation (zero where both blocks are degenerate).
    status : (N,) int8
        Output: ``STATUS_OK``, ``STATUS_BOTH_DEGENERATE`` or ``STATUS_RANK_LOST`` per member.
    key : uint64
        Generation key of the pair draw.
    tangential : (6, 3) float64
        Tangential basis of the joining normal.
    degenerate_tol, rank_tol : float
        As in ``join.join_pair_d3``.

    Notes
    -----
    Bit-identical to ``join.join_pair_d3`` per member, but tile-wise: the parents of
    ``JOIN_TILE_D3`` members are gathered into structure-of-arrays tiles and joined by loops
    over the members that vectorise (per-member calls with array arguments and small heap
    scratch arrays cost numba several times the arithmetic), while the next tile's parents
    are prefetched.  Doubly degenerate members are zeroed afterwards, and the rare members
    whose rows turn out dependent (``STATUS_RANK_LOST``) are redone by ``join_pair_d3``,
    whose rows then stay as ``orthonormalise_work`` leaves them.  Member ``i`` depends on
    ``i`` only, not on the chunks, tiles or threads.
    """
    n = pop.shape[0]
    for c in numba.prange(N_CHUNKS):
        join_chunk_d3(
            pop, pop, True, key, c * n // N_CHUNKS, (c + 1) * n // N_CHUNKS, tangential,
            degenerate_tol, rank_tol, out, status,
        )  # fmt: skip


@jit
def parent_indices(n, key, first, count):
    """The two parents of members ``first .. first+count-1`` (for tests and degenerate pairs)."""
    out = np.empty((count, 2), dtype=np.int64)
    for i in range(count):
        out[i, 0] = draw_index(key, first + i, 0, n)
        out[i, 1] = draw_index(key, first + i, 1, n)
    return out


@jit
def parents_of(n, key, members):
    """The two parents ``(len(members), 2)`` of the given members (degenerate pairs)."""
    out = np.empty((members.shape[0], 2), dtype=np.int64)
    for i in range(members.shape[0]):
        out[i, 0] = draw_index(key, members[i], 0, n)
        out[i, 1] = draw_index(key, members[i], 1, n)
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
