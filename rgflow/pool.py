"""Pool method (population dynamics) and hierarchical lattice mode: pure numerics.

A population of canonical Mandel rows stands for the distribution of block constraints at one
scale.  One generation of the pool forms N new members, each the join of two members of the
previous generation drawn with replacement; one generation of the lattice joins neighbouring
cells along one axis and halves the grid.  Everything random is counter-based (see
``rgflow.kernels.rng``): a generation is a function of (seed, generation) only.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.kernels import join as _join
from rgflow.kernels import observables as _obs
from rgflow.kernels import pool as _pool
from rgflow.kernels import references as _refs
from rgflow.kernels import rng as _rng

SCHEDULES: Final = ("alternating", "fixed", "random_axis", "random_direction")
MODES: Final = ("pool", "lattice")
#: Quantile levels of the per-generation statistics.
QUANTILES: Final = np.array([0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99])
#: Members used to estimate the reference points (median constraint, chart median).
REFERENCE_SAMPLE: Final = 4096
#: Members whose observables predict the histogram bins to collect: ``N / 64`` within
#: these bounds (more members, narrower brackets, fewer members collected).
FLAG_SAMPLE: Final = (4096, 65536)
MAX_REDRAWS: Final = 64


# ------------------------------------------------------------------------------ schedules
def check_schedule(schedule: str, dim: int, mode: str, normal: int | None = None) -> None:
    """Validate a joining schedule (ValueError naming the parameter)."""
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule: unknown {schedule!r}; allowed: {', '.join(SCHEDULES)}")
    if mode == "lattice" and schedule != "alternating":
        raise ValueError(
            "schedule: lattice mode halves the grid along x, y(, z) in turn and "
            "needs schedule='alternating'"
        )
    if schedule == "fixed":
        if normal is None or isinstance(normal, bool) or not isinstance(normal, (int, np.integer)):
            raise ValueError(f"normal: schedule 'fixed' needs an axis index 0..{dim - 1}")
        if not 0 <= int(normal) < dim:
            raise ValueError(f"normal: axis index must be in 0..{dim - 1}, got {normal}")


def schedule_normal(
    schedule: str, dim: int, generation: int, seed: int, normal: int | None = None
) -> int | np.ndarray:
    """Joining normal of ``generation`` (1-based): an axis index or a unit vector."""
    if generation < 1:
        raise ValueError(f"generation: must be >= 1, got {generation}")
    if schedule == "alternating":
        return (generation - 1) % dim
    if schedule == "fixed":
        return int(normal)  # type: ignore[arg-type]
    if schedule == "random_axis":
        u = _rng.uniforms(seed, _rng.PURPOSE_SCHEDULE, generation, 1, 0)[0]
        return min(int(u * dim), dim - 1)
    # uniform direction on the circle / sphere from normalised Gaussians
    vec = _rng.normals(seed, _rng.PURPOSE_SCHEDULE, generation, 1, dim)[0]
    return vec / np.linalg.norm(vec)


def normal_as_vector(normal: int | np.ndarray, dim: int) -> np.ndarray:
    return bm.normal_vector(normal, dim)


def complement_basis(tangential: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(m, m - c)`` of the complement of the tangential components."""
    m, c = tangential.shape
    u, _, _ = np.linalg.svd(tangential, full_matrices=True)
    comp = u[:, c:]
    # deterministic sign: largest-magnitude entry of each column positive
    big = np.argmax(np.abs(comp), axis=0)
    comp = comp * np.sign(comp[big, np.arange(m - c)])
    return np.ascontiguousarray(comp)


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
        raise ValueError(
            f"out: must be a C-contiguous {rows.dtype} array of shape {rows.shape}, got "
            f"{out.dtype} {out.shape}"
        )
    if np.shares_memory(out, rows):
        raise ValueError("out: must not overlap the parent population")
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
        parents = np.concatenate([_pool.parent_indices(n, key, int(i), 1) for i in special])
        _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts)
    return out, counts


def pair_indices(n: int, seed: int, generation: int) -> np.ndarray:
    """Parents ``(n, 2)`` of every member of pool generation ``generation`` (1-based) of a
    population of ``n``: the counter-based draw of ``pool_generation`` (pairs that leave the
    closed form may later be redrawn there)."""
    if generation < 1:
        raise ValueError(f"generation: must be >= 1, got {generation}")
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    return _pool.parent_indices(n, key, 0, n)


