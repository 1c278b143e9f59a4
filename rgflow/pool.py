"""Pool method (population dynamics) and hierarchical lattice mode: pure numerics.

A population of canonical Mandel rows stands for the distribution of block constraints at one
scale.  One generation of the pool forms N new members, each the join of two members of the
previous generation drawn with replacement; one generation of the lattice joins neighbouring
cells along one axis and halves the grid.  Everything random is counter-based (see
``rgflow.kernels.rng``): a generation is a function of (seed, generation) only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.kernels import join as _join
from rgflow.kernels import pool as _pool
from rgflow.kernels import rng as _rng
from rgflow.kernels.quantiles import N_BINS, select_with_histogram

SCHEDULES: Final = ("alternating", "fixed", "random_axis", "random_direction")
MODES: Final = ("pool", "lattice")
#: Quantile levels of the per-generation statistics.
QUANTILES: Final = np.array([0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99])
#: Members used to estimate the reference points (median constraint, chart median).
REFERENCE_SAMPLE: Final = 4096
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


def pool_generation(
    rows: np.ndarray, dim: int, generation: int, seed: int, normal: int | np.ndarray
) -> tuple[np.ndarray, StepCounts]:
    """One pool generation: ``N`` joins of random pairs (with replacement) across ``normal``."""
    n = rows.shape[0]
    tangential = bm.tangential_basis(normal, dim)
    key = _rng.generation_key(seed, _rng.PURPOSE_PAIRS, generation)
    out = np.empty_like(rows)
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
def _median_constraint(sample: np.ndarray, dim: int) -> np.ndarray:
    """Orthonormal basis ``(m, c)`` of the rank-c eigenspace of the elementwise median of the
    sample's projectors (the population's median constraint)."""
    proj = np.einsum("nak,nal->nkl", sample, sample)
    m = proj.shape[-1]
    med = _pool.columnwise_median(np.ascontiguousarray(proj.reshape(-1, m * m))).reshape(m, m)
    _, vecs = np.linalg.eigh(med)
    return np.ascontiguousarray(vecs[:, -rep.n_constraints(dim) :])


def _chart_median(
    sample: np.ndarray, dim: int, tangential: np.ndarray, complement: np.ndarray
) -> np.ndarray:
    """Elementwise median of the sample's chart coordinates (members with a finite chart)."""
    coords = chart_coordinates(sample, dim, tangential, complement)
    finite = np.all(np.isfinite(coords.reshape(coords.shape[0], -1)), axis=1)
    if not np.any(finite):
        return np.zeros(coords.shape[1:])
    kept = np.ascontiguousarray(coords[finite].reshape(int(np.count_nonzero(finite)), -1))
    return _pool.columnwise_median(kept).reshape(coords.shape[1:])


def reference_sample(rows: np.ndarray) -> np.ndarray:
    """Deterministic stride sample of at most ``REFERENCE_SAMPLE`` members."""
    stride = max(1, rows.shape[0] // REFERENCE_SAMPLE)
    return rows[::stride]


def chart_coordinates(
    rows: np.ndarray, dim: int, tangential: np.ndarray, complement: np.ndarray
) -> np.ndarray:
    """Coordinates ``X = Q_tt^{-1} Q_N`` in the chart of a normal (``(N, 2)`` or ``(N, 3, 3)``).

    In this chart the join is the arithmetic mean of the two blocks' coordinates.
    """
    if dim == 2:
        out = np.empty((rows.shape[0], 2))
        _pool.chart_coordinates_d2(
            np.ascontiguousarray(rows[:, 0, :]),
            np.ascontiguousarray(tangential[:, 0]),
            complement,
            out,
        )
    else:
        out = np.empty((rows.shape[0], 3, 3))
        _pool.chart_coordinates_d3(rows, tangential, complement, out)
    return out


_SCRATCH: dict[str, np.ndarray] = {}


def _scratch(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """Reusable work array: generations of one run have the same size, and fresh 100 MB
    arrays cost more in page faults than the statistics themselves.  Contents are undefined."""
    arr = _SCRATCH.get(name)
    if arr is None or arr.shape != shape or arr.dtype != np.dtype(dtype):
        arr = np.empty(shape, dtype=dtype)
        _SCRATCH[name] = arr
    return arr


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
    positive-definite stress is admissible iff ``det q < 0``).  One compiled pass computes the
    observables and their histograms; the medians of the references (median constraint, chart
    medians) come from a stride sample of ``REFERENCE_SAMPLE`` members.
    """
    n = rows.shape[0]
    next_normal = chart_normal if next_normal is None else next_normal
    sample = reference_sample(rows)
    basis = _median_constraint(sample, dim)
    tangentials = [bm.tangential_basis(nrm, dim) for nrm in (chart_normal, next_normal)]
    complements = [complement_basis(t) for t in tangentials]
    refs = np.stack(
        [_chart_median(sample, dim, t, c) for t, c in zip(tangentials, complements, strict=True)]
    )
    values = _scratch("values", (_pool.N_OBSERVABLES, n), np.float64)
    bits = values.view(np.int64)
    hist = _scratch("hist", (_pool.N_STAT_CHUNKS, _pool.N_OBSERVABLES, N_BINS), np.int64)
    out: dict[str, np.ndarray | float] = {}
    if dim == 2:
        charts = np.stack(
            [np.concatenate([t, c], axis=1) for t, c in zip(tangentials, complements, strict=True)]
        )
        hyper = _scratch("hyperbolic", (n,), np.bool_)
        _pool.observables_d2(
            np.ascontiguousarray(rows[:, 0, :]),
            np.ascontiguousarray(charts),
            refs,
            np.ascontiguousarray(basis[:, 0]),
            values,
            bits,
            hist,
            hyper,
        )
        frac = float(np.count_nonzero(hyper)) / n
        out["hyperbolic_fraction"] = frac
        out["compressive_fraction"] = frac
    else:
        _pool.observables_d3(
            rows,
            np.ascontiguousarray(np.stack(tangentials)),
            np.ascontiguousarray(np.stack(complements)),
            refs,
            basis,
            values,
            bits,
            hist,
        )
    qs = select_with_histogram(values, bits, hist, np.ascontiguousarray(probs, dtype=float))
    out["chi"] = qs[0]
    out["one_minus_chi"] = qs[1]
    out["distance_fpa"] = np.sqrt(2.0 * qs[0])
    out["distance_pressureless"] = np.sqrt(2.0 * qs[1])
    out["distance_median"] = qs[2]
    out["chart_spread"] = qs[3]
    out["next_chart_spread"] = qs[4]
    return out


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
