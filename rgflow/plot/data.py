"""Inputs of the plots: scan result files, their points, and population histories.

A scan result is an :class:`xarray.Dataset` with ``attrs["scan_format"] == "rgflow-scan-1"``
(see ``rgflow/plot/README`` in the docs of the scan CLI); a population history is a mapping
``generation -> canonical Mandel rows (N, c, m)``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

import numpy as np
import xarray as xr

SCAN_FORMAT: Final = "rgflow-scan-1"
#: Variables every scan result must have (a subset of the format; extra ones are ignored).
REQUIRED: Final = (
    "chi",
    "chart_spread",
    "contraction",
    "contraction_lo",
    "contraction_hi",
    "drift_chi",
    "drift_chi_lo",
    "drift_chi_hi",
    "verdict",
    "sample_rows",
)
REQUIRED_COORDS: Final = ("dim", "ensemble", "eps", "n", "schedule", "mode", "label")


def check_scan(ds: Any, name: str = "dataset") -> xr.Dataset:
    """Return ``ds`` if it is a scan result, else raise ``ValueError`` (one line)."""
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"{name} is not an rgflow scan result (not an xarray.Dataset)")
    fmt = ds.attrs.get("scan_format")
    if fmt != SCAN_FORMAT:
        got = "no scan_format attribute" if fmt is None else f"scan_format {fmt!r}"
        raise ValueError(f"{name} is not an rgflow scan result ({got}; need {SCAN_FORMAT!r})")
    missing = [v for v in REQUIRED if v not in ds.variables]
    missing += [c for c in REQUIRED_COORDS if c not in ds.coords]
    if "point" not in ds.dims:
        missing.append("dimension 'point'")
    if missing:
        raise ValueError(
            f"{name} is not a complete rgflow scan result (missing: {', '.join(missing)})"
        )
    return ds


def open_scan(path: str | os.PathLike) -> xr.Dataset:
    """Read a scan result file (netCDF via h5netcdf) into memory and check its format."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as handle:
            ds = handle.load()
    except Exception as exc:  # h5py/h5netcdf raise several types for foreign files
        raise ValueError(
            f"{path} is not an rgflow scan result (not readable as netCDF: {type(exc).__name__})"
        ) from None
    return check_scan(ds, str(path))


def point_dims(ds: xr.Dataset) -> np.ndarray:
    return np.asarray(ds["dim"].values, dtype=int)


def select_points(ds: xr.Dataset, dim: int | None = None, ensemble: str | None = None) -> list:
    """Indices of the points with the given dimension / ensemble (all if ``None``)."""
    keep = np.ones(ds.sizes["point"], dtype=bool)
    if dim is not None:
        keep &= point_dims(ds) == dim
    if ensemble is not None:
        keep &= np.asarray(ds["ensemble"].values).astype(str) == ensemble
    return [int(i) for i in np.flatnonzero(keep)]


def point_label(ds: xr.Dataset, point: int) -> str:
    label = str(ds["label"].values[point])
    if label:
        return label
    return (
        f"d={int(ds['dim'].values[point])} {ds['ensemble'].values[point]} "
        f"eps={float(ds['eps'].values[point]):g}"
    )


def point_info(ds: xr.Dataset, point: int) -> dict[str, Any]:
    """Coordinates of one point as plain Python values."""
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

    d = 2 rows are ``(M, 1, 3)``, d = 3 rows ``(M, 3, 6)``.
    """
    dim = int(ds["dim"].values[point])
    c, m = (1, 3) if dim == 2 else (3, 6)
    from rgflow.schema import sample_dimension

    samples = np.asarray(ds["sample_rows"].isel(point=point).values, dtype=float)
    gens = np.asarray(ds[sample_dimension(ds)].values, dtype=int)
    out = {}
    for k, gen in enumerate(gens):
        rows = samples[k, :, :c, :m]
        good = np.all(np.isfinite(rows.reshape(rows.shape[0], -1)), axis=1)
        if np.any(good):
            out[int(gen)] = np.ascontiguousarray(rows[good])
    return out


def point_stats(ds: xr.Dataset, point: int, pool: str = "N", replica: int = 0) -> xr.Dataset:
    """Per-generation statistics of one point, pool size and replica (dims generation[, q])."""
    sub = ds.isel(point=point)
    if "pool" in sub.dims:
        sub = sub.sel(pool=pool)
    if "replica" in sub.dims:
        sub = sub.isel(replica=replica)
    keep = [v for v in sub.data_vars if "generation" in sub[v].dims and "member" not in sub[v].dims]
    return sub[keep]


def population_history(
    dim: int,
    ensemble: str,
    n: int,
    generations: int,
    *,
    seed: int,
    schedule: str = "alternating",
    normal: int | None = None,
    **ensemble_params: Any,
) -> dict[int, np.ndarray]:
    """Populations of a pool run at every generation ``0..generations`` (canonical rows).

    The same sequence of draws as :func:`rgflow.run_pool` with the same arguments (pool mode),
    so ``history[generations]`` equals ``run_pool(...).rows``.
    """
    from rgflow.runner import run_pool

    out: dict[int, np.ndarray] = {}

    def keep(generation: int, rows: np.ndarray) -> None:
        out[generation] = rows

    if generations == 0:  # run_pool needs one generation; keep only the initial population
        run_pool(
            dim,
            ensemble,
            n,
            1,
            seed=seed,
            schedule=schedule,
            normal=normal,
            progress=False,
            on_generation=keep,
            **ensemble_params,
        )
        return {0: out[0]}
    run_pool(
        dim,
        ensemble,
        n,
        generations,
        seed=seed,
        schedule=schedule,
        normal=normal,
        progress=False,
        on_generation=keep,
        **ensemble_params,
    )
    return out


def as_history(populations: Mapping[int, Any] | Any) -> dict[int, np.ndarray]:
    """Normalise ``{generation: rows}`` or a sequence of rows (generation = index)."""
    if isinstance(populations, Mapping):
        items = populations.items()
    else:
        items = enumerate(populations)
    out = {}
    for gen, rows in items:
        arr = np.asarray(rows, dtype=float)
        if arr.ndim == 2:
            arr = arr[:, None, :]
        if arr.ndim != 3 or arr.shape[-1] not in (3, 6):
            raise ValueError(
                f"populations: generation {gen}: expected canonical Mandel rows (N, c, m), "
                f"got shape {arr.shape}"
            )
        out[int(gen)] = arr
    if not out:
        raise ValueError("populations: no generations given")
    return dict(sorted(out.items()))


def chi_of(rows: np.ndarray) -> np.ndarray:
    """Isotropic fraction of canonical rows (orthonormal rows; d = 2 unit rows)."""
    from rgflow.representation import isotropic_fraction_rows

    arr = np.asarray(rows, dtype=float)
    if arr.shape[-1] == 3:  # normalise d = 2 rows so that any nonzero scale is accepted
        arr = arr / np.linalg.norm(arr, axis=-1, keepdims=True)
    return isotropic_fraction_rows(arr)
