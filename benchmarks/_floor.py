"""The floor of any exact per-member statistics: the join plus every new member's observables
and sort keys, with no counting, candidates, references or selection (d = 2: fused into the
join, as the statistics are; d = 3: a pass over the stored rows after the engine's join, as
the statistics are).

Whatever method selects the quantiles exactly, it has to look at every member's observables at
least once; ``(t_floor - t_engine) / t_floor`` is therefore a lower bound of the statistics'
share of a generation for this join and these observables (the keys are folded into a checksum
so that the compiler cannot drop them).  ``count_generation`` adds the window histograms: the
per-member work of the histogram method itself.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow import blockmap as bm
from rgflow._numba import jit
from rgflow.kernels import observables as obs
from rgflow.kernels import rng
from rgflow.kernels import statistics as kst
from rgflow.kernels.pool import gather_tile_d2, join_tile_d2, pool_step_stats_d2, store_tile_d2
from rgflow.pool import statistics as st
from rgflow.pool import step as pl


@jit(inline="always")
def _checksum(keys, count):
    acc = 0
    for q in range(kst.N_KEYS):
        for t in range(count):
            acc ^= keys[q, t]
    return acc


@jit(parallel=True)
def floor_step_d2(
    pop, out, status, key, tangential, degenerate_tol, median_row, charts, refs, sink
):
    n = pop.shape[0]
    for c in numba.prange(kst.N_STAT_CHUNKS):
        lo = c * n // kst.N_STAT_CHUNKS
        hi = (c + 1) * n // kst.N_STAT_CHUNKS
        tile_a = np.empty((3, obs.TILE))
        tile_b = np.empty((3, obs.TILE))
        tile_o = np.empty((3, obs.TILE))
        status_t = np.empty(obs.TILE, dtype=np.int8)
        parents = np.empty((2, obs.TILE), dtype=np.int64)
        vals, keys = kst.chunk_workspace()
        acc = 0
        for start in range(lo, hi, obs.TILE):
            count = min(obs.TILE, hi - start)
            gather_tile_d2(pop, key, start, count, n, tile_a, tile_b, parents)
            join_tile_d2(tile_a, tile_b, count, tangential, degenerate_tol, tile_o, status_t)
            acc += obs.observables_tile_d2(tile_o, count, median_row, charts, refs, vals)
            kst.keys_of_tile(vals, keys, count)
            acc ^= _checksum(keys, count)
            store_tile_d2(tile_o, status_t, count, out, status, start)
        sink[c] = acc


@jit(parallel=True)
def observables_only_d3(rows, tangentials, complements, columns, refs, median_basis, sink):
    """Every member's d = 3 observables and keys over stored rows (the separate pass, which
    d = 3 uses, without its counting and candidates)."""
    n = rows.shape[0]
    for c in numba.prange(kst.N_STAT_CHUNKS):
        lo = c * n // kst.N_STAT_CHUNKS
        hi = (c + 1) * n // kst.N_STAT_CHUNKS
        vals, keys = kst.chunk_workspace()
        acc = 0
        for start in range(lo, hi, obs.TILE):
            count = min(obs.TILE, hi - start)
            obs.observables_tile_d3(
                rows, start, count, tangentials, complements, columns, refs, median_basis, vals
            )
            kst.keys_of_tile(vals, keys, count)
            acc ^= _checksum(keys, count)
        sink[c] = acc


def _generation_setup(rows: np.ndarray, dim: int):
    """What every timed generation of ``rows`` shares: ``(n, setup, key, tang, median_row,
    out)`` for joining normal x, charts x and y, with one output reused by every call (as
    ``run_pool`` alternates two buffers); ``tang`` and ``median_row`` are the d = 2 vectors."""
    n = rows.shape[0]
    setup = st.plan_statistics(
        st.reference_sample(rows), rows[:: st.flag_sample_stride(n, dim)], n, dim, 0, 1
    )
    key = rng.generation_key(0, rng.PURPOSE_PAIRS, 1)
    tang = np.ascontiguousarray(bm.tangential_basis(0, dim)[:, 0])
    median_row = np.ascontiguousarray(setup.median_basis[:, 0])
    return n, setup, key, tang, median_row, np.empty_like(rows)


def count_generation(rows: np.ndarray, dim: int):
    """Callable running one generation with the statistics pass's per-member work only: the
    floor plus the window histograms (every bin unflagged, so nothing is collected), with the
    references and windows computed once beforehand.  A lower bound of the histogram method
    of ``rgflow.pool.statistics`` (no reference sample, prediction or selection)."""
    n, setup, key, tang, median_row, out = _generation_setup(rows, dim)
    none = np.zeros_like(setup.flags)
    buffers = st.StatisticsWorkspace().pass_buffers(n)
    if dim == 2:

        def run():
            status = np.empty(n, dtype=np.int8)
            pool_step_stats_d2(
                rows[:, 0, :], out[:, 0, :], status, key, tang, bm.DEGENERATE_TOL, median_row,
                setup.charts_d2, setup.refs, setup.binning, none, *buffers,
            )  # fmt: skip
    else:

        def run():
            pl.pool_generation(rows, dim, 1, 0, 0, out=out)
            st.keys_pass(out, setup, none, buffers)

    return run


def floor_generation(rows: np.ndarray, dim: int):
    """Callable running one floor generation of ``rows`` (joining normal x, charts x and y)."""
    n, setup, key, tang, median_row, out = _generation_setup(rows, dim)
    sink = np.zeros(kst.N_STAT_CHUNKS, dtype=np.int64)
    if dim == 2:

        def run():
            status = np.empty(n, dtype=np.int8)
            floor_step_d2(
                rows[:, 0, :], out[:, 0, :], status, key, tang, bm.DEGENERATE_TOL, median_row,
                setup.charts_d2, setup.refs, sink,
            )  # fmt: skip
    else:

        def run():  # d = 3 runs the join, then the statistics pass over the stored rows
            pl.pool_generation(rows, dim, 1, 0, 0, out=out)
            observables_only_d3(
                out, setup.tangentials, setup.complements, setup.columns, setup.refs,
                setup.median_basis, sink,
            )  # fmt: skip

    return run