def _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts):
    """First-principles route for doubly degenerate pairs; redraw rank-changing ones."""
    c = rep.n_constraints(dim)
    n = rows.shape[0]
    normal_vec = bm.normal_vector(normal, dim)
    proj, ranks = bm.reference_projectors(rows[parents[:, 0]], rows[parents[:, 1]], normal_vec)
    counts.n_reference += int(special.size)
    good = ranks == c
    if np.any(good):
        out[special[good]] = bm.rows_from_projector(proj[good], c)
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
        raise ValueError(f"generations: the lattice has no pairs left along axis {'xyz'[axis]}")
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


# ------------------------------------------------------------------------------ statistics
def _median_basis(median_entries: np.ndarray, upper, dim: int, m: int) -> np.ndarray:
    """Orthonormal basis ``(m, c)`` of the rank-c eigenspace of the symmetric matrix with upper
    triangle ``median_entries``."""
    med = np.empty((m, m))
    med[upper] = median_entries
    med.T[upper] = med[upper]
    _, vecs = np.linalg.eigh(med)
    return np.ascontiguousarray(vecs[:, -rep.n_constraints(dim) :])


def _reference_points(
    sample: np.ndarray, dim: int, tangentials: np.ndarray, complements: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Basis ``(m, c)`` of the median constraint (the rank-c eigenspace of the elementwise
    median of the sample's projectors) and the chart medians of both charts ``(2, ...)``
    (members with a singular chart left out), from one compiled medians call."""
    rows = np.ascontiguousarray(sample)
    upper = _upper_triangle(rows.shape[-1])
    if dim == 2:
        charts = np.concatenate([tangentials, complements], axis=2)
        columns = _obs.reference_columns_d2(rows, *upper, charts)
    else:
        columns = _obs.reference_columns_d3(rows, *upper, tangentials, complements)
    medians = _refs.column_medians(columns)
    k = upper[0].size
    shape = (2, 2) if dim == 2 else (2, 3, 3)
    refs = medians[k:].reshape(shape)
    return _median_basis(medians[:k], upper, dim, rows.shape[-1]), refs


@functools.lru_cache(maxsize=2)
def _upper_triangle(m: int) -> tuple[np.ndarray, np.ndarray]:
    upper = np.triu_indices(m)
    for arr in upper:
        arr.setflags(write=False)
    return upper


def reference_stride(n: int, dim: int) -> int:
    """Stride of the reference sample (about ``REFERENCE_SAMPLE`` members): a multiple of the
    flag sample's stride, so that the reference sample is part of the flag sample."""
    flag = flag_sample_stride(n, dim)
    return flag * max(1, (n // REFERENCE_SAMPLE) // flag)


def reference_sample(rows: np.ndarray) -> np.ndarray:
    """Deterministic stride sample of about ``REFERENCE_SAMPLE`` members (the members whose
    medians define the reference points)."""
    dim = 2 if rows.shape[-1] == 3 else 3
    return rows[:: reference_stride(rows.shape[0], dim)]


_SCRATCH: dict[str, np.ndarray] = {}


def _scratch(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """Reusable work array: generations of one run have the same size, and fresh 100 MB
    arrays cost more in page faults than the statistics themselves.  Contents are undefined."""
    arr = _SCRATCH.get(name)
    if arr is None or arr.shape != shape or arr.dtype != np.dtype(dtype):
        arr = np.empty(shape, dtype=dtype)
        _SCRATCH[name] = arr
    return arr


def _stat_ranks(n: int, probs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ranks ``(N_KEYS, 2P)`` per key (ascending) and the positions of the ``chi`` and
    ``1 - chi`` ranks in row 0 (``1 - chi`` at rank ``k`` is ``chi`` at rank ``N - 1 - k``)."""
    k = np.clip(np.floor(probs * (n - 1) + 0.5).astype(np.int64), 0, n - 1)
    both = np.concatenate([k, n - 1 - k])
    order = np.argsort(both, kind="stable")
    ranks = np.empty((_obs.N_KEYS, 2 * k.size), dtype=np.int64)
    ranks[0] = both[order]
    ranks[1:] = np.sort(np.concatenate([k, k]))
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    return ranks, where[: k.size], where[k.size :]


#: d = 2 populations larger than this get the join and a separate statistics pass rather than
#: the fused kernel (measured: the fused pass costs more once the gathers leave the caches);
#: d = 3 populations always do.
FUSED_MAX_N_D2: Final = 2**21

#: Half-width of the sample brackets that decide which bins to collect, in sample standard
#: errors of a quantile's rank (a miss costs a second pass, never a wrong result).
BRACKET_Z: Final = 4.0


def _flags_from_sample(
    sample_keys: np.ndarray, ranks: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Binning ``(N_KEYS, 2)`` and bins ``(N_KEYS, WINDOW_BINS)`` to collect: those a member
    sample predicts to hold the requested ranks, with brackets of ``BRACKET_Z`` standard
    errors (the window fitted to the brackets, ``observables.plan_bins``)."""
    s = sample_keys.shape[1]
    p = ranks / max(n - 1, 1)
    if s == n:  # the sample is the population: ranks are known exactly
        lo = hi = ranks
    else:
        centre = p * (s - 1)
        half = BRACKET_Z * np.sqrt(p * (1 - p) * s) + 2.0
        lo = np.clip(np.floor(centre - half), 0, s - 1).astype(np.int64)
        hi = np.clip(np.ceil(centre + half), 0, s - 1).astype(np.int64)
    return _obs.plan_bins(sample_keys, lo, hi, s != n)


def flag_sample_stride(n: int, dim: int) -> int:
    """Stride of the member sample that predicts the bins to collect: ``N / 64`` members
    within ``FLAG_SAMPLE`` (``dim`` is kept for callers; both dimensions use the same rule
    since d = 3 slices its sample from the stored rows)."""
    lo, hi = FLAG_SAMPLE
    size = min(max(n // 64, lo), hi)
    return max(1, n // size)


@dataclass
class _StatSetup:
    """References and collection plan of one population's statistics."""

    dim: int
    n: int
    median_basis: np.ndarray
    tangentials: np.ndarray
    complements: np.ndarray
    columns: np.ndarray
    refs: np.ndarray
    ranks: np.ndarray
    chi_at: np.ndarray
    omc_at: np.ndarray
    probs: np.ndarray
    binning: np.ndarray = field(default_factory=lambda: _obs.COARSE_BINNING)
    flags: np.ndarray | None = None

    @functools.cached_property
    def charts_d2(self) -> np.ndarray:
        return np.ascontiguousarray(
            np.concatenate([self.tangentials, self.complements], axis=2)
        )


def _normal_key(normal: int | np.ndarray) -> int | tuple[float, ...]:
    return int(normal) if np.ndim(normal) == 0 else tuple(float(x) for x in normal)


@functools.lru_cache(maxsize=64)
def _chart_bases(dim: int, own, nxt) -> tuple[np.ndarray, np.ndarray]:
    """Tangential and complement bases ``(2, m, c)``, ``(2, m, m - c)`` of the two charts."""
    normals = [np.array(x) if isinstance(x, tuple) else x for x in (own, nxt)]
    tangentials = np.stack([bm.tangential_basis(nrm, dim) for nrm in normals])
    complements = np.stack([complement_basis(t) for t in tangentials])
    for arr in (tangentials, complements):
        arr.setflags(write=False)
    return tangentials, complements


def _selection_columns(tangentials: np.ndarray, complements: np.ndarray) -> np.ndarray:
    """``(2, 2, 3)``: the component of each signed unit column of the charts' ``T`` and ``N``
    (axis-aligned normals), or -1 for a chart that is not a selection (oblique normals)."""
    out = np.full((2, 2, 3), -1, dtype=np.int64)
    if tangentials.shape[2] != 3:  # d = 2: the charts are dot products, nothing to select
        return out
    for h in range(2):
        bases = (tangentials[h], complements[h])
        if all(np.all(np.count_nonzero(b, axis=0) == 1) and np.all(np.abs(b).max(axis=0) == 1)
               for b in bases):  # fmt: skip
            for j, b in enumerate(bases):
                out[h, j] = np.argmax(np.abs(b), axis=0)
    return out


def _stat_setup(
    sample: np.ndarray,
    flag_sample: np.ndarray,
    n: int,
    dim: int,
    chart_normal: int | np.ndarray,
    next_normal: int | np.ndarray,
    probs: np.ndarray,
) -> _StatSetup:
    """References from the reference sample, then the bins to collect from the keys of the
    flag sample."""
    own, nxt = _normal_key(chart_normal), _normal_key(next_normal)
    tangentials, complements = _chart_bases(dim, own, nxt)
    median_basis, refs = _reference_points(sample, dim, tangentials, complements)
    ranks, chi_at, omc_at = _stat_ranks(n, probs)
    setup = _StatSetup(
        dim, n, median_basis, np.ascontiguousarray(tangentials),
        np.ascontiguousarray(complements), _selection_columns(tangentials, complements), refs,
        ranks, chi_at, omc_at, probs,
    )  # fmt: skip
    setup.binning, setup.flags = _flags_from_sample(_sample_keys(flag_sample, setup), ranks, n)
    return setup


def _sample_keys(sample: np.ndarray, setup: _StatSetup) -> np.ndarray:
    """Keys ``(N_KEYS, s)`` of the flag sample: the statistics pass with every bin collected
    (own buffers: the population's scratch keeps its size)."""
    s = sample.shape[0]
    buffers = (
        np.empty((_obs.N_STAT_CHUNKS, _obs.N_KEYS, _obs.WINDOW_BINS), np.int32),
        np.empty((_obs.N_KEYS, s + _obs.N_STAT_CHUNKS), np.int64),
        np.empty((_obs.N_STAT_CHUNKS, _obs.N_KEYS), np.int64),
        np.empty(_obs.N_STAT_CHUNKS, np.int64),
    )
    every = np.ones((_obs.N_KEYS, _obs.WINDOW_BINS), dtype=np.uint8)
    _, cand, pos, _ = _keys_pass(np.ascontiguousarray(sample), setup, every, buffers)
    return _obs.all_keys(cand, pos, s)


def _pass_buffers(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    hist = _scratch("hist", (_obs.N_STAT_CHUNKS, _obs.N_KEYS, _obs.WINDOW_BINS), np.int32)
    cand = _scratch("cand", (_obs.N_KEYS, n + _obs.N_STAT_CHUNKS), np.int64)
    pos = _scratch("pos", (_obs.N_STAT_CHUNKS, _obs.N_KEYS), np.int64)
    hyper = _scratch("hyper", (_obs.N_STAT_CHUNKS,), np.int64)
    return hist, cand, pos, hyper


def _keys_pass(rows: np.ndarray, setup: _StatSetup, flags: np.ndarray, buffers=None):
    """One statistics pass over stored rows: ``(hist, cand, pos, hyperbolic)``."""
    hist, cand, pos, hyper = _pass_buffers(rows.shape[0]) if buffers is None else buffers
    if setup.dim == 2:
        _obs.keys_pass_d2(
            np.ascontiguousarray(rows[:, 0, :]), np.ascontiguousarray(setup.median_basis[:, 0]),
            setup.charts_d2, setup.refs, setup.binning, flags, hist, cand, pos, hyper,
        )  # fmt: skip
    else:
        _obs.keys_pass_d3(
            rows, setup.tangentials, setup.complements, setup.columns, setup.refs,
            setup.median_basis, setup.binning, flags, hist, cand, pos,
        )  # fmt: skip
        hyper[:] = 0
    return hist, cand, pos, hyper


def _select(setup: _StatSetup, hist, cand, pos, hyper) -> dict[str, np.ndarray | float] | None:
    """Exact statistics from one pass's histograms and candidates; None if a rank was missed."""
    flags = setup.flags
    total, target_bin, target_off, complete = _obs.plan_targets(hist, flags, setup.ranks)
    if not complete:
        return None
    n = setup.n
    chunk_base = _obs.chunk_bases(n, _obs.N_STAT_CHUNKS)
    keys = _obs.select_ranks(
        hist, cand, pos, chunk_base, setup.binning, total, target_bin, target_off
    )
    return _statistics_from_keys(keys, setup, int(hyper.sum()))


def _two_sided(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, 1 - t)`` of two-sided keys (``kernels.observables`` module docs)."""
    low = key < _obs.HALF_BITS
    small = np.where(low, key, 0).view(np.float64)
    large = np.where(low, 0, _obs.TWO_HALF_BITS - key).view(np.float64)
    return np.where(low, small, 1.0 - large), np.where(low, 1.0 - small, large)


def _statistics_from_keys(keys: np.ndarray, setup: _StatSetup, n_hyperbolic: int) -> dict:
    """Observable quantiles from the selected keys (module docs of ``kernels.observables``)."""
    chi, omc = _two_sided(keys[0])
    far, _ = _two_sided(keys[1][::2])  # rows 1..3 hold each rank twice (sorted)
    c = rep.n_constraints(setup.dim)
    spreads = np.sqrt(np.ascontiguousarray(keys[2:, ::2]).view(np.float64))
    out: dict[str, np.ndarray | float] = {
        "chi": chi[setup.chi_at],
        "one_minus_chi": omc[setup.omc_at],
    }
    out["distance_fpa"] = np.sqrt(2.0 * out["chi"])
    out["distance_pressureless"] = np.sqrt(2.0 * out["one_minus_chi"])
    out["distance_median"] = np.sqrt(2.0 * c * far)
    out["chart_spread"] = spreads[0]
    out["next_chart_spread"] = spreads[1]
    if setup.dim == 2:
        frac = n_hyperbolic / setup.n
        out["hyperbolic_fraction"] = frac
        out["compressive_fraction"] = frac
    return out


def _statistics_two_pass(rows: np.ndarray, setup: _StatSetup, hist: np.ndarray) -> dict:
    """Second pass that collects exactly the bins of the requested ranks (known from ``hist``)."""
    flags = _obs.target_flags(hist, setup.ranks)
    setup.flags = flags
    result = _select(setup, *_keys_pass(rows, setup, flags))
    assert result is not None  # the target bins are collected by construction
    return result


def population_statistics(
    rows: np.ndarray,
    dim: int,
    chart_normal: int | np.ndarray,
    next_normal: int | np.ndarray | None = None,
    probs: np.ndarray = QUANTILES,
) -> dict[str, np.ndarray | float]:
    """Per-generation statistics of a population (robust: quantiles, no means).

    Returns a dict with quantile arrays (``len(probs)``) of ``chi``, ``one_minus_chi``,
    ``distance_fpa = sqrt(2 chi)``, ``distance_pressureless = sqrt(2 (1 - chi))`` (projector
    distances to the invariant sets), ``distance_median`` (to the population's median
    constraint), ``chart_spread`` (``|X - X_med|`` in the chart ``Q_tt = I`` of
    ``chart_normal``), ``next_chart_spread`` (the same in the chart of ``next_normal``, the
    normal of the next join: the parent spread of the next generation), and in d = 2 the
    scalars ``hyperbolic_fraction`` and ``compressive_fraction`` (equal in d = 2: a
    positive-definite stress is admissible iff ``det q < 0``).

    Quantiles are exact nearest-rank order statistics.  The reference points (median
    constraint, chart medians) come from a stride sample of ``REFERENCE_SAMPLE`` members; the
    observables of a larger stride sample (``flag_sample_stride``) bracket the requested ranks,
    fix each key's histogram window to the brackets' span and flag the bins to collect; one
    compiled pass histograms every member and collects the members of those bins; a miss
    (rare) costs a second pass.  ``pool_generation_with_statistics`` fuses the pass into the
    join and gives identical results.
    """
    n = rows.shape[0]
    next_normal = chart_normal if next_normal is None else next_normal
    probs = np.ascontiguousarray(probs, dtype=float)
    flag_sample = rows[:: flag_sample_stride(n, dim)]
    setup = _stat_setup(
        reference_sample(rows), flag_sample, n, dim, chart_normal, next_normal, probs
    )
    passed = _keys_pass(rows, setup, setup.flags)
    result = _select(setup, *passed)
    return result if result is not None else _statistics_two_pass(rows, setup, passed[0])


def pool_generation_with_statistics(
    rows: np.ndarray,
    dim: int,
    generation: int,
    seed: int,
    normal: int | np.ndarray,
    next_normal: int | np.ndarray,
    probs: np.ndarray = QUANTILES,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, StepCounts, dict[str, np.ndarray | float]]:
    """``pool_generation`` and ``population_statistics(new, dim, normal, next_normal)``, in d = 2
    in one compiled pass (identical results); ``out`` as in ``pool_generation``.

    d = 2: the flag sample of the new generation is joined first (its members' parents are
    known from the counter-based streams), so that the references and the bins to collect are
    known before the full join; every new member's observables are then computed while its row
    is in cache.  Pairs that leave the closed form, or a missed rank, fall back to the separate
    pass.  Above ``FUSED_MAX_N_D2`` members the join is bound by its random memory accesses and
    a separate streaming pass over the new rows is cheaper than fusing (``bench_pool``), so the
    two are run one after the other.  d = 3: always one after the other; the join's arithmetic
    dominates, so fusing saves no memory traffic worth having, and joining the flag sample
    first costs more than slicing it from the stored rows (measured at N = 10^5 and 10^6).
    """
    n = rows.shape[0]
    probs = np.ascontiguousarray(probs, dtype=float)
    if dim == 3 or n > FUSED_MAX_N_D2:
        out, counts = pool_generation(rows, dim, generation, seed, normal, out)
        return out, counts, population_statistics(out, dim, normal, next_normal, probs)
    tangential = bm.tangential_basis(normal, dim)
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    flag_stride = flag_sample_stride(n, dim)
    members = np.arange(0, n, flag_stride, dtype=np.int64)
    sample = np.empty((members.size,) + rows.shape[1:])
    sample_status = np.empty(members.size, dtype=np.int8)
    out = _output_buffer(rows, out)
    status = np.empty(n, dtype=np.int8)
    tang = np.ascontiguousarray(tangential[:, 0])
    _pool.join_members_d2(
        rows[:, 0, :], members, key, tang, bm.DEGENERATE_TOL, sample[:, 0, :], sample_status
    )
    if np.any(sample_status != _join.STATUS_OK):
        # a sampled pair leaves the closed form: no references before the join; separately
        out, counts = pool_generation(rows, dim, generation, seed, normal, out)
        return out, counts, population_statistics(out, dim, normal, next_normal, probs)
    ref_step = reference_stride(n, dim) // flag_stride
    setup = _stat_setup(sample[::ref_step], sample, n, dim, normal, next_normal, probs)
    hist, cand, pos, hyper = _pass_buffers(n)
    _pool.pool_step_stats_d2(
        rows[:, 0, :], out[:, 0, :], status, key, tang, bm.DEGENERATE_TOL,
        np.ascontiguousarray(setup.median_basis[:, 0]), setup.charts_d2, setup.refs,
        setup.binning, setup.flags, hist, cand, pos, hyper,
    )  # fmt: skip
    counts = StepCounts()
    special = np.flatnonzero(status != _join.STATUS_OK)
    if special.size:
        parents = np.concatenate([_pool.parent_indices(n, key, int(i), 1) for i in special])
        _resolve_special(rows, out, special, parents, normal, dim, generation, seed, counts)
        # members changed after the fused pass: statistics of the final rows, separately
        return out, counts, population_statistics(out, dim, normal, next_normal, probs)
    result = _select(setup, hist, cand, pos, hyper)
    if result is None:
        result = _statistics_two_pass(out, setup, hist)
    return out, counts, result


def lattice_shape(dim: int, n: int) -> tuple[int, ...]:
    """Grid shape ``(L,) * d`` of a lattice with ``n = L^d`` cells, ``L`` a power of 2."""
    side = round(n ** (1.0 / dim))
    if side**dim != n or side < 2 or side & (side - 1):
        raise ValueError(
            f"n: lattice mode needs n = L^{dim} cells with L a power of 2 >= 2, got n = {n}"
        )
    return (side,) * dim


def max_lattice_generations(dim: int, n: int) -> int:
    """Generations until a lattice of ``n`` cells is one cell: ``d log2 L``."""
    return dim * int(math.log2(lattice_shape(dim, n)[0]))
