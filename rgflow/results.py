"""Reading an in-memory scan result: its points, their samples, statistics and families.

A scan result is an :class:`xarray.Dataset` that :func:`rgflow.schema.check_scan` accepts (read
from a file by :func:`rgflow.schema.open_scan`); this module never opens a file.  A point is an
index along the ``point`` dimension; its population samples are returned as a population history
``generation -> canonical Mandel rows (M, c, m)`` (see :func:`rgflow.moments.as_history`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from rgflow.schema import REQUIRED_COORDS, check_scan, sample_dimension

#: Coordinates that make up a family of points differing only in eps (besides the dimension).
GROUP_KEYS = ("ensemble", "schedule", "mode", "n")


def point_dims(ds: xr.Dataset) -> np.ndarray:
    """Spatial dimension of every point, as an integer array ``(n_points,)``."""
    return np.asarray(ds["dim"].values, dtype=int)


def select_points(ds: xr.Dataset, dim: int | None = None, ensemble: str | None = None) -> list:
    """Indices of the points with the given dimension / ensemble (all if ``None``).

    Parameters
    ----------
    ds : xarray.Dataset
        Scan result.
    dim, ensemble : optional
        Keep only points of this dimension / ensemble name.

    Returns
    -------
    list of int
        Point indices in increasing order.
    """
    keep = np.ones(ds.sizes["point"], dtype=bool)
    if dim is not None:
        keep &= point_dims(ds) == dim
    if ensemble is not None:
        keep &= np.asarray(ds["ensemble"].values).astype(str) == ensemble
    return [int(i) for i in np.flatnonzero(keep)]


def point_label(ds: xr.Dataset, point: int) -> str:
    """The point's ``label`` coordinate, or ``"d=<dim> <ensemble> eps=<eps>"`` if it is empty."""
    label = str(ds["label"].values[point])
    if label:
        return label
    return (
        f"d={int(ds['dim'].values[point])} {ds['ensemble'].values[point]} "
        f"eps={float(ds['eps'].values[point]):g}"
    )


def point_info(ds: xr.Dataset, point: int) -> dict[str, Any]:
    """Coordinates of one point as plain Python values.

    Returns
    -------
    dict
        Every coordinate of :data:`rgflow.schema.REQUIRED_COORDS` (``dim`` and ``n`` as int,
        ``eps`` as float, names as str); ``label`` is :func:`point_label`.
    """
    out = {}
    for name in REQUIRED_COORDS:
        value = ds[name].values[point]
        out[name] = value.item() if hasattr(value, "item") else value
    out["dim"] = int(out["dim"])
    out["n"] = int(out["n"])
    out["eps"] = float(out["eps"])
    out["ensemble"] = str(out["ensemble"])
    out["schedule"] = str(out["schedule"])
    out["mode"] = str(out["mode"])
    out["label"] = point_label(ds, point)
    return out


def sample_history(ds: xr.Dataset, point: int) -> dict[int, np.ndarray]:
    """Population samples of one point: ``generation -> rows (M, c, m)`` (NaN padding removed).

    d = 2 rows are ``(M, 1, 3)``, d = 3 rows ``(M, 3, 6)``.  Generations without a finite
    sample are left out.
    """
    dim = int(ds["dim"].values[point])
    c, m = (1, 3) if dim == 2 else (3, 6)
    samples = np.asarray(ds["sample_rows"].isel(point=point).values, dtype=float)
    # format 2 keeps samples at the ``sample_generation`` coordinate, format 1 at every one
    gens = np.asarray(ds[sample_dimension(ds)].values, dtype=int)
    out = {}
    for k, gen in enumerate(gens):
        rows = samples[k, :, :c, :m]
        good = np.all(np.isfinite(rows.reshape(rows.shape[0], -1)), axis=1)
        if np.any(good):
            out[int(gen)] = np.ascontiguousarray(rows[good])
    return out


def point_stats(ds: xr.Dataset, point: int, pool: str = "N", replica: int = 0) -> xr.Dataset:
    """Per-generation statistics of one point, pool size and replica (dims generation[, q]).

    The data variables along ``generation`` (not the member samples), as
    ``run_pool(...).stats`` has them.
    """
    sub = ds.isel(point=point)
    if "pool" in sub.dims:
        sub = sub.sel(pool=pool)
    if "replica" in sub.dims:
        sub = sub.isel(replica=replica)
    keep = [v for v in sub.data_vars if "generation" in sub[v].dims and "member" not in sub[v].dims]
    return sub[keep]


def scan_groups(ds: xr.Dataset, dim: int) -> dict[tuple, list[int]]:
    """Points of one dimension grouped by ``GROUP_KEYS`` (ensemble, schedule, mode, n).

    Returns
    -------
    dict
        ``(ensemble, schedule, mode, n) -> point indices`` sorted by eps, keys sorted.
    """
    groups: dict[tuple, list[int]] = {}
    for i in range(ds.sizes["point"]):
        info = point_info(ds, i)
        if info["dim"] != dim:
            continue
        groups.setdefault(tuple(info[k] for k in GROUP_KEYS), []).append(i)
    eps = np.asarray(ds["eps"].values, dtype=float)
    return {k: sorted(v, key=lambda i: eps[i]) for k, v in sorted(groups.items())}


def scan_families(ds, variable: str = "chi", quantile: float = 0.5, pool: str = "N"):
    """One-parameter families (eps varies) of a scan: ``label -> {eps: sequence}``.

    The sequence is ``variable`` at ``quantile`` per generation (pool ``pool``, median over
    replicas); the label is ``"d=<dim> <ensemble> (<schedule>, <mode>)"``.
    """
    ds = check_scan(ds)
    values = ds[variable].sel(pool=pool, quantile=quantile).median("replica")
    families: dict[str, dict[float, np.ndarray]] = {}
    for i in range(ds.sizes["point"]):
        info = point_info(ds, i)
        key = f"d={info['dim']} {info['ensemble']} ({info['schedule']}, {info['mode']})"
        families.setdefault(key, {})[info["eps"]] = np.asarray(values.isel(point=i).values)
    return families


def aitken_limit(x) -> float:
    """Aitken delta-squared estimate of the limit of a sequence from its last three terms.

    Exact for a geometric approach (e.g. the halving spread); the last term if the estimate
    fails or jumps further than three last steps from the data.
    """
    x = np.asarray(x, dtype=float)
    if x.size < 3 or not np.all(np.isfinite(x[-3:])):
        return float(x[-1])
    a, b, c = x[-3:]
    den = c - 2 * b + a
    if den == 0 or not np.isfinite(den):
        return float(c)
    est = c - (c - b) ** 2 / den
    # only accept an extrapolation that stays near the data (no wild jumps)
    span = max(abs(c - b), abs(b - a))
    return float(est) if abs(est - c) <= 3 * span else float(c)
