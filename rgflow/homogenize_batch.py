"""Batches of direct solves: replicas of an ensemble field, homogenised and compared with the rule.

Pure numerics (no printing, no files).  :func:`homogenize_ensemble` draws each replica's field
exactly as the lattice mode draws it (``rgflow.ensembles.draw_ensemble(dim, ensemble, L^d,
seed_r, grid_shape=(L,) * d, **params)``), runs :func:`rgflow.homogenize.homogenize` and
:func:`rgflow.homogenize.hierarchical_rule` on it and returns one labelled
``xarray.Dataset`` (format ``rgflow-homogenize-1``).  :func:`homogenize_field` does the same
for one given field.

Seeds: replica ``r`` of ``homogenize_ensemble(dim, ensemble, L, seed=s, ...)`` uses the seed
of replica ``r`` of the full pool of a scan with seed ``s`` at the lattice point
``(dim, ensemble, eps, offset, n = L^d)`` (:attr:`rgflow.scan.Task.seed`; ``offset`` is the
ensemble's offset parameter, ``isotropic`` for the FPA ensembles), so the replica's field is
that scan run's field, and ``run_pool(dim, ensemble, L**d, g, seed=seed_r, mode="lattice",
**params)`` starts from it too.  The seeds are stored (coordinate ``replica_seed``).

The number of effective constraints is an output: where it differs from a block's
``c = d(d-1)/2`` the effective constraint is no block constraint, ``rule_distance`` and
``chi_exact`` are NaN there and the count stays in ``n_effective`` (summaries report how many
replicas that excluded, :func:`rule_error_summary`).

Batches go through the scan's executor (:mod:`rgflow.execution`: the same worker planning and
worker initialisation, spawned local processes, or a dask.distributed scheduler), one task per
replica.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

from rgflow import ensembles as ens
from rgflow import execution
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize import (
    DEFAULT_STENCIL,
    EXTRA_BORDERS,
    NULL_TOL,
    RANK_TOL,
    field_rows,
    hierarchical_rule,
    homogenize,
    refine_field,
)

HOMOGENIZE_FORMAT: Final = "rgflow-homogenize-1"
#: Ensembles a batch can draw (the lattice mode's).
BATCH_ENSEMBLES: Final = ("near_pressureless", "near_fpa", "fpa_random_axes", "gaussian",
                          "staggered")  # fmt: skip
MAX_REPLICAS: Final = 1024

#: name -> (description, units) of every data variable.
VARIABLES: Final[dict[str, tuple[str, str]]] = {
    "n_effective": ("number of effective constraint equations of the direct solve", "1"),
    "n_block": ("number of constraints of one block, c = d(d-1)/2", "1"),
    "rule_distance": (
        "projector distance |P_eff - P_rule| between the direct solve and the hierarchical 2x1 "
        "rule (NaN where n_effective != n_block or the rule does not apply)",
        "1",
    ),
    "projector_effective": ("orthogonal projector onto the effective constraint (Mandel)", "1"),
    "projector_rule": ("orthogonal projector of the hierarchical 2x1 rule's constraint", "1"),
    "rows_effective": (
        "Mandel rows of the effective constraint, canonical gauge as the rule's when "
        "n_effective == n_block, else orthonormal (NaN padded to m rows)",
        "1",
    ),
    "rows_rule": ("canonical Mandel rows of the rule's constraint", "1"),
    "chi_exact": (
        "isotropic fraction chi of the effective constraint (NaN where n_effective != n_block)",
        "1",
    ),
    "chi_rule": ("isotropic fraction chi of the rule's constraint", "1"),
    "singular_values": (
        "normalised singular values of the effective matrix (NaN padded); n_effective counts "
        "those above attrs rank_tol",
        "1",
    ),
    "rank_gap": (
        "smallest kept over largest dropped singular value (inf: nothing dropped)",
        "1",
    ),
    "nullity": ("dimension of the null space of the discrete operator", "1"),
    "residual": ("relative residual of the null vectors (or least-squares solves)", "1"),
    "seconds": ("wall time of the direct solve of this replica", "s"),
}


# ------------------------------------------------------------------------------ seeds
def scan_point_parameters(ensemble: str, params: Mapping[str, Any]) -> tuple[float, float]:
    """``(eps, offset)`` of the scan's grid point that has these ensemble parameters."""
    from rgflow import scan as sc

    spec = ens.PARAMETERS[ensemble]
    eps = float(params["eps"]) if "eps" in spec else 0.0
    name = sc.OFFSET_PARAMETER.get(ensemble)
    offset = float(params[name]) if name is not None else 0.0
    return eps, offset


