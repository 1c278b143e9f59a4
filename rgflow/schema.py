"""The scan results schema, in one place: format versions, variables, dimensions, checks.

Every writer (:func:`rgflow.scan_io.build_dataset`), every reader (``rgflow show``,
``rgflow plot``, :func:`open_scan`) and the checker (:func:`check_scan`) use this module.

Formats
-------
``rgflow-scan-1``
    Fixed-window fits (contraction, drift, pool check) and a verdict per point.
``rgflow-scan-2``
    Adds the asymptotic verdict procedure (:mod:`rgflow.verdicts`): early / late window
    slopes, turnover generation, trusted horizon of the pool, landmark distances and the
    verdict with the window it rests on.  Files of format 1 still open everywhere.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Final

import xarray as xr

from rgflow.errors import InputError

SCAN_FORMAT: Final = "rgflow-scan-2"
#: Formats every reader accepts (older files stay readable).
READABLE_FORMATS: Final = ("rgflow-scan-1", "rgflow-scan-2")

#: Variables every readable scan result has (format 1 and 2).
REQUIRED_VARIABLES: Final = (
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

DIMS_QUANTILE: Final = ("point", "pool", "replica", "generation", "quantile")
DIMS_GENERATION: Final = ("point", "pool", "replica", "generation")
#: Format 2 keeps samples at the generations of the ``sample_generation`` coordinate (format 1:
#: at every ``generation``); :func:`sample_dimension` tells which.
DIMS_SAMPLE: Final = ("point", "sample_generation", "member", "row", "component")
DIMS_LANDMARK: Final = ("point", "pool", "replica", "generation", "landmark")
DIMS_POINT: Final = ("point",)

#: name -> (description, units) of every data variable a writer may produce.
VARIABLES: Final[dict[str, tuple[str, str]]] = {
    "chi": ("isotropic fraction |P_q (I/sqrt d)|^2 per generation (quantiles)", "1"),
    "one_minus_chi": ("1 - chi, computed without cancellation (quantiles)", "1"),
    "distance_fpa": ("projector distance to the FPA set, sqrt(2 chi) (quantiles)", "1"),
    "distance_pressureless": (
        "projector distance to the pressureless set, sqrt(2 (1 - chi)) (quantiles)",
        "1",
    ),
    "distance_median": ("projector distance to the population's median constraint", "1"),
    "chart_spread": ("|X - X_med| in the chart Q_tt = I of this generation's normal", "1"),
    "parent_chart_spread": (
        "median chart spread of the parent generation in this generation's chart",
        "1",
    ),
    "hyperbolic_fraction": ("fraction with det q < 0 (d = 2; NaN in d = 3)", "1"),
    "n_members": ("population size", "members"),
    "landmark_distance": (
        "median projector distance of the population to each landmark constraint or set",
        "1",
    ),
    "sample_rows": ("stride sample of the population, canonical Mandel rows (NaN padded)", "1"),
    "contraction": ("replica mean of the geometric-mean chart-spread contraction", "1/generation"),
    "contraction_se": ("standard error of contraction over replicas", "1/generation"),
    "contraction_lo": ("lower end of the 95 % Student-t interval of contraction", "1/generation"),
    "contraction_hi": ("upper end of the 95 % Student-t interval of contraction", "1/generation"),
    "contraction_predicted": ("linear-theory contraction (NaN where none)", "1/generation"),
    "contraction_quarter": ("contraction of the N/4 finite-pool check", "1/generation"),
    "drift_chi": ("slope of log median chi per generation over the whole run", "1/generation"),
    "drift_chi_lo": ("lower end of the 95 % interval of drift_chi", "1/generation"),
    "drift_chi_hi": ("upper end of the 95 % interval of drift_chi", "1/generation"),
    "drift_distance": (
        "slope of log median distance to the point's invariant set over the whole run",
        "1/generation",
    ),
    "drift_distance_lo": ("lower end of the 95 % interval of drift_distance", "1/generation"),
    "drift_distance_hi": ("upper end of the 95 % interval of drift_distance", "1/generation"),
    "drift_predicted": ("linear-theory slope of log distance (NaN where none)", "1/generation"),
    "distance_final": ("median distance to the invariant set at the last generation", "1"),
    "pool_limited": ("1 if N and N/4 disagree beyond 3 standard errors", "1"),
    "verdict": ("verdict of the point (see attrs verdict_rules)", ""),
    "verdict_fluctuations": ("verdict of the chart-spread contraction", ""),
    "verdict_class": ("invariant set the point is tested against", ""),
    # format 2: asymptotic verdicts
    "slope_early": ("slope of log distance in the early window (replica mean)", "1/generation"),
    "slope_early_se": ("standard error of slope_early over replicas", "1/generation"),
    "slope_late": ("slope of log distance in the late window (replica mean)", "1/generation"),
    "slope_late_se": ("standard error of slope_late over replicas", "1/generation"),
    "slope_previous": (
        "slope of log distance in the window just before the late one (replica mean)",
        "1/generation",
    ),
    "slope_previous_se": ("standard error of slope_previous over replicas", "1/generation"),
    "turnover_generation": (
        "generation of the extremum of the replica-mean log distance where the drift "
        "changes sign (NaN: no turnover)",
        "generation",
    ),
    "trusted_generations": (
        "last generation up to which N and N/4 agree within 3 standard errors",
        "generation",
    ),
    "window_start": ("first generation of the window the verdict rests on", "generation"),
    "window_end": ("last generation of the window the verdict rests on", "generation"),
    "asymptotic": ("1 if the late drift rate is settled (the verdict is asymptotic)", "1"),
    "landmark_nearest": (
        "named constraint (point landmark, or the start point) nearest to the population at "
        "the last trusted generation",
        "",
    ),
    "landmark_final": (
        "replica-mean median distance to each landmark at the last trusted generation",
        "1",
    ),
    "landmark_slope": ("late-window slope of log distance to each landmark", "1/generation"),
    "median_constraint_final": (
        "median constraint at the end (orthonormal Mandel rows; d = 2 uses row 0, components "
        "0-2; NaN padded)",
        "1",
    ),
    "escalated_from": (
        "grid point this point re-runs at four times N because it was pool-limited (-1: a "
        "grid point)",
        "",
    ),
    "axes": ("'fixed' (one principal-axis frame) or 'disordered' (random frames)", ""),
    "verdict_fixed_window": (
        "format-1 verdict: drift over the whole run against +-verdict_tolerance (not asymptotic)",
        "",
    ),
    "detail": ("one-line account of the verdict and the numbers it rests on", ""),
    "net_change": ("change of log distance over the trusted run (replica mean)", "1"),
    "net_change_lo": ("lower end of the 95 % interval of net_change", "1"),
    "net_change_hi": ("upper end of the 95 % interval of net_change", "1"),
}


def sample_dimension(ds: xr.Dataset) -> str:
    """Name of the generation dimension of ``sample_rows`` (format 1: ``generation``)."""
    return "sample_generation" if "sample_generation" in ds["sample_rows"].dims else "generation"


def describe(ds: xr.Dataset) -> xr.Dataset:
    """Attach ``description`` and ``units`` attributes to every known variable (in place)."""
    for name, (text, units) in VARIABLES.items():
        if name in ds.variables:
            ds[name].attrs["description"] = text
            ds[name].attrs["units"] = units
    return ds


def check_scan(ds: Any, name: str = "dataset") -> xr.Dataset:
    """Return ``ds`` if it is a readable scan result, else raise :class:`InputError`."""
    if not isinstance(ds, xr.Dataset):
        raise InputError(f"{name} is not an rgflow scan result (not an xarray.Dataset)")
    fmt = ds.attrs.get("scan_format")
    if fmt not in READABLE_FORMATS:
        got = "no scan_format attribute" if fmt is None else f"scan_format {fmt!r}"
        raise InputError(
            f"{name} is not an rgflow scan result ({got}; need one of "
            f"{', '.join(READABLE_FORMATS)})"
        )
    missing = [v for v in REQUIRED_VARIABLES if v not in ds.variables]
    missing += [c for c in REQUIRED_COORDS if c not in ds.coords]
    if "point" not in ds.dims:
        missing.append("dimension 'point'")
    if missing:
        raise InputError(
            f"{name} is not a complete rgflow scan result (missing: {', '.join(missing)}); "
            "truncated?"
        )
    return ds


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


def open_scan(path: str | os.PathLike) -> xr.Dataset:
    """Read a scan results file (netCDF via h5netcdf) into memory and check it."""
    return check_scan(read_netcdf(path), f"FILE: {Path(path)}")
