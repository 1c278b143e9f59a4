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

from rgflow import io as rio
from rgflow import scan as sc
from rgflow import schema
from rgflow.errors import InputError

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
        raise InputError(f"out: cannot write to folder {out} ({exc.strerror})") from None
    manifest = out / MANIFEST_NAME
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError):
            raise InputError(f"out: {manifest} is not an rgflow scan manifest") from None
        if old != json.loads(spec.to_json()):
            raise InputError(
                f"out: folder {out} holds results of a different scan; choose another --out "
                "or delete it"
            )
    elif (out / RESULTS_NAME).exists():
        raise InputError(f"out: {out / RESULTS_NAME} exists but has no manifest; not this scan")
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
    """The scan Dataset from finished task arrays (the fits run in :mod:`rgflow.scan`)."""
    return sc.assemble_dataset(spec, results, provenance)


def write_results(path: Path, ds: xr.Dataset) -> None:
    """Write the Dataset as netCDF (h5netcdf) atomically."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    encoding = {
        name: {"zlib": True, "complevel": 4}
        for name, var in ds.data_vars.items()
        if var.dtype.kind == "f" and var.size > 1024
    }
    try:
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_results(path: str | os.PathLike) -> xr.Dataset:
    """Open a scan results file (any readable format); InputError with a clear message if it
    is not one."""
    return schema.open_scan(path)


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
