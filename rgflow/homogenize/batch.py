"""Batches of direct solves: replicas of an ensemble field, homogenised and compared with the rule.

Pure numerics (no printing, no files).  :func:`homogenize_ensemble` draws each replica's field
exactly as the lattice mode draws it (``rgflow.ensembles.draw_ensemble(dim, ensemble, L^d,
seed_r, grid_shape=(L,) * d, **params)``), runs :func:`rgflow.homogenize.solve.homogenize` and
:func:`rgflow.homogenize.solve.hierarchical_rule` on it and returns one labelled
``xarray.Dataset`` (format ``rgflow-homogenize-1``).  :func:`homogenize_field` does the same
for one given field.

Seeds: replica ``r`` of ``homogenize_ensemble(dim, ensemble, L, seed=s, ...)`` uses the seed of
replica ``r`` of the full pool of a scan with seed ``s`` at the lattice point ``(dim, ensemble,
eps, offset, n = L^d)`` (:func:`rgflow.seeds.derive_seed` of the point's
:func:`rgflow.seeds.run_identity`, pool 0 and the replica, as :attr:`rgflow.scan.spec.Task.seed`
derives it; ``offset`` is the ensemble's offset parameter, ``isotropic`` for the FPA ensembles),
so the replica's field is that scan run's field, and ``run_pool(dim, ensemble, L**d, g,
seed=seed_r, mode="lattice", **params)`` starts from it too.  The seeds are stored (coordinate
``replica_seed``).

The number of effective constraints is an output: where it differs from a block's
``c = d(d-1)/2`` the effective constraint is no block constraint, ``rule_distance`` and
``chi_exact`` are NaN there and the count stays in ``n_effective`` (summaries report how many
replicas that excluded, :func:`rule_error_summary`).

Batches go through :func:`rgflow.parallel.map_jobs` (the same worker planning and worker
initialisation as the scan's, spawned local processes, or a dask.distributed scheduler), one
task per replica.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Mapping
from typing import Any, Final

import numpy as np

from rgflow import ensembles as ens
from rgflow import parallel
from rgflow import representation as rep
from rgflow.checks import int_in
from rgflow.errors import InputError
from rgflow.homogenize.dataset import assemble, label
from rgflow.homogenize.solve import (
    DEFAULT_STENCIL,
    EXTRA_BORDERS,
    NULL_TOL,
    RANK_TOL,
    field_rows,
    hierarchical_rule,
    homogenize,
    refine_field,
)
from rgflow.seeds import derive_seed, run_identity

#: Ensembles a batch can draw (the lattice mode's).
BATCH_ENSEMBLES: Final = ens.DRAWN_ENSEMBLES
MAX_REPLICAS: Final = 1024


# ------------------------------------------------------------------------------ seeds
def scan_point_parameters(ensemble: str, params: Mapping[str, Any]) -> tuple[float, float]:
    """``(eps, offset)`` of the scan's grid point that has these ensemble parameters."""
    spec = ens.PARAMETERS[ensemble]
    eps = float(params["eps"]) if "eps" in spec else 0.0
    name = ens.ENSEMBLE_RECORDS[ensemble].offset_parameter
    offset = float(params[name]) if name is not None else 0.0
    return eps, offset


def replica_seeds(
    dim: int, ensemble: str, side: int, seed: int, replicas: int, params: Mapping[str, Any]
) -> list[int]:
    """Seed of each replica: the scan's seed of the same lattice point's full-pool replica."""
    eps, offset = scan_point_parameters(ensemble, params)
    point = run_identity(dim, ensemble, eps, offset, side**dim, "alternating", "lattice")
    return [derive_seed(seed, point, 0, r) for r in range(replicas)]


def draw_field(dim: int, ensemble: str, side: int, seed: int, **params: Any) -> np.ndarray:
    """The lattice mode's field of this seed as full constraints, shape ``(L,)*d + (d,)*4``."""
    return ens.draw_field(dim, ensemble, (side,) * dim, seed, **params)


# ------------------------------------------------------------------------------ one field
def _rule_applies(shape: tuple[int, ...]) -> bool:
    side = shape[0]
    return len(set(shape)) == 1 and side >= 2 and not side & (side - 1)