def replica_seeds(
    dim: int, ensemble: str, side: int, seed: int, replicas: int, params: Mapping[str, Any]
) -> list[int]:
    """Seed of each replica: the scan's seed of the same lattice point's full-pool replica."""
    from rgflow import scan as sc

    eps, offset = scan_point_parameters(ensemble, params)
    point = sc.GridPoint(dim, ensemble, eps, offset, side**dim, "alternating", "lattice")
    return [sc.Task(point, 0, r, 0, seed).seed for r in range(replicas)]


def draw_field(dim: int, ensemble: str, side: int, seed: int, **params: Any) -> np.ndarray:
    """The lattice mode's field of this seed as full constraints, shape ``(L,)*d + (d,)*4``."""
    rows = ens.draw_ensemble(dim, ensemble, side**dim, seed, grid_shape=(side,) * dim, **params)
    flat = rows.reshape((-1,) + rows.shape[-2:])
    return rep.rows_to_p(flat).reshape((side,) * dim + (dim,) * 4)


# ------------------------------------------------------------------------------ one field
def _rule_applies(shape: tuple[int, ...]) -> bool:
    side = shape[0]
    return len(set(shape)) == 1 and side >= 2 and not side & (side - 1)


def solve_field(p_field, *, refine: int = 1, **solve: Any) -> dict[str, Any]:
    """Direct solve and rule of one field as plain arrays (picklable; one batch task).

    The rule joins the cells of ``p_field`` (the lattice mode's grid); the direct solve runs on
    the field with each cell refined into ``refine^d`` sub-cells.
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
    if _rule_applies(shape):
        p_rule = hierarchical_rule(p_field)
        out["projector_rule"] = rep.projector(p_rule)
        out["rows_rule"] = rep.canonical_rows(rep.p_to_rows(p_rule)[None])[0]
        out["chi_rule"] = float(rep.isotropic_fraction(p_rule))
        if result.is_block_constraint:
            out["rule_distance"] = result.distance_to(p_rule)
    return out


def _ensemble_task(job: tuple) -> dict[str, Any]:
    dim, ensemble, side, seed, params, refine, solve = job
    return solve_field(draw_field(dim, ensemble, side, seed, **params), refine=refine, **solve)


# ------------------------------------------------------------------------------ datasets
def _check_int(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise InputError(f"{name}: must be in [{low}, {high}], got {value}")
    return int(value)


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


def assemble(results: Sequence[Mapping[str, Any]], dim: int, attrs: Mapping[str, Any]):
    """The labelled Dataset of per-replica results (format ``rgflow-homogenize-1``)."""
    import xarray as xr

    from rgflow import __version__

    scalars = ("n_effective", "n_block", "rule_distance", "chi_exact", "chi_rule", "rank_gap",
               "nullity", "residual", "seconds")  # fmt: skip
    variables: dict[str, Any] = {}
    for name in scalars:
        dtype = int if name in ("n_effective", "n_block", "nullity") else float
        variables[name] = (("replica",), np.array([r[name] for r in results], dtype=dtype))
    for name, dims in (
        ("projector_effective", ("replica", "mandel", "mandel2")),
        ("projector_rule", ("replica", "mandel", "mandel2")),
        ("rows_effective", ("replica", "row", "mandel")),
        ("rows_rule", ("replica", "rule_row", "mandel")),
        ("singular_values", ("replica", "singular")),
    ):
        variables[name] = (dims, np.stack([np.asarray(r[name], float) for r in results]))
    m = rep.n_components(dim)
    coords = {
        "replica": np.arange(len(results)),
        "mandel": np.arange(m),
        "mandel2": np.arange(m),
        "row": np.arange(m),
        "rule_row": np.arange(rep.n_constraints(dim)),
        "singular": np.arange(m),
    }
    ds = xr.Dataset(variables, coords=coords)
    for name, (text, units) in VARIABLES.items():
        if name in ds.variables:
            ds[name].attrs["description"] = text
            ds[name].attrs["units"] = units
    ds.attrs.update(
        {
            "homogenize_format": HOMOGENIZE_FORMAT,
            "rgflow_version": __version__,
            "method": results[0]["method"] if results else "",
            "n_excluded": int(sum(r["n_effective"] != r["n_block"] for r in results)),
        }
    )
    ds.attrs.update({k: v for k, v in attrs.items() if v is not None})
    return ds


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
        Executor (:func:`rgflow.execution.map_jobs`): one task per replica.  Default: serial.
    method, stencil, rank_tol, null_tol, borders
        Passed to :func:`rgflow.homogenize.homogenize` (its defaults when None).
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
    from rgflow import scan_io

    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in BATCH_ENSEMBLES:
        raise InputError(f"ensemble: unknown {ensemble!r}; allowed: {', '.join(BATCH_ENSEMBLES)}")
    side = _check_int("side", side, 2, 4096)
    if side & (side - 1):
        raise InputError(f"side: the lattice mode needs L a power of 2, got {side}")
    replicas = _check_int("replicas", replicas, 1, MAX_REPLICAS)
    seed = _check_int("seed", seed, 0, 2**63 - 1)
    refine = _check_int("refine", refine, 1, 64)
    params = ens.check_parameters(ensemble, params)
    given = {"method": method, "stencil": stencil, "rank_tol": rank_tol, "null_tol": null_tol,
             "borders": borders}  # fmt: skip
    solve = _solve_options({k: v for k, v in given.items() if v is not None})
    seeds = replica_seeds(dim, ensemble, side, seed, replicas, params)
    jobs = [(dim, ensemble, side, s, params, refine, solve) for s in seeds]
    n_workers, threads = execution.plan_workers(len(jobs), workers if scheduler is None else 1)
    start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    results = execution.map_jobs(_ensemble_task, jobs, workers=workers, scheduler=scheduler)
    run = scan_io.run_provenance(start, time.strftime("%Y-%m-%dT%H:%M:%S%z"), n_workers, threads)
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
        "seeds_convention": "replica r: rgflow.scan.Task(GridPoint(dim, ensemble, eps, offset, "
        "L^d, 'alternating', 'lattice'), 0, r, 0, seed).seed (the scan's lattice field)",
        "stencil": solve["stencil"],
        "rank_tol": solve["rank_tol"],
        "null_tol": solve["null_tol"],
        **run,
    }
    ds = assemble(results, dim, attrs)
    return ds.assign_coords(replica_seed=("replica", np.array(seeds, dtype=np.uint64)))


def homogenize_field(p_field, *, refine: int = 1, **solve: Any):
    """Direct solve (and the rule, on an ``L^d`` grid with ``L`` a power of 2) of one field.

    The same Dataset as :func:`homogenize_ensemble` with one replica; the rule's variables are
    NaN (attrs ``rule = "not applicable"``) on other grids.
    """
    refine = _check_int("refine", refine, 1, 64)
    options = _solve_options(solve)
    dim, shape, rows = field_rows(p_field)
    start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    result = solve_field(p_field, refine=refine, **options)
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
    return assemble([result], dim, attrs)


def label(dim: int, ensemble: str, params: Mapping[str, Any]) -> str:
    """Short label of a batch: ``d=2 near_fpa eps=0.05``."""
    parts = [f"d={dim}", ensemble]
    parts += [f"{k}={v:g}" for k, v in sorted(params.items()) if isinstance(v, (int, float)) and v]
    return " ".join(parts)


# ------------------------------------------------------------------------------ summaries
def rule_error_summary(ds) -> dict[str, float]:
    """Mean and standard error over replicas of ``rule_distance``, with what they rest on.

    Replicas whose effective constraint is no block constraint (NaN distance) are excluded and
    counted (``n_excluded``); the standard error is NaN with fewer than 2 replicas.
    """
    values = np.asarray(ds["rule_distance"].values, float)
    finite = values[np.isfinite(values)]
    n = int(finite.size)
    mean = float(finite.mean()) if n else math.nan
    se = float(finite.std(ddof=1) / math.sqrt(n)) if n >= 2 else math.nan
    return {"mean": mean, "se": se, "n": n, "n_excluded": int(values.size - n)}


# ------------------------------------------------------------------------------ several sides
def combine_sides(datasets: Sequence[Any]):
    """One Dataset of batches at several sides L (a new leading dimension ``side``).

    Attributes common to every batch are kept; the per-side ones (``provenance``, ``cells``,
    times) are in ``provenance_by_side`` (JSON, one entry per side).  :func:`split_sides`
    gives the batches back.
    """
    import xarray as xr

    datasets = list(datasets)
    if not datasets:
        raise InputError("combine_sides: no datasets")
    sides = [int(ds.attrs["side"]) for ds in datasets]
    if len(set(sides)) != len(sides):
        raise InputError(f"combine_sides: each side once, got {sides}")
    per_side = [dict(ds.attrs) for ds in datasets]
    out = xr.concat(
        datasets, dim="side", coords="different", compat="equals", combine_attrs="drop_conflicts"
    )
    out = out.assign_coords(side=("side", np.array(sides)))
    out.attrs["provenance_by_side"] = json.dumps(per_side, sort_keys=True, default=str)
    out.attrs.pop("side", None)
    out.attrs["sides"] = sides
    return out


def split_sides(ds) -> list[Any]:
    """The batches of a Dataset with a ``side`` dimension (itself, in a list, if it has none)."""
    if "side" not in ds.dims:
        return [ds]
    per_side = json.loads(ds.attrs.get("provenance_by_side", "[]"))
    out = []
    for k, side in enumerate(ds.side.values):
        one = ds.isel(side=k).drop_vars("side")
        attrs = dict(ds.attrs)
        attrs.pop("provenance_by_side", None)
        attrs.pop("sides", None)
        attrs.update(per_side[k] if k < len(per_side) else {})
        attrs["side"] = int(side)
        one.attrs = attrs
        out.append(one)
    return out
