"""Pool method (population dynamics) and hierarchical lattice mode: pure numerics.

A population of canonical Mandel rows stands for the distribution of block constraints at one
scale.  One generation of the pool forms N new members, each the join of two members of the
previous generation drawn with replacement; one generation of the lattice joins neighbouring
cells along one axis and halves the grid.  Everything random is counter-based (see
``rgflow.kernels.rng``): a generation is a function of (seed, generation) only.

The per-generation statistics are :mod:`rgflow.pool.statistics`; this module composes them
with the join (``pool_generation_with_statistics``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow import schedules as _schedules
from rgflow.errors import InputError
from rgflow.kernels import join as _join
from rgflow.kernels import pool as _pool
from rgflow.kernels import rng as _rng
from rgflow.pool import statistics as _st
from rgflow.pool.statistics import (
    QUANTILES,
    StatisticsWorkspace,
    flag_sample_stride,
    population_statistics,
    reference_stride,
)

__all__ = [
    "MAX_REDRAWS",
    "MODES",
    "SCHEDULES",
    "StepCounts",
    "check_schedule",
    "lattice_generation",
    "lattice_shape",
    "max_lattice_generations",
    "normal_as_vector",
    "pair_indices",
    "pool_generation",
    "pool_generation_with_statistics",
    "schedule_normal",
]

SCHEDULES: Final = _schedules.SCHEDULES
MODES: Final = ("pool", "lattice")
MAX_REDRAWS: Final = 64


# ------------------------------------------------------------------------------ schedules
def check_schedule(schedule: str, dim: int, mode: str, normal: int | None = None) -> None:
    """Validate a joining schedule (:func:`rgflow.schedules.check_schedule`)."""
    _schedules.check_schedule(schedule, dim, mode, normal)


def schedule_normal(
    schedule: str, dim: int, generation: int, seed: int, normal: int | None = None
) -> int | np.ndarray:
    """Joining normal of ``generation`` (1-based): an axis index or a unit vector
    (:meth:`rgflow.schedules.Schedule.normal`)."""
    return _schedules.schedule(schedule).normal(dim, generation, seed, normal)


def normal_as_vector(normal: int | np.ndarray, dim: int) -> np.ndarray:
    return bm.normal_vector(normal, dim)


# ------------------------------------------------------------------------------ one generation
@dataclass
class StepCounts:
    """Bookkeeping of one generation: pairs that left the closed form."""

    n_reference: int = 0  # both blocks degenerate, rank-c composite from first principles
    n_redrawn: int = 0  # rank-changing pairs replaced by a fresh pair (pool) or none (lattice)


def _output_buffer(rows: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """``out`` checked as a buffer for the next generation of ``rows``, or a new one."""
    if out is None:
        return np.empty_like(rows)
    if out.shape != rows.shape or out.dtype != rows.dtype or not out.flags.c_contiguous:
        raise InputError(
            f"out: must be a C-contiguous {rows.dtype} array of shape {rows.shape}, got "
            f"{out.dtype} {out.shape}"
        )
    if np.shares_memory(out, rows):
        raise InputError("out: must not overlap the parent population")
    return out


def pool_generation(
    rows: np.ndarray,
    dim: int,
    generation: int,
    seed: int,
    normal: int | np.ndarray,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, StepCounts]:
    """One pool generation: ``N`` joins of random pairs (with replacement) across ``normal``.

    ``out`` (optional) receives the new generation: a buffer of the population's shape that
    does not overlap it (``run_pool`` alternates two, which spares the page faults of a fresh
    array per generation).
    """
    n = rows.shape[0]
    tangential = bm.tangential_basis(normal, dim)
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    out = _output_buffer(rows, out)
    status = np.empty(n, dtype=np.int8)
    if dim == 2:
        _pool.pool_step_d2(
            rows[:, 0, :],
            out[:, 0, :],
            status,
            key,
            np.ascontiguousarray(tangential[:, 0]),
            bm.DEGENERATE_TOL,
        )
    else:
        _pool.pool_step_d3(rows, out, status, key, tangential, bm.DEGENERATE_TOL, rep.RANK_TOL)
    counts = StepCounts()
    special = np.flatnonzero(status != _join.STATUS_OK)
    if special.size:
        parents = _pool.parents_of(n, key, special)
        _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts)
    return out, counts


def pair_indices(n: int, seed: int, generation: int) -> np.ndarray:
    """Parents ``(n, 2)`` of every member of pool generation ``generation`` (1-based) of a
    population of ``n``: the counter-based draw of ``pool_generation`` (pairs that leave the
    closed form may later be redrawn there)."""
    if generation < 1:
        raise InputError(f"generation: must be >= 1, got {generation}")
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    return _pool.parent_indices(n, key, 0, n)


def _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts):
    """First-principles route for doubly degenerate pairs; redraw rank-changing ones."""
    c = rep.n_constraints(dim)
    n = rows.shape[0]
    _, ranks, _ = bm.first_principles_rows(
        rows, rows, normal, dim, parents[:, 0], parents[:, 1], out, special
    )  # writes the rank-c composites into out
    counts.n_reference += int(special.size)
    good = ranks == c
    key = _rng.generation_key(seed, _rng.PURPOSE_REDRAW, generation)
    for i in special[~good]:
        # a composite with more than c equations is not a block constraint of this model: the
        # pair is replaced by a fresh, deterministic one (an event of measure zero)
        for attempt in range(MAX_REDRAWS):
            j = int(_rng.draw_index(key, int(i), 2 * attempt, n))
            k = int(_rng.draw_index(key, int(i), 2 * attempt + 1, n))
            joined, report = bm.combine_rows(rows[j : j + 1], rows[k : k + 1], normal, dim)
            if report.rank_changed.size == 0:
                out[i] = joined[0]
                counts.n_redrawn += 1
                counts.n_reference += report.n_reference
                break
        else:
            raise bm.DegenerateJoinError(
                f"member {int(i)} of generation {generation}: {MAX_REDRAWS} redrawn pairs all "
                "have composites of more than c constraints; the population is degenerate"
            )


def lattice_generation(
    grid: np.ndarray, dim: int, generation: int
) -> tuple[np.ndarray, StepCounts]:
    """One lattice generation: join cells ``2i`` and ``2i+1`` along axis ``(generation-1) % d``.

    ``grid`` has shape ``(Lx, Ly[, Lz], c, m)``; the joined axis halves.
    """
    axis = (generation - 1) % dim
    if grid.shape[axis] < 2:
        raise InputError(f"generations: the lattice has no pairs left along axis {'xyz'[axis]}")
    moved = np.moveaxis(grid, axis, 0)
    first = np.ascontiguousarray(moved[0::2])
    second = np.ascontiguousarray(moved[1::2])
    shape = first.shape
    c, m = shape[-2:]
    joined, report = bm.combine_rows(first.reshape(-1, c, m), second.reshape(-1, c, m), axis, dim)
    if report.rank_changed.size:
        raise bm.DegenerateJoinError(
            f"generation {generation}: {report.rank_changed.size} lattice join(s) have "
            "composites of more than c constraints (both blocks degenerate)"
        )
    new = np.moveaxis(joined.reshape(shape), 0, axis)
    return np.ascontiguousarray(new), StepCounts(n_reference=report.n_reference)


# ------------------------------------------------------------------------------ with statistics
#: d = 2 populations larger than this get the join and a separate statistics pass rather than
#: the fused kernel (measured: the fused pass costs more once the gathers leave the caches);
#: d = 3 populations always do.
FUSED_MAX_N_D2: Final = 2**21


def pool_generation_with_statistics(
    rows: np.ndarray,
    dim: int,
    generation: int,
    seed: int,
    normal: int | np.ndarray,
    next_normal: int | np.ndarray,
    probs: np.ndarray = QUANTILES,
    out: np.ndarray | None = None,
    workspace: StatisticsWorkspace | None = None,
    members: int | None = None,
) -> tuple[np.ndarray, StepCounts, dict[str, np.ndarray | float]]:
    """``pool_generation`` and ``population_statistics(new, dim, normal, next_normal)``, in d = 2
    in one compiled pass (identical results).

    ``members`` (optional): statistics of the stride subsample of at most that many new
    members (``statistics.subsample_stride``), after the join; default every member.

    ``out`` as in ``pool_generation``; ``workspace`` (optional) holds the statistics' work
    arrays between calls (``run_pool`` makes one per run), else they are allocated per call.

    d = 2: the flag sample of the new generation is joined first (its members' parents are
    known from the counter-based streams), so that the references and the bins to collect are
    known before the full join (``statistics.plan_statistics``); every new member's
    observables are then computed while its row is in cache, and the quantiles are selected
    from the pass (``statistics.finish_statistics``).  Pairs that leave the closed form, or a
    missed rank, fall back to the separate pass.  Above ``FUSED_MAX_N_D2`` members the join is bound
    by its random memory accesses and a separate streaming pass over the new rows is cheaper
    than fusing (``bench_pool``), so the two are run one after the other.  d = 3: always one
    after the other; the join's arithmetic dominates, so fusing saves no memory traffic worth
    having, and joining the flag sample first costs more than slicing it from the stored rows
    (measured at N = 10^5 and 10^6).
    """
    n = rows.shape[0]
    probs = np.ascontiguousarray(probs, dtype=float)

    def separately(out):
        out, counts = pool_generation(rows, dim, generation, seed, normal, out)
        stats = population_statistics(out, dim, normal, next_normal, probs, workspace)
        return out, counts, stats

    if members is not None and n > members:
        out, counts = pool_generation(rows, dim, generation, seed, normal, out)
        stats = population_statistics(out, dim, normal, next_normal, probs, workspace, members)
        return out, counts, stats
    if dim == 3 or n > FUSED_MAX_N_D2:
        return separately(out)
    tangential = bm.tangential_basis(normal, dim)
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    flag_stride = flag_sample_stride(n, dim)
    members = np.arange(0, n, flag_stride, dtype=np.int64)
    sample = np.empty((members.size,) + rows.shape[1:])
    sample_status = np.empty(members.size, dtype=np.int8)
    out = _output_buffer(rows, out)
    tang = np.ascontiguousarray(tangential[:, 0])
    _pool.join_members_d2(
        rows[:, 0, :], members, key, tang, bm.DEGENERATE_TOL, sample[:, 0, :], sample_status
    )
    if np.any(sample_status != _join.STATUS_OK):
        # a sampled pair leaves the closed form: no references before the join; separately
        return separately(out)
    ref_step = reference_stride(n, dim) // flag_stride
    plan = _st.plan_statistics(sample[::ref_step], sample, n, dim, normal, next_normal, probs)
    buffers = _st.pass_buffers(n, workspace)
    status = np.empty(n, dtype=np.int8)
    _pool.pool_step_stats_d2(
        rows[:, 0, :], out[:, 0, :], status, key, tang, bm.DEGENERATE_TOL,
        *plan.pass_arguments_d2(), *buffers,
    )  # fmt: skip
    counts = StepCounts()
    special = np.flatnonzero(status != _join.STATUS_OK)
    if special.size:
        parents = _pool.parents_of(n, key, special)
        _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts)
        # members changed after the fused pass: statistics of the final rows, separately
        return out, counts, population_statistics(out, dim, normal, next_normal, probs, workspace)
    return out, counts, _st.finish_statistics(plan, buffers, out)


def lattice_shape(dim: int, n: int) -> tuple[int, ...]:
    """Grid shape ``(L,) * d`` of a lattice with ``n = L^d`` cells, ``L`` a power of 2."""
    side = round(n ** (1.0 / dim))
    if side**dim != n or side < 2 or side & (side - 1):
        raise InputError(
            f"n: lattice mode needs n = L^{dim} cells with L a power of 2 >= 2, got n = {n}"
        )
    return (side,) * dim


def max_lattice_generations(dim: int, n: int) -> int:
    """Generations until a lattice of ``n`` cells is one cell: ``d log2 L``."""
    return dim * int(math.log2(lattice_shape(dim, n)[0]))
