"""Scan results on disk: per-task files, the results Dataset and its netCDF file (an edge).

Layout of an output folder::

    OUT/scan.json          the scan's parameters (a folder belongs to one scan)
    OUT/tasks/KEY.npz      one finished run each (written atomically; resumption skips them)
    OUT/results.nc         the assembled xarray.Dataset (h5netcdf), written atomically
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rgflow import __version__
from rgflow import io as rio
from rgflow import pool as pl
from rgflow import scan as sc

RESULTS_NAME = "results.nc"
MANIFEST_NAME = "scan.json"
TASKS_DIR = "tasks"
TIME_ATTRS = ("start_time", "end_time", "host", "numba_threads", "workers")


def prepare_folder(out: Path, spec: sc.ScanSpec) -> None:
    """Create ``out`` (or check it belongs to this scan) and check that it is writable."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / TASKS_DIR).mkdir(exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"out: cannot write to folder {out} ({exc.strerror})") from None
    manifest = out / MANIFEST_NAME
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError):
            raise ValueError(f"out: {manifest} is not an rgflow scan manifest") from None
        if old != json.loads(spec.to_json()):
            raise ValueError(
                f"out: folder {out} holds results of a different scan; choose another --out "
                "or delete it"
            )
    elif (out / RESULTS_NAME).exists():
        raise ValueError(f"out: {out / RESULTS_NAME} exists but has no manifest; not this scan")
    else:
        rio.atomic_write(manifest, lambda fh: fh.write(spec.to_json().encode()))


def task_path(out: Path, task: sc.Task) -> Path:
    return out / TASKS_DIR / f"{task.key()}.npz"


def save_task(out: Path, task: sc.Task, arrays: Mapping[str, np.ndarray]) -> None:
    rio.atomic_write(task_path(out, task), lambda fh: np.savez(fh, **arrays))


def load_task(out: Path, task: sc.Task) -> dict[str, np.ndarray] | None:
    """A finished task's arrays, or None if it has not run (or its file is unreadable)."""
    path = task_path(out, task)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError):
        return None


