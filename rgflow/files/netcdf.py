"""netCDF files of results (h5netcdf): written atomically, read with one-line errors."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import xarray as xr

from rgflow.errors import InputError
from rgflow.files.atomic import atomic_write

#: Variables stored with one chunk per trailing ``(member, row, component)`` block: population
#: samples, read one sampled generation at a time.
SAMPLE_VARIABLES = ("sample_rows",)
#: Their precision on disk (as a scan's task files store them: ``rgflow.scan.tasks.SAMPLE_DTYPE``).
SAMPLE_DTYPE = "float32"


def write_netcdf(path: str | os.PathLike, ds: xr.Dataset) -> Path:
    """Write a Dataset as netCDF (h5netcdf) atomically and return the path.

    The file is encoded in memory and then written to a temporary next to ``path`` and
    renamed, so that a full disk never reaches h5py (which can crash on it) and leaves the
    previous file intact (:class:`~rgflow.errors.OutputError` naming the file).
    """
    # Light compression with byte shuffling: stored population samples (most of a scan's file)
    # are random doubles, whose deflate gains little beyond the NaN padding, and level 4 made
    # writing and reading them several seconds of a default scan; one chunk per sampled
    # population instead of HDF5's default tiny chunks.
    encoding: dict[str, dict[str, Any]] = {}
    for name, var in ds.data_vars.items():
        if var.dtype.kind == "f" and var.size > 1024:
            encoding[name] = {"zlib": True, "complevel": 1, "shuffle": True}
            if name in SAMPLE_VARIABLES and var.ndim >= 4:
                encoding[name]["chunksizes"] = (1,) * (var.ndim - 3) + var.shape[-3:]
                encoding[name]["dtype"] = SAMPLE_DTYPE
    data = ds.to_netcdf(None, engine="h5netcdf", encoding=encoding)
    target = Path(path)
    atomic_write(target, lambda fh: fh.write(data))
    return target


def read_netcdf(path: str | os.PathLike, what: str = "an rgflow scan result") -> xr.Dataset:
    """Read a results file (netCDF via h5netcdf) into memory; one-line errors naming it."""
    file = Path(path)
    if not file.is_file():
        raise InputError(f"FILE: {file} does not exist")
    try:
        with xr.open_dataset(file, engine="h5netcdf") as handle:
            return handle.load()
    except Exception as exc:  # h5py/h5netcdf raise several types for truncated or foreign files
        raise InputError(
            f"FILE: {file} is not a readable netCDF file ({type(exc).__name__}); truncated or "
            f"not {what}"
        ) from None
