"""``run_tree``: the exact engine beside the pool (pure numerics).

The pool draws parents with replacement, so its members come to share ancestors and a law with
a neutral direction drifts and collapses (``rgflow.pool.genealogy``).  The tree route shares
nothing: each of ``members`` top-level blocks is a full binary join tree of ``2^G`` independent
fresh draws, streamed depth first in compiled code (``rgflow.kernels.tree``), so memory grows
with ``G``, not ``2^G``.  Every node at level ``g`` is an independent exact draw of the map's
law at ``g`` (for the schedule's realisation of normals), so every generation gets an i.i.d.
sample: the first ``keep_g`` nodes of each member's level ``g`` (chosen by position, never by
value), at most about ``sample`` nodes per level.  The per-generation statistics are the
pool's (:func:`rgflow.pool.statistics.population_statistics`, the same variables), so plots,
verdicts and studies take either engine.

Leaf ``l`` of member ``b`` is member ``l`` of the ensemble's batch draw under the member's own
key (``kernels.tree.member_key`` of the run key and ``b``): the result is a pure function of
(seed, member, leaf), bit-identical for any number of threads, processes or dask workers, and
equal bit for bit to the materialised tree (:func:`materialised_tree`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import blockmap as bm
from rgflow import ensembles
from rgflow import representation as rep
from rgflow import schedules as sch
from rgflow._version import __version__
from rgflow.checks import int_in
from rgflow.errors import InputError
from rgflow.kernels import join as _join
from rgflow.kernels import tree as _tree
from rgflow.kernels.convert import PAIRS2, PAIRS3
from rgflow.kernels.rng import PURPOSE_TREE, generation_key
from rgflow.parallel import map_jobs
from rgflow.pool.result import QUANTILE_MEDIAN, statistics_dataset
from rgflow.pool.statistics import population_statistics
from rgflow.pool.step import normal_as_vector

#: Nodes kept per generation by default (about; a multiple of ``members`` is kept).
DEFAULT_SAMPLE: Final = 16384
#: Largest ``G`` (leaf indices and counts stay far inside int64; 2^40 leaves per member is
#: about a day per member on one core).
MAX_GENERATIONS: Final = 40


@dataclass
class TreeResult:
    """Result of :func:`run_tree`.

    Attributes
    ----------
    stats : xarray.Dataset
        Per-generation statistics (the pool's variables, ``rgflow.pool.result``), plus
        ``n_nodes`` (nodes of the level: ``members 2^(G-g)``) and ``n_dropped`` (nodes whose
        own join failed); provenance in ``attrs`` (``engine = "tree"``).
    samples : list of numpy.ndarray
        Per generation, the kept nodes as canonical rows ``(k, c, m)`` (dropped ones
        removed), member by member in node order.
    sample_members : list of numpy.ndarray
        Per generation, the top-level member each kept node belongs to (members are
        independent: the unit of a resampling error).
    """

    stats: xr.Dataset
    samples: list[np.ndarray]
    params: dict[str, Any] = field(default_factory=dict)
    sample_members: list[np.ndarray] = field(default_factory=list)


def keep_per_member(members: int, generations: int, sample: int) -> np.ndarray:
    """Nodes kept per member at each level: ``min(2^(G-g), ceil(sample / members))``."""
    per = max(1, -(-sample // members))
    return np.array([min(2 ** (generations - g), per) for g in range(generations + 1)],
                    dtype=np.int64)


def _tangentials(dim: int, schedule: str, generations: int, seed: int,
                 normal: int | None) -> tuple[np.ndarray, list]:
    law = sch.schedule(schedule)
    normals = [law.normal(dim, max(g, 1), seed, normal)
               for g in range(generations + 2)]
    if dim == 2:
        tang = np.zeros((generations + 1, 3))
        for g in range(1, generations + 1):
            tang[g] = bm.tangential_basis(normals[g], dim)[:, 0]
    else:
        tang = np.zeros((generations + 1, 6, 3))
        for g in range(1, generations + 1):
            tang[g] = bm.tangential_basis(normals[g], dim)
    return np.ascontiguousarray(tang), normals


@dataclass(frozen=True)
class _Chunk:
    """One slice of members: what a worker (local or dask) needs to stream it."""

    dim: int
    law: int
    base: np.ndarray
    eps: float
    isotropic: float
    mask: np.ndarray
    key: int
    first: int
    count: int
    generations: int
    tangentials: np.ndarray
    keep: np.ndarray


def _stream_chunk(chunk: _Chunk) -> tuple[np.ndarray, np.ndarray]:
    """Kept nodes ``(count, G + 1, K, c, m)`` and drops ``(count, G + 1)`` of one chunk."""
    c, m = rep.n_constraints(chunk.dim), rep.n_components(chunk.dim)
    width = int(chunk.keep.max())
    sample = np.full((chunk.count, chunk.generations + 1, width, c, m), np.nan)
    dropped = np.zeros((chunk.count, chunk.generations + 1), dtype=np.int64)
    pairs = PAIRS2 if chunk.dim == 2 else PAIRS3
    key = np.uint64(chunk.key)
    if chunk.dim == 2:
        _tree.tree_d2(chunk.law, chunk.base, chunk.eps, chunk.isotropic, chunk.mask, pairs, key,
                      chunk.first, chunk.generations, chunk.tangentials, bm.DEGENERATE_TOL,
                      chunk.keep, sample, dropped)
    else:
        _tree.tree_d3(chunk.law, chunk.base, chunk.eps, chunk.isotropic, chunk.mask, pairs, key,
                      chunk.first, chunk.generations, chunk.tangentials, bm.DEGENERATE_TOL,
                      rep.RANK_TOL, chunk.keep, sample, dropped)
    return sample, dropped


def _check(dim, ensemble, members, generations, sample, chunks):
    if isinstance(dim, bool) or dim not in (2, 3):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in ensembles.LEAF_LAWS:
        raise InputError(f"ensemble: the tree route draws independent leaves of one law: "
                         f"expected one of {', '.join(ensembles.LEAF_LAWS)}, got {ensemble!r}")
    int_in("members", members, 2)  # the top level needs two nodes for its statistics
    int_in("generations", generations, 0, MAX_GENERATIONS)
    int_in("sample", sample, 1)
    if chunks is not None:
        int_in("chunks", chunks, 1, members)


def run_tree(
    dim: int,
    ensemble: str,
    members: int,
    generations: int,
    *,
    seed: int,
    schedule: str = "alternating",
    normal: int | None = None,
    sample: int = DEFAULT_SAMPLE,
    scheduler: str | None = None,
    chunks: int | None = None,
    schedule_seed: int | None = None,
    **ensemble_params: Any,
) -> TreeResult:
    """Iterate the map's law exactly: ``members`` join trees of ``2^generations`` fresh draws.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : {"near_pressureless", "near_fpa", "fpa_random_axes", "gaussian"}
        The law of the leaves (:mod:`rgflow.ensembles`; ``ensemble_params`` as there).
    members : int
        Top-level blocks (trees); generation ``g`` has ``members 2^(G-g)`` nodes.
    generations : int
        ``G`` (at most :data:`MAX_GENERATIONS`): a top-level block holds ``2^G`` grains.
    seed : int
        Seed of the leaves and of the schedule's normals.
    schedule : {"alternating", "fixed", "random_axis", "random_direction"}
        One normal per generation, as in :func:`rgflow.run_pool` with the same seed.
    normal : int, optional
        Axis index for ``schedule="fixed"``.
    sample : int
        Nodes kept per generation, about (``ceil(sample / members)`` per member, fewer where
        a level has fewer): the statistics' sample.
    scheduler : str, optional
        Address of a dask.distributed scheduler: the members are split into ``chunks`` and
        streamed on its workers (bit-identical to a local run).
    chunks : int, optional
        Slices of members (default: one locally, ``min(members, 64)`` with a scheduler).
    schedule_seed : int, optional
        Seed of the schedule's random normals (default ``seed``); a pool run with the same
        ``schedule_seed`` sees the same normals.
    **ensemble_params
        Parameters of the ensemble.

    Returns
    -------
    TreeResult
    """
    _check(dim, ensemble, members, generations, sample, chunks)
    sch.check_schedule(schedule, dim, "pool", normal)
    int_in("seed", seed, 0, 2**63 - 1)
    values = ensembles.check_parameters(ensemble, ensemble_params)
    law, base, eps, isotropic, mask = ensembles.leaf_law(dim, ensemble, values)
    normals_seed = seed if schedule_seed is None else int_in("schedule_seed", schedule_seed, 0,
                                                              2**63 - 1)
    tangentials, normals = _tangentials(dim, schedule, generations, normals_seed, normal)
    keep = keep_per_member(members, generations, sample)
    key = int(generation_key(seed, PURPOSE_TREE, 0))
    n_chunks = chunks or (min(members, 64) if scheduler is not None else 1)
    bounds = [members * i // n_chunks for i in range(n_chunks + 1)]
    jobs = [_Chunk(dim, law, np.ascontiguousarray(base), eps, isotropic, mask, key, lo, hi - lo,
                   generations, tangentials, keep)
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True) if hi > lo]
    parts = map_jobs(_stream_chunk, jobs, workers=1, scheduler=scheduler)
    kept = np.concatenate([p[0] for p in parts], axis=0)
    dropped = np.concatenate([p[1] for p in parts], axis=0).sum(axis=0)
    provenance = {
        "engine": "tree", "dim": dim, "ensemble": ensemble, "members": members,
        "generations": generations, "seed": seed, "schedule": schedule, "normal": normal,
        "sample": sample, "schedule_seed": normals_seed, "ensemble_params": values,
        "rgflow_version": __version__,
    }
    return _result(kept, dropped, keep, dim, normals, provenance)


def _level_rows(kept: np.ndarray, keep: np.ndarray, g: int) -> tuple[np.ndarray, np.ndarray]:
    rows = kept[:, g, : keep[g]].reshape((-1,) + kept.shape[3:])
    good = np.isfinite(rows[:, 0, 0])
    owner = np.repeat(np.arange(kept.shape[0]), keep[g])
    return np.ascontiguousarray(rows[good]), owner[good]


def _result(kept, dropped, keep, dim, normals, provenance) -> TreeResult:
    members, generations = kept.shape[0], kept.shape[1] - 1
    records: dict[str, list] = {}
    samples, owners = [], []
    for g in range(generations + 1):
        rows, owner = _level_rows(kept, keep, g)
        samples.append(rows)
        owners.append(owner)
        own, nxt = normals[max(g, 1)], normals[g + 1]
        if rows.shape[0] < 2:
            raise InputError(f"sample: generation {g} keeps {rows.shape[0]} valid nodes; "
                             "raise members or sample")
        stats = population_statistics(rows, dim, own, nxt)
        parents = records.get("next_chart_spread")
        stats["parent_chart_spread"] = float(parents[-1][QUANTILE_MEDIAN]) if parents else math.nan
        stats["n_members"] = rows.shape[0]
        stats["n_reference"] = 0
        stats["n_redrawn"] = 0
        stats["normal"] = normal_as_vector(own, dim)
        for name, value in stats.items():
            records.setdefault(name, []).append(np.asarray(value))
    ds = statistics_dataset(records, provenance, dim)
    gens = np.arange(generations + 1)
    ds["n_nodes"] = (("generation",), (members * 2.0 ** (generations - gens)))
    ds["n_nodes"].attrs["description"] = "nodes of the level (members x 2^(G-g)), each an " \
        "independent draw of the law at g"
    ds["n_dropped"] = (("generation",), dropped.astype(float))
    ds["n_dropped"].attrs["description"] = "nodes whose own join failed (both blocks " \
        "degenerate or rank lost); they and their ancestors are left out"
    ds["n_members"].attrs["description"] = "nodes in the statistics' sample"
    ds.attrs["statistics_members"] = int(ds["n_members"].min())
    return TreeResult(stats=ds, samples=samples, params=provenance, sample_members=owners)


def materialised_tree(
    dim: int,
    ensemble: str,
    members: int,
    generations: int,
    *,
    seed: int,
    schedule: str = "alternating",
    normal: int | None = None,
    **ensemble_params: Any,
) -> list[np.ndarray]:
    """Every node of every level, ``(members 2^(G-g), c, m)`` per generation, by batch draws and
    batch joins of whole levels (memory ``2^G``): the reference of :func:`run_tree`.

    Dropped nodes (and their ancestors) have NaN rows.  For tests and small ``G``.
    """
    _check(dim, ensemble, members, generations, 1, None)
    if members * 2**generations > 2**24:
        raise InputError("generations: the materialised tree holds members * 2^generations "
                         "leaves; keep it below 2^24")
    values = ensembles.check_parameters(ensemble, ensemble_params)
    tangentials, _ = _tangentials(dim, schedule, generations, seed, normal)
    key = generation_key(seed, PURPOSE_TREE, 0)
    leaves = []
    for b in range(members):
        raw = ensembles.draw_raw(dim, ensemble, 2**generations,
                                 np.uint64(_tree.tree_member_key(key, np.int64(b))),
                                 values)
        leaves.append(_canonical_or_nan(raw))
    level = np.concatenate(leaves)
    out = [level]
    for g in range(1, generations + 1):
        a, b = np.ascontiguousarray(level[0::2]), np.ascontiguousarray(level[1::2])
        joined = np.empty_like(a)
        status = np.empty(a.shape[0], dtype=np.int8)
        if dim == 2:
            res = np.empty((a.shape[0], 3))
            _join.join_batch_d2(np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(b[:, 0]),
                                tangentials[g], res, status, bm.DEGENERATE_TOL)
            joined[:, 0] = res
        else:
            _join.join_batch_d3(a, b, tangentials[g], joined, status, bm.DEGENERATE_TOL,
                                rep.RANK_TOL)
        bad = (status != _join.STATUS_OK) | ~np.isfinite(a[:, 0, 0]) | ~np.isfinite(b[:, 0, 0])
        joined[bad] = np.nan
        level = joined
        out.append(level)
    return out


def _canonical_or_nan(raw: np.ndarray) -> np.ndarray:
    flat = np.ascontiguousarray(raw)
    flat[~rep.canonicalise_in_place(flat)] = np.nan
    return flat


__all__ = ["DEFAULT_SAMPLE", "MAX_GENERATIONS", "TreeResult", "keep_per_member",
           "materialised_tree", "run_tree"]