def build_dataset(
    spec: sc.ScanSpec,
    results: Mapping[str, Mapping[str, np.ndarray]],
    provenance: Mapping[str, Any],
) -> xr.Dataset:
    """Assemble the scan Dataset (schema ``rgflow-scan-1``) from finished task arrays."""
    points = sc.grid_points(spec)
    n_gen = spec.generations + 1
    shape = (len(points), len(sc.POOLS), spec.replicas, n_gen)
    data: dict[str, Any] = {}
    for name in sc.QUANTILE_VARIABLES:
        data[name] = np.full(shape + (len(pl.QUANTILES),), np.nan)
    for name in sc.GENERATION_VARIABLES:
        data[name] = np.full(shape, np.nan)
    samples = np.full((len(points), n_gen, sc.SAMPLE_MEMBERS, 3, 6), np.nan)
    fits = []
    for i, point in enumerate(points):
        runs = []
        for pool in range(len(sc.POOLS)):
            pool_runs = []
            for r in range(spec.replicas):
                task = sc.Task(point, pool, r, spec.generations, spec.seed)
                arrays = results[task.key()]
                for name in sc.QUANTILE_VARIABLES + sc.GENERATION_VARIABLES:
                    data[name][i, pool, r] = arrays[name]
                if "sample_rows" in arrays:
                    samples[i] = arrays["sample_rows"]
                pool_runs.append(arrays)
            runs.append(pool_runs)
        fits.append(sc.fit_point(point, runs))
    dims_q = ("point", "pool", "replica", "generation", "quantile")
    dims_g = ("point", "pool", "replica", "generation")
    variables: dict[str, Any] = {}
    for name in sc.QUANTILE_VARIABLES:
        variables[name] = (dims_q, data[name])
    for name in sc.GENERATION_VARIABLES:
        variables[name] = (dims_g, data[name])
    variables["sample_rows"] = (("point", "generation", "member", "row", "component"), samples)
    numeric = (
        "contraction",
        "contraction_se",
        "contraction_lo",
        "contraction_hi",
        "contraction_predicted",
        "drift_chi",
        "drift_chi_lo",
        "drift_chi_hi",
        "drift_distance",
        "drift_distance_lo",
        "drift_distance_hi",
        "drift_predicted",
        "distance_final",
    )
    for name in numeric:
        variables[name] = (("point",), np.array([getattr(f, name) for f in fits], dtype=float))
    variables["contraction_quarter"] = (
        ("point",),
        np.array([f.extra["contraction_quarter"] for f in fits]),
    )
    variables["pool_limited"] = (("point",), np.array([f.pool_limited for f in fits], np.int8))
    for name in ("verdict", "verdict_fluctuations", "verdict_class"):
        variables[name] = (("point",), np.array([getattr(f, name) for f in fits], dtype=object))
    coords = {
        "point": np.arange(len(points)),
        "pool": list(sc.POOLS),
        "replica": np.arange(spec.replicas),
        "generation": np.arange(n_gen),
        "quantile": pl.QUANTILES,
        "dim": ("point", np.array([p.dim for p in points])),
        "ensemble": ("point", np.array([p.ensemble for p in points], dtype=object)),
        "eps": ("point", np.array([p.eps for p in points])),
        "offset": ("point", np.array([p.offset for p in points])),
        "n": ("point", np.array([p.n for p in points])),
        "schedule": ("point", np.array([p.schedule for p in points], dtype=object)),
        "mode": ("point", np.array([p.mode for p in points], dtype=object)),
        "label": ("point", np.array([p.label() for p in points], dtype=object)),
    }
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs.update(
        {
            "scan_format": sc.SCAN_FORMAT,
            "provenance": sc.ScanSpec.to_json(spec),
            "seed": spec.seed,
            "rgflow_version": __version__,
            "verdict_tolerance": sc.TOLERANCE,
            "verdict_rules": (sc.__doc__ or "").split("Verdict rules")[-1].strip(),
        }
    )
    ds.attrs.update({k: v for k, v in provenance.items() if v is not None})
    return ds


def write_results(path: Path, ds: xr.Dataset) -> None:
    """Write the Dataset as netCDF (h5netcdf) atomically."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_results(path: str | os.PathLike) -> xr.Dataset:
    """Open a scan results file; ValueError with a clear message if it is not one."""
    file = Path(path)
    if not file.exists():
        raise ValueError(f"FILE: {file} does not exist")
    try:
        ds = xr.open_dataset(file, engine="h5netcdf").load()
    except Exception as exc:  # h5py/xarray raise many types for truncated or foreign files
        raise ValueError(
            f"FILE: {file} is not a readable netCDF file ({type(exc).__name__}); "
            "truncated or not an rgflow scan result"
        ) from None
    if ds.attrs.get("scan_format") != sc.SCAN_FORMAT:
        raise ValueError(
            f"FILE: {file} is not an rgflow scan result (no scan_format {sc.SCAN_FORMAT!r})"
        )
    missing = [v for v in ("verdict", "contraction", "chi") if v not in ds]
    if missing:
        raise ValueError(f"FILE: {file} lacks variables {', '.join(missing)}; truncated?")
    return ds


def run_provenance(start: str, end: str, workers: int, threads: int) -> dict[str, Any]:
    return {
        "start_time": start,
        "end_time": end,
        "host": platform.node(),
        "numba_threads": threads,
        "workers": workers,
    }


def same_results(a: xr.Dataset, b: xr.Dataset, ignore: Sequence[str] = TIME_ATTRS) -> bool:
    """Data and attributes equal, apart from run-time attributes (times, host, workers)."""
    if set(a.attrs) - set(ignore) != set(b.attrs) - set(ignore):
        return False
    if any(a.attrs[k] != b.attrs[k] for k in a.attrs if k not in ignore):
        return False
    return a.drop_attrs().identical(b.drop_attrs()) if hasattr(a, "drop_attrs") else a.equals(b)
