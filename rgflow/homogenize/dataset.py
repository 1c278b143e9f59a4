"""The direct solve's Dataset (format ``rgflow-homogenize-1``): variables, assembly from
per-replica results, summaries and batches of several sides (pure functions of Datasets)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import representation as rep
from rgflow._version import __version__
from rgflow.errors import InputError
from rgflow.verdicts import replica_interval

HOMOGENIZE_FORMAT: Final = "rgflow-homogenize-1"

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



def assemble(results: Sequence[Mapping[str, Any]], dim: int, attrs: Mapping[str, Any]):
    """The labelled Dataset of per-replica results (format ``rgflow-homogenize-1``)."""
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
    n = int(np.count_nonzero(np.isfinite(values)))
    mean, se, _, _ = replica_interval(values)
    return {"mean": mean, "se": se, "n": n, "n_excluded": int(values.size - n)}


# ------------------------------------------------------------------------------ several sides
def combine_sides(datasets: Sequence[Any]):
    """One Dataset of batches at several sides L (a new leading dimension ``side``).

    Attributes common to every batch are kept; the per-side ones (``provenance``, ``cells``,
    times) are in ``provenance_by_side`` (JSON, one entry per side).  :func:`split_sides`
    gives the batches back.
    """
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