def solve_field(
    p_field, *, refine: int = 1, keep_solution: bool = False, **solve: Any
) -> dict[str, Any]:
    """Direct solve and rule of one field as plain arrays (picklable; one batch task).

    The rule joins the cells of ``p_field`` (the lattice mode's grid); the direct solve runs on
    the field with each cell refined into ``refine^d`` sub-cells.  With ``keep_solution`` the
    :class:`~rgflow.homogenize.result.Homogenized` itself is kept too (key ``"solution"``).
    """
    dim, shape, _ = field_rows(p_field)
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    fine = refine_field(p_field, refine) if refine != 1 else p_field
    begin = time.perf_counter()
    result = homogenize(fine, **solve)
    seconds = time.perf_counter() - begin
    rows = np.full((m, m), np.nan)
    if result.is_block_constraint:  # the gauge of the rule's rows, comparable row by row
        rows[: result.n_effective] = rep.canonical_rows(rep.p_to_rows(result.p)[None])[0]
    else:
        rows[: result.n_effective] = result.rows
    sv = np.full(m, np.nan)
    k = min(m, result.singular_values.size)
    sv[:k] = result.singular_values[:k]
    out: dict[str, Any] = {
        "n_effective": result.n_effective,
        "n_block": c,
        "projector_effective": np.asarray(result.projector, float),
        "rows_effective": rows,
        "chi_exact": (
            float(rep.isotropic_fraction(result.p)) if result.p is not None else math.nan
        ),
        "singular_values": sv,
        "singular_values_all": np.asarray(result.singular_values, float),
        "rank_gap": float(result.rank_gap),
        "nullity": int(result.nullity),
        "residual": float(result.residual),
        "seconds": seconds,
        "method": result.method,
        "rule_distance": math.nan,
        "projector_rule": np.full((m, m), np.nan),
        "rows_rule": np.full((c, m), np.nan),
        "chi_rule": math.nan,
    }
    if keep_solution:
        out["solution"] = result
    if _rule_applies(shape):
        p_rule = hierarchical_rule(p_field)
        out["projector_rule"] = rep.projector(p_rule)
        out["rows_rule"] = rep.canonical_rows(rep.p_to_rows(p_rule)[None])[0]
        out["chi_rule"] = float(rep.isotropic_fraction(p_rule))
        if result.is_block_constraint:
            out["rule_distance"] = result.distance_to(p_rule)
    return out


def _ensemble_task(job: tuple) -> dict[str, Any]:
    dim, ensemble, side, seed, params, refine, solve, keep = job
    field = draw_field(dim, ensemble, side, seed, **params)
    return solve_field(field, refine=refine, keep_solution=keep, **solve)


# ------------------------------------------------------------------------------ datasets
def _solve_options(solve: Mapping[str, Any]) -> dict[str, Any]:
    allowed = ("method", "stencil", "rank_tol", "null_tol", "borders")
    unknown = sorted(set(solve) - set(allowed))
    if unknown:
        raise InputError(
            f"{unknown[0]}: not an option of the direct solve (allowed: {', '.join(allowed)})"
        )
    return {
        "method": solve.get("method", "auto"),
        "stencil": solve.get("stencil", DEFAULT_STENCIL),
        "rank_tol": solve.get("rank_tol", RANK_TOL),
        "null_tol": solve.get("null_tol", NULL_TOL),
        "borders": solve.get("borders", EXTRA_BORDERS),
    }


