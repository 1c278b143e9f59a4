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
from rgflow.files.arrays import load_failure
from rgflow.files.netcdf import read_netcdf, write_netcdf
from rgflow.homogenize.batch import homogenize_field
from rgflow.homogenize.dataset import HOMOGENIZE_FORMAT
from rgflow.homogenize.solve import field_rows

RESULTS_NAME: Final = "homogenize.nc"


def load_field(path: str | os.PathLike) -> np.ndarray:
    """Load and check a ``.npy`` field of full constraints (errors name the file)."""
    file = Path(path)
    if not file.is_file():
        raise InputError(f"field: file {file} does not exist")
    if file.suffix != ".npy":
        raise InputError(f"field: {file} is not a .npy file (a field of full p tensors)")
    try:
        arr = np.load(file, allow_pickle=False)
    except (OSError, EOFError, ValueError) as exc:
        raise InputError(f"field: cannot read {file}: {load_failure(exc)}") from None
    if not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"field: {file} holds {arr.dtype} values, not numbers")
    try:
        field_rows(arr, name=f"field {file}")
    except InputError as exc:
        text = str(exc)
        raise InputError(text if str(file) in text else f"field {file}: {text}") from None
    return np.asarray(arr, dtype=np.float64)


def homogenize_file(
    path: str | os.PathLike, *, refine: int = 1, keep_solution: bool = False, **solve: Any
):
    """Direct solve of the field in a ``.npy`` file (a one-replica Dataset of
    :func:`rgflow.homogenize.batch.homogenize_field`, the file's path in attrs
    ``field_file``); with ``keep_solution``, ``(Dataset, Homogenized)`` (the solution, for a
    figure), as ``homogenize_field`` returns it."""
    field = load_field(path)
    out = homogenize_field(field, refine=refine, keep_solution=keep_solution, **solve)
    ds = out[0] if keep_solution else out
    ds.attrs["field_file"] = str(Path(path).resolve())
    return out


def write_results(path: str | os.PathLike, ds) -> Path:
    """Write a results Dataset atomically (netCDF, h5netcdf)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    return write_netcdf(target, ds)


def read_results(path: str | os.PathLike):
    """Read a ``homogenize.nc`` into memory and check its format."""
    file = Path(path)
    ds = read_netcdf(file, "an rgflow direct-solve result")
    if ds.attrs.get("homogenize_format") != HOMOGENIZE_FORMAT:
        raise InputError(f"FILE: {file} is not an rgflow direct-solve result ({HOMOGENIZE_FORMAT})")
    return ds
