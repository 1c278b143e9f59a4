"""Reading an in-memory scan result: its points, their samples, statistics and families.

A scan result is an :class:`xarray.Dataset` that :func:`rgflow.scan.dataset.check_scan` accepts
(read from a file by :func:`rgflow.scan.store.open_scan`); this module never opens a file.  A
point is an index along the ``point`` dimension; its population samples are returned as a
population history ``generation -> canonical Mandel rows (M, c, m)`` (see
:func:`rgflow.moments.as_history`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from rgflow.scan.dataset import REQUIRED_COORDS, check_scan, sample_dimension

#: Coordinates that make up a family of points differing only in eps (besides the dimension);
#: a file that has them adds ``offset`` and any other per-point coordinate (:func:`group_keys`).
GROUP_KEYS = ("ensemble", "schedule", "mode", "n")
#: Per-point coordinates that never split a family: the plotted axis (eps), the dimension (one
#: panel each), names, the provenance of an escalated run (its ``n`` already differs) and the
#: coordinates that follow from dim, n and mode (the check's size, the generation budget).
NOT_GROUPING = ("point", "eps", "dim", "label", "escalated_from", "n_check", "generations")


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
        Every coordinate of :data:`rgflow.scan.dataset.REQUIRED_COORDS` (``dim`` and ``n`` as int,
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


def group_keys(ds: xr.Dataset) -> tuple[str, ...]:
    """Per-point coordinates that tell apart the families of points differing only in eps.

    ``GROUP_KEYS`` (``ensemble`` first), then ``offset`` and every other per-point coordinate
    of the file except those of ``NOT_GROUPING`` (points that differ in any of them are never
    joined into one line or one family).
    """
    extra = [
        name
        for name, coord in ds.coords.items()
        if coord.dims == ("point",) and name not in GROUP_KEYS and name not in NOT_GROUPING
    ]
    # offset right after the ensemble: it is the one a default scan varies
    extra.sort(key=lambda name: (name != "offset", name))
    return (GROUP_KEYS[0], *extra[:1], *GROUP_KEYS[1:], *extra[1:])


def _plain(value: Any) -> Any:
    value = value.item() if hasattr(value, "item") else value
    return float(value) if isinstance(value, float) else value


def scan_groups(ds: xr.Dataset, dim: int) -> dict[tuple, list[int]]:
    """Points of one dimension grouped by :func:`group_keys` (ensemble, offset, schedule, mode,
    n, ...: every per-point coordinate but eps).

    Returns
    -------
    dict
        ``key -> point indices`` sorted by eps, keys sorted; a key is the tuple of the values
        of :func:`group_keys` (``key[0]`` is the ensemble).
    """
    names = group_keys(ds)
    columns = {name: np.asarray(ds[name].values) for name in names}
    dims = point_dims(ds)
    groups: dict[tuple, list[int]] = {}
    for i in range(ds.sizes["point"]):
        if dims[i] != dim:
            continue
        key = tuple(_plain(columns[name][i]) for name in names)
        groups.setdefault(key, []).append(i)
    eps = np.asarray(ds["eps"].values, dtype=float)
    return {k: sorted(v, key=lambda i: eps[i]) for k, v in sorted(groups.items(), key=_order)}


def _order(item: tuple[tuple, list[int]]) -> tuple:
    """Sort key of a group: names alphabetically, numbers by value (negative offsets too)."""
    return tuple((1, v, 0.0) if isinstance(v, str) else (0, "", float(v)) for v in item[0])


def group_label(ds: xr.Dataset, key: tuple, *, always: tuple[str, ...] = ()) -> str:
    """Name of a group of :func:`scan_groups`: its ensemble and, as ``name=value``, every
    other coordinate of :func:`group_keys` that varies over the file (or is in ``always``)."""
    names = group_keys(ds)
    parts = [str(key[0])]
    for name, value in zip(names[1:], key[1:], strict=True):
        if name in always or _varies(ds, name):
            parts.append(_name_value(name, value))
    return " ".join(parts)


def _varies(ds: xr.Dataset, name: str) -> bool:
    """Whether a coordinate takes more than one value among the points of one dimension."""
    values = np.asarray(ds[name].values)
    dims = point_dims(ds)
    return any(len({str(v) for v in values[dims == d]}) > 1 for d in set(dims.tolist()))


def _name_value(name: str, value: Any) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{'N' if name == 'n' else name}={text}"


def scan_families(ds, variable: str = "chi", quantile: float = 0.5, pool: str = "N"):
    """One-parameter families (eps varies) of a scan: ``label -> {eps: sequence}``.

    The sequence is ``variable`` at ``quantile`` per generation (pool ``pool``, median over
    replicas); the label is ``"d=<dim> <ensemble> (<schedule>, <mode>)"``, followed by
    ``name=value`` of every other coordinate of :func:`group_keys` that varies over the file
    (``offset=0.01``, ``N=131072``, ...): points that differ in anything but eps are in
    different families.  :func:`family_points` gives the point index of each member.
    """
    ds = check_scan(ds)
    values = ds[variable].sel(pool=pool, quantile=quantile).median("replica")
    return {
        name: {eps: np.asarray(values.isel(point=i).values) for eps, i in members.items()}
        for name, members in family_points(ds).items()
    }


def family_points(ds: xr.Dataset) -> dict[str, dict[float, int]]:
    """The families of :func:`scan_families` as ``label -> {eps: point index}``."""
    ds = check_scan(ds)
    families: dict[str, dict[float, int]] = {}
    names = group_keys(ds)
    for dim in sorted({int(d) for d in point_dims(ds)}):
        for key, pts in scan_groups(ds, dim).items():
            info = point_info(ds, pts[0])
            label = f"d={dim} {info['ensemble']} ({info['schedule']}, {info['mode']})"
            varying = [
                _name_value(n, v)
                for n, v in zip(names, key, strict=True)
                if n not in ("ensemble", "schedule", "mode") and _varies(ds, n)
            ]
            if varying:
                label += " " + " ".join(varying)
            families[label] = {float(ds["eps"].values[i]): i for i in pts}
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


def verdict_label(ds: xr.Dataset, point: int) -> str:
    """The point's verdict as a figure prints it, read from the file (never re-decided here).

    Format 2: the ``verdict`` of :mod:`rgflow.verdicts`, with the turnover generation when the
    procedure found one and ``not asymptotic`` when its ``asymptotic`` flag is 0; format 1:
    the fixed-window verdict, marked as such.  An empty verdict reads ``no verdict``.
    """
    verdict = str(ds["verdict"].values[point]) or "no verdict"
    if "asymptotic" not in ds:
        return f"{verdict} (fixed-window verdict)"
    parts = [verdict]
    turnover = math.nan
    if "turnover_generation" in ds:
        turnover = float(ds["turnover_generation"].values[point])
    if math.isfinite(turnover):
        parts.append(f"turnover at g = {turnover:.0f}")
    flag = float(ds["asymptotic"].values[point])
    if math.isfinite(flag) and flag == 0 and verdict not in ("transient", "pool-limited"):
        parts.append("not asymptotic")
    return ", ".join(parts)


def trusted_generation(ds: xr.Dataset, point: int) -> int | None:
    """Last generation up to which the point's N and N/4 pools agree (``trusted_generations``),
    or ``None`` if the file does not say (format 1, or no invariant set)."""
    if "trusted_generations" not in ds:
        return None
    value = float(ds["trusted_generations"].values[point])
    return int(value) if math.isfinite(value) else None