def homogenize_ensemble(
    dim: int,
    ensemble: str,
    side: int,
    *,
    replicas: int,
    seed: int,
    refine: int = 1,
    workers: int | None = 1,
    scheduler: str | None = None,
    method: str = "auto",
    stencil: str | None = None,
    rank_tol: float | None = None,
    null_tol: float | None = None,
    borders: int | None = None,
    keep_solution: bool = False,
    **params: Any,
):
    """Direct solve and 2x1 rule of ``replicas`` lattice-mode fields of an ensemble.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : str
        One of :data:`BATCH_ENSEMBLES` (see :mod:`rgflow.ensembles`).
    side : int
        Cells per axis ``L`` (a power of 2 >= 2, the lattice mode's grid).
    replicas : int
        Independent fields (seeds as in the module docstring).
    seed : int
        Batch seed (non-negative, < 2**63).
    refine : int
        Each cell split into ``refine^d`` sub-cells for the direct solve (the rule joins the
        original cells).
    workers, scheduler
        Executor (:func:`rgflow.parallel.map_jobs`): one task per replica.  Default: serial.
    method, stencil, rank_tol, null_tol, borders
        Passed to :func:`rgflow.homogenize.solve.homogenize` (its defaults when None).
    keep_solution : bool
        Also return the first replica's :class:`~rgflow.homogenize.result.Homogenized` (for a
        figure of its solution), as ``(Dataset, Homogenized)``.
    **params
        Ensemble parameters (``eps``, ``isotropic``, ``offset``, ...).

    Returns
    -------
    xarray.Dataset
        Dims ``replica``, ``mandel``, ``mandel2``, ``row``, ``rule_row``, ``singular``;
        variables :data:`VARIABLES` (each with ``description`` and ``units``); provenance in
        ``attrs`` (``homogenize_format``, ``provenance`` JSON, ``seed``, ``rgflow_version``,
        ``start_time``/``end_time``, ``workers``, ``numba_threads``, ``host``).

    Examples
    --------
    >>> ds = homogenize_ensemble(2, "near_fpa", 8, replicas=2, seed=0, eps=0.05)
    >>> ds.n_effective.values.tolist()
    [1, 1]
    """
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in BATCH_ENSEMBLES:
        raise InputError(f"ensemble: unknown {ensemble!r}; allowed: {', '.join(BATCH_ENSEMBLES)}")
    side = int_in("side", side, 2, 4096)
    if side & (side - 1):
        raise InputError(f"side: the lattice mode needs L a power of 2, got {side}")
    replicas = int_in("replicas", replicas, 1, MAX_REPLICAS)
    seed = int_in("seed", seed, 0, 2**63 - 1)
    refine = int_in("refine", refine, 1, 64)
    params = ens.check_parameters(ensemble, params)
    given = {"method": method, "stencil": stencil, "rank_tol": rank_tol, "null_tol": null_tol,
             "borders": borders}  # fmt: skip
    solve = _solve_options({k: v for k, v in given.items() if v is not None})
    seeds = replica_seeds(dim, ensemble, side, seed, replicas, params)
    jobs = [(dim, ensemble, side, s, params, refine, solve, keep_solution and r == 0)
            for r, s in enumerate(seeds)]  # fmt: skip
    n_workers, threads = parallel.plan_workers(len(jobs), workers if scheduler is None else 1)
    start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    results = parallel.map_jobs(_ensemble_task, jobs, workers=workers, scheduler=scheduler)
    run = parallel.run_provenance(start, time.strftime("%Y-%m-%dT%H:%M:%S%z"), n_workers, threads)
    if scheduler is not None:
        run.update(workers="dask", scheduler=scheduler)
    provenance = {
        "dim": dim,
        "ensemble": ensemble,
        "side": side,
        "replicas": replicas,
        "seed": seed,
        "refine": refine,
        "ensemble_params": params,
        **solve,
    }
    attrs = {
        "provenance": json.dumps(provenance, sort_keys=True),
        "seed": seed,
        "dim": dim,
        "ensemble": ensemble,
        "side": side,
        "refine": refine,
        "cells": side**dim,
        "label": label(dim, ensemble, params),
        "ensemble_params": json.dumps(params, sort_keys=True),
        "seeds_convention": "replica r: rgflow.seeds.derive_seed(seed, run_identity(dim, "
        "ensemble, eps, offset, L^d, 'alternating', 'lattice'), 0, r) (the scan's lattice field)",
        "stencil": solve["stencil"],
        "rank_tol": solve["rank_tol"],
        "null_tol": solve["null_tol"],
        **run,
    }
    ds = assemble(results, dim, attrs)
    ds = ds.assign_coords(replica_seed=("replica", np.array(seeds, dtype=np.uint64)))
    return (ds, results[0]["solution"]) if keep_solution else ds


def homogenize_field(p_field, *, refine: int = 1, keep_solution: bool = False, **solve: Any):
    """Direct solve (and the rule, on an ``L^d`` grid with ``L`` a power of 2) of one field.

    The same Dataset as :func:`homogenize_ensemble` with one replica; the rule's variables are
    NaN (attrs ``rule = "not applicable"``) on other grids.  With ``keep_solution``:
    ``(Dataset, Homogenized)``.
    """
    refine = int_in("refine", refine, 1, 64)
    options = _solve_options(solve)
    dim, shape, rows = field_rows(p_field)
    start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    result = solve_field(p_field, refine=refine, keep_solution=keep_solution, **options)
    digest = hashlib.sha256(np.ascontiguousarray(rows).tobytes()).hexdigest()[:16]
    attrs = {
        "provenance": json.dumps({"dim": dim, "shape": list(shape), "refine": refine, **options}),
        "dim": dim,
        "shape": list(shape),
        "cells": int(np.prod(shape)),
        "refine": refine,
        "field_digest": digest,
        "label": f"d={dim} field {'x'.join(map(str, shape))}",
        "rule": "hierarchical 2x1 rule" if _rule_applies(shape) else "not applicable",
        "stencil": options["stencil"],
        "rank_tol": options["rank_tol"],
        "null_tol": options["null_tol"],
        "start_time": start,
    }
    if _rule_applies(shape):
        attrs["side"] = shape[0]
    ds = assemble([result], dim, attrs)
    return (ds, result["solution"]) if keep_solution else ds
