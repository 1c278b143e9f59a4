"""Per-generation statistics of a population of block constraints: pure numerics.

Robust statistics only (quantiles, no means), each an exact nearest-rank order statistic: the
``p``-quantile of ``N`` values is the value of rank ``floor(p (N - 1) + 1/2)`` (0-based).  The
observables (``rgflow.kernels.observables``) are ``chi``, ``1 - chi``, the projector distances
to the invariant sets and to the population's median constraint, and the spreads in the charts
of the own and the next joining normal; in d = 2 also the hyperbolic fraction.

Two routes to the same dict of results:

* :func:`population_statistics`, compiled: reference points from a stride sample, a collection
  plan from a larger stride sample (:func:`plan_statistics`), one histogram pass over the
  members that collects the candidates of the planned bins (``rgflow.kernels.statistics``),
  then an exact selection (:func:`finish_statistics`; a missed rank costs a second pass).
  ``rgflow.pool.step.pool_generation_with_statistics`` fuses the pass into the d = 2 join through
  the same plan and finish.
* :func:`reference_statistics`, plain numpy (explicit sort and rank), for tests.

Work arrays of the passes (tens of bytes per member) belong to the caller: a
:class:`StatisticsWorkspace` reused by the generations of one run (``rgflow.run_pool`` makes
one per run), or fresh arrays per call when none is given.  No module state holds arrays of a
population's size, so concurrent runs in threads share nothing.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.kernels import observables as _obs
from rgflow.kernels import references as _refs
from rgflow.kernels import statistics as _kst

#: Quantile levels of the per-generation statistics.
QUANTILES: Final = np.array([0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99])
#: Members used to estimate the reference points (median constraint, chart medians).
REFERENCE_SAMPLE: Final = 4096
#: Members whose observables predict the histogram bins to collect: ``N / 64`` within
#: these bounds (more members, narrower brackets, fewer members collected).
FLAG_SAMPLE: Final = (4096, 65536)
#: Members whose statistics ``run_pool`` computes by default (``statistics="subsample"``): a
#: stride subsample of at most this many members of each generation; every member when the
#: population is not larger.  Pool members are exchangeable, so a stride subsample is a simple
#: random sample and a reported p-quantile sits at population level p within a standard error
#: of ``sqrt(p (1 - p) (1 - S / N) / S)`` (:func:`quantile_level_error`).
SUBSAMPLE_MEMBERS: Final = 65536
#: Half-width of the sample brackets that decide which bins to collect, in sample standard
#: errors of a quantile's rank (a miss costs a second pass, never a wrong result).
BRACKET_Z: Final = 4.0

# Work arrays of one statistics pass: ``(hist, cand, pos, hyperbolic)`` (a type alias).
PassBuffers = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


# ------------------------------------------------------------------------------ workspace
class StatisticsWorkspace:
    """Work arrays of the statistics passes, owned by the caller (one per run).

    Generations of one run have the same size, and fresh arrays of ~32 bytes per member cost
    more in page faults than the statistics themselves; a workspace keeps them between calls.
    It is not shared: use one per run (per thread).  Contents are undefined between calls.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, np.ndarray] = {}

    def array(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """Work array ``name`` of ``shape`` and ``dtype`` (reused if it has them)."""
        arr = self._arrays.get(name)
        if arr is None or arr.shape != shape or arr.dtype != np.dtype(dtype):
            arr = np.empty(shape, dtype=dtype)
            self._arrays[name] = arr
        return arr

    def pass_buffers(self, n: int) -> PassBuffers:
        """Histograms, candidates and counts of a pass over ``n`` members."""
        k, c, w = _kst.N_KEYS, _kst.N_STAT_CHUNKS, _kst.WINDOW_BINS
        return (
            self.array("hist", (c, k, w), np.int32),
            self.array("cand", (k, n + c), np.int64),
            self.array("pos", (c, k), np.int64),
            self.array("hyper", (c,), np.int64),
        )

    @property
    def nbytes(self) -> int:
        """Bytes held."""
        return sum(arr.nbytes for arr in self._arrays.values())

    def clear(self) -> None:
        """Release every array."""
        self._arrays.clear()


def pass_buffers(n: int, workspace: StatisticsWorkspace | None = None) -> PassBuffers:
    """Work arrays of a pass over ``n`` members: ``workspace``'s, or fresh ones."""
    return (StatisticsWorkspace() if workspace is None else workspace).pass_buffers(n)


# ------------------------------------------------------------------------------ charts, samples
def complement_basis(tangential: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(m, m - c)`` of the complement of the tangential components."""
    m, c = tangential.shape
    u, _, _ = np.linalg.svd(tangential, full_matrices=True)
    comp = u[:, c:]
    # deterministic sign: largest-magnitude entry of each column positive
    big = np.argmax(np.abs(comp), axis=0)
    comp = comp * np.sign(comp[big, np.arange(m - c)])
    return np.ascontiguousarray(comp)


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


def chart_bases(
    dim: int, chart_normal: int | np.ndarray, next_normal: int | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tangential and complement bases ``(2, m, c)``, ``(2, m, m - c)`` of the charts of
    ``chart_normal`` and ``next_normal`` (read-only, cached)."""
    return _chart_bases(dim, _normal_key(chart_normal), _normal_key(next_normal))


def flag_sample_stride(n: int, dim: int) -> int:
    """Stride of the member sample that predicts the bins to collect: ``N / 64`` members
    within ``FLAG_SAMPLE`` (``dim`` is kept for callers; both dimensions use the same rule
    since d = 3 slices its sample from the stored rows)."""
    lo, hi = FLAG_SAMPLE
    size = min(max(n // 64, lo), hi)
    return max(1, n // size)


def subsample_stride(n: int, members: int) -> int:
    """Stride of the statistics subsample of at most ``members`` of ``n`` members."""
    return max(1, -(-n // members))


def stride_subsample(
    rows: np.ndarray, members: int, workspace: StatisticsWorkspace | None = None
) -> np.ndarray:
    """The stride subsample of at most ``members`` of ``rows`` ``(N, c, m)``
    (``rows[::subsample_stride(N, members)]``) as a C-contiguous array: ``workspace``'s buffer
    (reused by the generations of a run) or a new one."""
    return _gathered(rows, subsample_stride(rows.shape[0], members), "subsample", workspace)


def _gathered(
    rows: np.ndarray, stride: int, name: str, workspace: StatisticsWorkspace | None
) -> np.ndarray:
    """``rows[::stride]`` as a C-contiguous array (``workspace``'s buffer ``name`` if given)."""
    n = rows.shape[0]
    shape = (len(range(0, n, stride)),) + rows.shape[1:]
    out = np.empty(shape) if workspace is None else workspace.array(name, shape, float)
    _kst.gather_stride(rows, stride, out)
    return out


def quantile_level_error(n: int, sample: int, probs: np.ndarray = QUANTILES) -> np.ndarray:
    """Standard error of the population level of nearest-rank quantiles at ``probs`` taken
    from a simple random sample of ``sample`` of ``n`` members (0 when it is every member)."""
    probs = np.asarray(probs, dtype=float)
    if sample >= n:
        return np.zeros_like(probs)
    return np.sqrt(probs * (1.0 - probs) * (1.0 - sample / n) / sample)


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


# ------------------------------------------------------------------------------ reference points
@functools.lru_cache(maxsize=2)
def _upper_triangle(m: int) -> tuple[np.ndarray, np.ndarray]:
    upper = np.triu_indices(m)
    for arr in upper:
        arr.setflags(write=False)
    return upper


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


# ------------------------------------------------------------------------------ collection plan
def _stat_ranks(n: int, probs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ranks ``(N_KEYS, 2P)`` per key (ascending) and the positions of the ``chi`` and
    ``1 - chi`` ranks in row 0 (``1 - chi`` at rank ``k`` is ``chi`` at rank ``N - 1 - k``)."""
    k = np.clip(np.floor(probs * (n - 1) + 0.5).astype(np.int64), 0, n - 1)
    both = np.concatenate([k, n - 1 - k])
    order = np.argsort(both, kind="stable")
    ranks = np.empty((_kst.N_KEYS, 2 * k.size), dtype=np.int64)
    ranks[0] = both[order]
    ranks[1:] = np.sort(np.concatenate([k, k]))
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    return ranks, where[: k.size], where[k.size :]


def _flags_from_sample(
    sample_keys: np.ndarray, ranks: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Binning ``(N_KEYS, 2)`` and bins ``(N_KEYS, WINDOW_BINS)`` to collect: those a member
    sample predicts to hold the requested ranks, with brackets of ``BRACKET_Z`` standard
    errors (the window fitted to the brackets, ``kernels.statistics.plan_bins``)."""
    s = sample_keys.shape[1]
    p = ranks / max(n - 1, 1)
    if s == n:  # the sample is the population: ranks are known exactly
        lo = hi = ranks
    else:
        centre = p * (s - 1)
        half = BRACKET_Z * np.sqrt(p * (1 - p) * s) + 2.0
        lo = np.clip(np.floor(centre - half), 0, s - 1).astype(np.int64)
        hi = np.clip(np.ceil(centre + half), 0, s - 1).astype(np.int64)
    return _kst.plan_bins(sample_keys, lo, hi, s != n)


@dataclass
class StatisticsPlan:
    """References and collection plan of one population's statistics
    (:func:`plan_statistics`): what a pass needs, and what the selection needs after it."""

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
    binning: np.ndarray = field(default_factory=lambda: _kst.COARSE_BINNING)
    flags: np.ndarray | None = None

    @functools.cached_property
    def charts_d2(self) -> np.ndarray:
        """d = 2 charts ``(2, 3, 3)``: tangential unit vector and complement basis."""
        return np.ascontiguousarray(np.concatenate([self.tangentials, self.complements], axis=2))

    @functools.cached_property
    def median_row(self) -> np.ndarray:
        """d = 2 median constraint as a unit row ``(3,)``."""
        return np.ascontiguousarray(self.median_basis[:, 0])

    def pass_arguments_d2(self) -> tuple[np.ndarray, ...]:
        """``(median_row, charts, refs, binning, flags)``: the plan's arguments of a d = 2
        pass (``keys_pass_d2``, ``pool_step_stats_d2``)."""
        return self.median_row, self.charts_d2, self.refs, self.binning, self.flags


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


@functools.lru_cache(maxsize=64)
def _cached_selection(dim: int, own, nxt) -> np.ndarray:
    columns = _selection_columns(*_chart_bases(dim, own, nxt))
    columns.setflags(write=False)
    return columns


def _chart_selection(
    dim: int, chart_normal: int | np.ndarray, next_normal: int | np.ndarray
) -> np.ndarray:
    """``_selection_columns`` of the charts of ``chart_normal`` and ``next_normal`` (read-only,
    cached like :func:`chart_bases`: a schedule repeats a few normals)."""
    return _cached_selection(dim, _normal_key(chart_normal), _normal_key(next_normal))


def plan_statistics(
    sample: np.ndarray,
    flag_sample: np.ndarray,
    n: int,
    dim: int,
    chart_normal: int | np.ndarray,
    next_normal: int | np.ndarray,
    probs: np.ndarray = QUANTILES,
) -> StatisticsPlan:
    """References from the reference ``sample``, then the bins to collect from the keys of
    the ``flag_sample``, for a population of ``n`` members.

    Parameters
    ----------
    sample, flag_sample : (s, c, m) float64
        Members of the population (or of the generation about to be joined): the reference
        sample (:func:`reference_sample`) and the flag sample (stride
        :func:`flag_sample_stride`, or the population itself).
    n : int
        Population size.
    dim : {2, 3}
        Space dimension.
    chart_normal, next_normal : int or ndarray
        Normals of the own and the next chart.
    probs : ndarray
        Quantile levels, ascending.

    Returns
    -------
    StatisticsPlan
    """
    tangentials, complements = chart_bases(dim, chart_normal, next_normal)
    median_basis, refs = _reference_points(sample, dim, tangentials, complements)
    ranks, chi_at, omc_at = _stat_ranks(n, probs)
    plan = StatisticsPlan(
        dim, n, median_basis, np.ascontiguousarray(tangentials),
        np.ascontiguousarray(complements), _chart_selection(dim, chart_normal, next_normal), refs,
        ranks, chi_at, omc_at, probs,
    )  # fmt: skip
    plan.binning, plan.flags = _flags_from_sample(_sample_keys(flag_sample, plan), ranks, n)
    return plan


def _sample_keys(sample: np.ndarray, plan: StatisticsPlan) -> np.ndarray:
    """Keys ``(N_KEYS, s)`` of the flag sample: the statistics pass with every bin collected
    (own buffers: a run's workspace keeps the population's size)."""
    s = sample.shape[0]
    every = np.ones((_kst.N_KEYS, _kst.WINDOW_BINS), dtype=np.uint8)
    _, cand, pos, _ = keys_pass(np.ascontiguousarray(sample), plan, every, pass_buffers(s))
    return _kst.all_keys(cand, pos, s)


# ------------------------------------------------------------------------------ pass, selection
def keys_pass(
    rows: np.ndarray, plan: StatisticsPlan, flags: np.ndarray, buffers: PassBuffers
) -> PassBuffers:
    """One statistics pass over stored rows into ``buffers``: ``(hist, cand, pos,
    hyperbolic)``, collecting the members of the bins ``flags``."""
    hist, cand, pos, hyper = buffers
    if plan.dim == 2:
        median_row, charts, refs, binning, _ = plan.pass_arguments_d2()
        _kst.keys_pass_d2(
            np.ascontiguousarray(rows[:, 0, :]), median_row, charts, refs, binning, flags, hist,
            cand, pos, hyper,
        )  # fmt: skip
    else:
        _kst.keys_pass_d3(
            rows, plan.tangentials, plan.complements, plan.columns, plan.refs,
            plan.median_basis, plan.binning, flags, hist, cand, pos,
        )  # fmt: skip
        hyper[:] = 0
    return hist, cand, pos, hyper


def _select(plan: StatisticsPlan, hist, cand, pos, hyper) -> dict[str, np.ndarray | float] | None:
    """Exact statistics from one pass's histograms and candidates; None if a rank was missed."""
    total, target_bin, target_off, complete = _kst.plan_targets(hist, plan.flags, plan.ranks)
    if not complete:
        return None
    chunk_base = _kst.chunk_bases(plan.n, _kst.N_STAT_CHUNKS)
    keys = _kst.select_ranks(
        hist, cand, pos, chunk_base, plan.binning, total, target_bin, target_off
    )
    return _statistics_from_keys(keys, plan, int(hyper.sum()))


def _two_sided(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, 1 - t)`` of two-sided keys (``kernels.statistics`` module docs)."""
    low = key < _kst.HALF_BITS
    small = np.where(low, key, 0).view(np.float64)
    large = np.where(low, 0, _kst.TWO_HALF_BITS - key).view(np.float64)
    return np.where(low, small, 1.0 - large), np.where(low, 1.0 - small, large)


def _statistics_from_keys(keys: np.ndarray, plan: StatisticsPlan, n_hyperbolic: int) -> dict:
    """Observable quantiles from the selected keys (module docs of ``kernels.statistics``)."""
    chi, omc = _two_sided(keys[0])
    far, _ = _two_sided(keys[1][::2])  # rows 1..3 hold each rank twice (sorted)
    c = rep.n_constraints(plan.dim)
    spreads = np.sqrt(np.ascontiguousarray(keys[2:, ::2]).view(np.float64))
    out: dict[str, np.ndarray | float] = {
        "chi": chi[plan.chi_at],
        "one_minus_chi": omc[plan.omc_at],
    }
    out["distance_fpa"] = np.sqrt(2.0 * out["chi"])
    out["distance_pressureless"] = np.sqrt(2.0 * out["one_minus_chi"])
    out["distance_median"] = np.sqrt(2.0 * c * far)
    out["chart_spread"] = spreads[0]
    out["next_chart_spread"] = spreads[1]
    if plan.dim == 2:
        frac = n_hyperbolic / plan.n
        out["hyperbolic_fraction"] = frac
        out["compressive_fraction"] = frac
    return out


def _statistics_two_pass(
    rows: np.ndarray, plan: StatisticsPlan, hist: np.ndarray, buffers: PassBuffers
) -> dict:
    """Second pass that collects exactly the bins of the requested ranks (known from ``hist``,
    read before the pass reuses ``buffers``)."""
    plan.flags = _kst.target_flags(hist, plan.ranks)
    result = _select(plan, *keys_pass(rows, plan, plan.flags, buffers))
    assert result is not None  # the target bins are collected by construction
    return result


def finish_statistics(
    plan: StatisticsPlan, passed: PassBuffers, rows: np.ndarray
) -> dict[str, np.ndarray | float]:
    """The statistics from a pass with ``plan`` over the members ``rows`` (fused into the join
    or separate) that filled ``passed``: the exact selection, or, if the plan missed a
    requested rank, a second pass over ``rows`` (into the same buffers) that collects exactly
    the target bins."""
    result = _select(plan, *passed)
    return result if result is not None else _statistics_two_pass(rows, plan, passed[0], passed)


def population_statistics(
    rows: np.ndarray,
    dim: int,
    chart_normal: int | np.ndarray,
    next_normal: int | np.ndarray | None = None,
    probs: np.ndarray = QUANTILES,
    workspace: StatisticsWorkspace | None = None,
    members: int | None = None,
) -> dict[str, np.ndarray | float]:
    """Per-generation statistics of a population (robust: quantiles, no means).

    Parameters
    ----------
    rows : (N, c, m) float64
        Canonical Mandel rows.
    dim : {2, 3}
        Space dimension.
    chart_normal : int or ndarray
        Normal of the own chart (the join that produced the population).
    next_normal : int or ndarray, optional
        Normal of the next join (default ``chart_normal``).
    probs : ndarray
        Quantile levels, ascending (default ``QUANTILES``).
    workspace : StatisticsWorkspace, optional
        Work arrays to reuse (one per run); fresh ones if not given.
    members : int, optional
        Statistics of the stride subsample of at most that many members
        (:func:`stride_subsample`); default every member.

    Returns
    -------
    dict
        Quantile arrays (``len(probs)``) of ``chi``, ``one_minus_chi``,
        ``distance_fpa = sqrt(2 chi)``, ``distance_pressureless = sqrt(2 (1 - chi))``
        (projector distances to the invariant sets), ``distance_median`` (to the population's
        median constraint), ``chart_spread`` (``|X - X_med|`` in the chart ``Q_tt = I`` of
        ``chart_normal``), ``next_chart_spread`` (the same in the chart of ``next_normal``,
        the normal of the next join: the parent spread of the next generation), and in d = 2
        the scalars ``hyperbolic_fraction`` and ``compressive_fraction`` (equal in d = 2: a
        positive-definite stress is admissible iff ``det q < 0``).

    Notes
    -----
    Quantiles are exact nearest-rank order statistics.  The reference points (median
    constraint, chart medians) come from a stride sample of ``REFERENCE_SAMPLE`` members; the
    observables of a larger stride sample (``flag_sample_stride``) bracket the requested
    ranks, fix each key's histogram window to the brackets' span and flag the bins to
    collect; one compiled pass histograms every member and collects the members of those
    bins; a miss (rare) costs a second pass.  ``pool_generation_with_statistics`` fuses the
    pass into the join and gives identical results; :func:`reference_statistics` is the
    plain-numpy route.
    """
    if members is not None and rows.shape[0] > members:
        rows = stride_subsample(rows, members, workspace)
    n = rows.shape[0]
    next_normal = chart_normal if next_normal is None else next_normal
    probs = np.ascontiguousarray(probs, dtype=float)
    # the reference sample is part of the flag sample (reference_stride): one gathered copy
    flag_stride = flag_sample_stride(n, dim)
    flag_sample = _gathered(rows, flag_stride, "flag_sample", workspace)
    ref_step = reference_stride(n, dim) // flag_stride
    sample = flag_sample if ref_step == 1 else np.ascontiguousarray(flag_sample[::ref_step])
    plan = plan_statistics(sample, flag_sample, n, dim, chart_normal, next_normal, probs)
    passed = keys_pass(rows, plan, plan.flags, pass_buffers(n, workspace))
    return finish_statistics(plan, passed, rows)


# ------------------------------------------------------------------------------ numpy reference
def _nearest_rank(values: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """Nearest-rank quantiles of a 1-d array by an explicit sort."""
    n = values.shape[0]
    k = np.clip(np.floor(probs * (n - 1) + 0.5).astype(np.int64), 0, n - 1)
    return np.sort(values)[k]


def _reference_chart(rows: np.ndarray, tangential: np.ndarray, complement: np.ndarray):
    """Chart coordinates ``X = (Q T)^{-1} (Q N)`` ``(N, c, m - c)`` and a mask of the members
    whose ``Q T`` is regular (``det != 0``)."""
    qt = rows @ tangential
    qn = rows @ complement
    det = np.linalg.det(qt)
    regular = det != 0.0
    x = np.full(qn.shape, np.inf)
    x[regular] = np.linalg.solve(qt[regular], qn[regular])
    return x, regular


def reference_statistics(
    rows: np.ndarray,
    dim: int,
    chart_normal: int | np.ndarray,
    next_normal: int | np.ndarray | None = None,
    probs: np.ndarray = QUANTILES,
) -> dict[str, np.ndarray | float]:
    """The statistics of :func:`population_statistics` in plain numpy: every observable of
    every member, then an explicit sort and the nearest rank.

    The reference points are defined as in the compiled route (the same stride sample,
    :func:`reference_sample`) but computed independently: ``np.median`` of the sample's
    projectors and chart coordinates, ``np.linalg.eigh``, ``np.linalg.solve``.  Per-member
    values differ from the compiled ones by rounding only (other operation orders); an order
    statistic moves by at most the largest per-member difference.  Memory and time are those of
    numpy on ``(N, m, m)`` arrays: meant for tests and small populations.

    Parameters and returns as :func:`population_statistics`.
    """
    rows = np.asarray(rows, dtype=np.float64)
    n, c, m = rows.shape
    next_normal = chart_normal if next_normal is None else next_normal
    probs = np.ascontiguousarray(probs, dtype=float)
    # invariant sets: e = I / sqrt(d) in Mandel coordinates; chi = |P e|^2, 1 - chi = |e - P e|^2;
    # e . Q_a = tr(Q_a) / sqrt(d), the trace summed first (it cancels near the FPA set)
    e = np.zeros(m)
    e[:dim] = 1.0 / np.sqrt(dim)
    overlap = np.sum(rows[:, :, :dim], axis=2) / np.sqrt(dim)  # (N, c)
    chi = np.sum(overlap**2, axis=1)
    if dim == 2:
        # the orthogonal complement of e, (1, -1, 0) / sqrt 2 and (0, 0, 1): no cancellation
        omc = ((rows[:, 0, 0] - rows[:, 0, 1]) / np.sqrt(2.0)) ** 2 + rows[:, 0, 2] ** 2
    else:
        omc = np.sum((e - np.einsum("na,nak->nk", overlap, rows)) ** 2, axis=1)
    # median constraint: rank-c eigenspace of the elementwise median projector of the sample
    sample = rows[:: reference_stride(n, dim)]
    _, vecs = np.linalg.eigh(np.median(np.einsum("nak,nal->nkl", sample, sample), axis=0))
    basis = vecs[:, -c:]
    within = rows @ basis  # (N, c, c)
    residual = rows - within @ basis.T
    # |P - P_med|^2 = 2 |Q (I - P_med)|^2 (near the median) = 2 (c - |Q P_med|^2) (far side)
    far = np.sum(residual**2, axis=(1, 2))
    near = np.sum(within**2, axis=(1, 2))
    dist_median = np.sqrt(2.0 * np.where(far < near, far, c - near))
    # chart spreads around the sample's chart medians (singular charts left out of them)
    tangentials, complements = chart_bases(dim, chart_normal, next_normal)
    spreads = []
    for h in range(2):
        x, regular = _reference_chart(rows, tangentials[h], complements[h])
        sx, sreg = _reference_chart(sample, tangentials[h], complements[h])
        ref = np.median(sx[sreg], axis=0) if np.any(sreg) else np.zeros(x.shape[1:])
        spread = np.full(n, np.inf)
        spread[regular] = np.sqrt(np.sum((x[regular] - ref) ** 2, axis=(1, 2)))
        spreads.append(spread)
    out: dict[str, np.ndarray | float] = {
        "chi": _nearest_rank(chi, probs),
        "one_minus_chi": _nearest_rank(omc, probs),
        "distance_fpa": _nearest_rank(np.sqrt(2.0 * chi), probs),
        "distance_pressureless": _nearest_rank(np.sqrt(2.0 * omc), probs),
        "distance_median": _nearest_rank(dist_median, probs),
        "chart_spread": _nearest_rank(spreads[0], probs),
        "next_chart_spread": _nearest_rank(spreads[1], probs),
    }
    if dim == 2:
        q = rows[:, 0]
        det = q[:, 0] * q[:, 1] - 0.5 * q[:, 2] ** 2  # det of the 2x2 q (Mandel: sqrt 2 q_xy)
        frac = np.count_nonzero(det < 0.0) / n
        out["hyperbolic_fraction"] = frac
        out["compressive_fraction"] = frac
    return out
