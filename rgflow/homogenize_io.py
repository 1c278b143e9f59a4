"""Files of the direct solve (an edge: loading fields, writing and reading results files).

* :func:`load_field` / :func:`homogenize_file`: a ``.npy`` field of full constraints, shape
  ``(n_1, ..., n_d, d, d, d, d)``; every error names the file.
* :func:`write_results` / :func:`read_results`: ``homogenize.nc`` (netCDF via h5netcdf,
  format ``rgflow-homogenize-1``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Final

import numpy as np

from rgflow.errors import InputError

RESULTS_NAME: Final = "homogenize.nc"


def load_field(path: str | os.PathLike) -> np.ndarray:
    """Load and check a ``.npy`` field of full constraints (errors name the file)."""
    from rgflow.homogenize import field_rows

    file = Path(path)
    if not file.is_file():
        raise InputError(f"field: file {file} does not exist")
    if file.suffix != ".npy":
        raise InputError(f"field: {file} is not a .npy file (a field of full p tensors)")
    try:
        arr = np.load(file, allow_pickle=False)
    except (OSError, EOFError, ValueError) as exc:
        raise InputError(f"field: cannot read {file} as .npy ({exc})") from None
    if not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"field: {file} holds {arr.dtype} values, not numbers")
    try:
        field_rows(arr, name=f"field {file}")
    except InputError as exc:
        text = str(exc)
        raise InputError(text if str(file) in text else f"field {file}: {text}") from None
    return np.asarray(arr, dtype=np.float64)


def homogenize_file(path: str | os.PathLike, *, refine: int = 1, **solve: Any):
    """Direct solve of the field in a ``.npy`` file (a one-replica Dataset of
    :func:`rgflow.homogenize_batch.homogenize_field`, the file's path in attrs ``field_file``)."""
    from rgflow.homogenize_batch import homogenize_field

    field = load_field(path)
    ds = homogenize_field(field, refine=refine, **solve)
    ds.attrs["field_file"] = str(Path(path).resolve())
    return ds


def write_results(path: str | os.PathLike, ds) -> Path:
    """Write a results Dataset atomically (netCDF, h5netcdf)."""
    from rgflow import scan_io

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    scan_io.write_results(target, ds)
    return target


def read_results(path: str | os.PathLike):
    """Read a ``homogenize.nc`` into memory and check its format."""
    from rgflow.homogenize_batch import HOMOGENIZE_FORMAT
    from rgflow.schema import read_netcdf

    file = Path(path)
    ds = read_netcdf(file, "an rgflow direct-solve result")
    if ds.attrs.get("homogenize_format") != HOMOGENIZE_FORMAT:
        raise InputError(f"FILE: {file} is not an rgflow direct-solve result ({HOMOGENIZE_FORMAT})")
    return ds
