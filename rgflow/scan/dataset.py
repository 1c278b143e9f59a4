"""The scan results Dataset: its schema (format versions, variables, dimensions, checks) and
its assembly from finished task arrays, where the fits and verdicts run.

Every writer (:func:`assemble_dataset`), every reader (``rgflow show``, ``rgflow plot``,
:func:`rgflow.scan.store.open_scan`) and the checker (:func:`check_scan`) use this module.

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

import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import trust
from rgflow import verdicts as vd
from rgflow._version import __version__
from rgflow.errors import InputError
from rgflow.pool.statistics import QUANTILES
from rgflow.scan.fit import FIXED_WINDOW_RULES, TOLERANCE, PointVerdict, fit_point
from rgflow.scan.spec import POOLS, GridPoint, ScanSpec, Task, grid_points
from rgflow.scan.tasks import (
    GENERATION_VARIABLES,
    QUANTILE_VARIABLES,
    SAMPLE_DTYPE,
    generation_budget,
    sample_generations,
)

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
        "last trusted generation: the shortest of the distance check, the law check and the "
        "genealogy bound (attrs trust_rules)",
        "generation",
    ),
    "trusted_distance": (
        "last generation up to which the N and N/4 log median distances agree",
        "generation",
    ),
    "trusted_law": (
        "last generation up to which every log quantile of chart spread and chi agrees at N "
        "and N/4",
        "generation",
    ),
    "trusted_genealogy": (
        "genealogy bound: last generation with at least N_EFF_MIN effective independent "
        "draws, if the law is heavy-tailed (else the run length)",
        "generation",
    ),
    "tail_ratio": (
        "largest replica-mean ratio of the 90 % to the 50 % quantile of the chart spread up "
        "to the genealogy bound (heavy-tailed above HEAVY_TAIL_RATIO)",
        "1",
    ),
    "trust_limited_by": (
        "check that sets the trusted horizon: distance, law, genealogy or '' (run length)",
        "",
    ),
    "beyond_horizon": (
        "what the pool cannot decide past its horizon and the route that reaches further",
        "",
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
    "net_change_se": ("standard error of net_change over replicas", "1"),
    "decided_by": (
        "the number the verdict was decided by, in words (late slope, net change, trusted "
        "horizon, contraction, ...)",
        "",
    ),
    "decided_value": ("value of the number the verdict was decided by", ""),
    "decided_se": ("its standard error over replicas (NaN: none)", ""),
    "decided_lo": ("lower end of its 95 % interval (NaN: none)", ""),
    "decided_hi": ("upper end of its 95 % interval (NaN: none)", ""),
    "decided_rule": ("the comparison of the verdict rules it passed or failed", ""),
    "reason": ("why the verdict rules gave this verdict, in one sentence (detail: with every "
               "number)", ""),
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


# ------------------------------------------------------------------------------ assembly
_POINT_NUMBERS: Final = (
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


def _asymptotic_numbers(fit: PointVerdict) -> dict[str, float]:
    a = fit.asymptotic
    if a is None:
        return dict.fromkeys(
            (
                "slope_early",
                "slope_early_se",
                "slope_previous",
                "slope_previous_se",
                "slope_late",
                "slope_late_se",
                "net_change",
                "net_change_lo",
                "net_change_hi",
                "net_change_se",
                "turnover_generation",
                "trusted_generations",
                "window_start",
                "window_end",
                "asymptotic",
            ),
            math.nan,
        )
    return {
        "slope_early": a.early.mean,
        "slope_early_se": a.early.se,
        "slope_previous": a.previous.mean,
        "slope_previous_se": a.previous.se,
        "slope_late": a.late.mean,
        "slope_late_se": a.late.se,
        "net_change": a.net_change,
        "net_change_lo": a.net_change_low,
        "net_change_hi": a.net_change_high,
        "net_change_se": a.net_change_se,
        "turnover_generation": a.turnover_generation,
        "trusted_generations": float(a.trusted_generations),
        "window_start": float(a.late.start),
        "window_end": float(a.late.end),
        "asymptotic": float(a.asymptotic),
    }


def assemble_dataset(
    spec: ScanSpec,
    results: Mapping[str, Mapping[str, np.ndarray]],
    provenance: Mapping[str, Any] | None = None,
    extra_points: Sequence[tuple[GridPoint, int]] = (),
    grid: Sequence[GridPoint] | None = None,
):
    """The scan Dataset (schema: :func:`check_scan`, format ``rgflow-scan-2``) from finished
    task arrays ``results[task.key()]``; the fits and verdicts run here.

    Points with a shorter generation budget than others are NaN-padded along ``generation``.
    ``extra_points`` are ``(point, index of the grid point it escalates)`` pairs: runs of a
    pool-limited grid point at a larger N (coordinate ``escalated_from``, -1 for grid points).
    ``grid`` is ``grid_points(spec)`` when the caller has it already.
    """
    points = list(grid_points(spec) if grid is None else grid) + [p for p, _ in extra_points]
    escalated_from = [-1] * (len(points) - len(extra_points)) + [i for _, i in extra_points]
    budgets = [generation_budget(p, spec.generations) for p in points]
    n_gen = max(budgets) + 1
    kept_all = np.unique(np.concatenate([sample_generations(g) for g in budgets]))
    shape = (len(points), len(POOLS), spec.replicas, n_gen)
    land_names: list[str] = []  # ordered union over the scan's dimensions
    for d in sorted(spec.dims):
        land_names += [k for k in vd.landmark_names(d) if k not in land_names]
    n_land = len(land_names)
    data: dict[str, Any] = {}
    for name in QUANTILE_VARIABLES:
        data[name] = np.full(shape + (len(QUANTILES),), np.nan)
    for name in GENERATION_VARIABLES:
        data[name] = np.full(shape, np.nan)
    landmarks = np.full(shape + (n_land,), np.nan)
    members = min(spec.sample_size, max(p.n for p in points))
    # at the precision of the stored samples (task files and results.nc alike)
    samples = np.full((len(points), kept_all.size, members, 3, 6), np.nan, SAMPLE_DTYPE)
    fits: list[PointVerdict] = []
    for i, point in enumerate(points):
        runs = []
        names = vd.landmark_names(point.dim)
        index = [land_names.index(k) for k in names]
        for pool in range(len(POOLS)):
            pool_runs = []
            for r in range(spec.replicas):
                task = Task(point, pool, r, budgets[i], spec.seed, spec.sample_size)
                arrays = results[task.key()]
                g = arrays["chi"].shape[0]
                for name in QUANTILE_VARIABLES + GENERATION_VARIABLES:
                    data[name][i, pool, r, :g] = arrays[name]
                if "landmark_distance" in arrays:
                    landmarks[i, pool, r, :g][:, index] = arrays["landmark_distance"]
                if "sample_rows" in arrays:
                    kept = arrays.get(
                        "sample_generation", np.arange(arrays["sample_rows"].shape[0])
                    )
                    rows = arrays["sample_rows"][:, :members]
                    samples[i, np.searchsorted(kept_all, kept), : rows.shape[1]] = rows
                pool_runs.append(arrays)
            runs.append(pool_runs)
        fits.append(fit_point(point, runs))
    variables: dict[str, Any] = {}
    for name in QUANTILE_VARIABLES:
        variables[name] = (DIMS_QUANTILE, data[name])
    for name in GENERATION_VARIABLES:
        variables[name] = (DIMS_GENERATION, data[name])
    variables["landmark_distance"] = (DIMS_LANDMARK, landmarks)
    variables["sample_rows"] = (DIMS_SAMPLE, samples)
    for name in _POINT_NUMBERS:
        variables[name] = (DIMS_POINT, np.array([getattr(f, name) for f in fits], float))
    variables["contraction_quarter"] = (
        DIMS_POINT,
        np.array([f.extra["contraction_quarter"] for f in fits]),
    )
    variables["pool_limited"] = (DIMS_POINT, np.array([f.pool_limited for f in fits], np.int8))
    asym = [_asymptotic_numbers(f) for f in fits]
    for f, a in zip(fits, asym, strict=True):
        h = f.horizon
        a["trusted_generations"] = float(h.trusted)  # also for points with no invariant set
        a["trusted_distance"] = float(h.distance)
        a["trusted_law"] = float(h.law)
        a["trusted_genealogy"] = float(h.genealogy)
        a["tail_ratio"] = h.tail_ratio_max
    for name in asym[0]:
        variables[name] = (DIMS_POINT, np.array([a[name] for a in asym], float))
    for name in (
        "verdict",
        "verdict_fluctuations",
        "verdict_class",
        "verdict_fixed_window",
        "axes",
        "detail",
        "reason",
        "beyond",
    ):
        variables[name] = (DIMS_POINT, np.array([getattr(f, name) for f in fits], object))
    variables["beyond_horizon"] = variables.pop("beyond")
    bases = [f.basis if f.basis is not None else vd.Basis("", math.nan) for f in fits]
    for name, field in (("decided_by", "quantity"), ("decided_rule", "rule")):
        variables[name] = (DIMS_POINT, np.array([getattr(b, field) for b in bases], object))
    for name, field in (("decided_value", "value"), ("decided_se", "se"), ("decided_lo", "low"),
                        ("decided_hi", "high")):
        variables[name] = (DIMS_POINT, np.array([getattr(b, field) for b in bases], float))
    variables["trust_limited_by"] = (
        DIMS_POINT,
        np.array([f.horizon.limited_by for f in fits], object),
    )
    variables["landmark_nearest"] = (
        DIMS_POINT,
        np.array([f.landmark_nearest for f in fits], object),
    )
    finals = np.full((len(points), n_land), np.nan)
    slopes = np.full((len(points), n_land), np.nan)
    for i, (point, f) in enumerate(zip(points, fits, strict=True)):
        index = [land_names.index(k) for k in vd.landmark_names(point.dim)]
        finals[i, index] = f.landmark_final
        slopes[i, index] = f.landmark_slope
    variables["landmark_final"] = (("point", "landmark"), finals)
    # where the population ends: its median constraint (replica 0 of the full pool, from the
    # stored sample at the last sample generation not after the trusted horizon)
    medians = np.full((len(points), 3, 6), np.nan)
    for i, f in enumerate(fits):
        end = f.horizon.trusted
        k = int(np.searchsorted(kept_all, end, side="right")) - 1
        rows = samples[i, k].astype(float)
        c, m = (1, 3) if points[i].dim == 2 else (3, 6)
        rows = rows[:, :c, :m][np.all(np.isfinite(rows[:, :c, :m]), axis=(1, 2))]
        if rows.shape[0]:
            medians[i, :c, :m] = vd.median_constraint(rows)
    variables["median_constraint_final"] = (("point", "row", "component"), medians)
    variables["landmark_slope"] = (("point", "landmark"), slopes)
    coords = {
        "point": np.arange(len(points)),
        "pool": list(POOLS),
        "replica": np.arange(spec.replicas),
        "generation": np.arange(n_gen),
        "sample_generation": kept_all,
        "quantile": QUANTILES,
        "landmark": np.array(land_names, dtype=object),
        "dim": ("point", np.array([p.dim for p in points])),
        "ensemble": ("point", np.array([p.ensemble for p in points], dtype=object)),
        "eps": ("point", np.array([p.eps for p in points])),
        "offset": ("point", np.array([p.offset for p in points])),
        "n": ("point", np.array([p.n for p in points])),
        "schedule": ("point", np.array([p.schedule for p in points], dtype=object)),
        "mode": ("point", np.array([p.mode for p in points], dtype=object)),
        "label": ("point", np.array([p.label() for p in points], dtype=object)),
        "generations": ("point", np.array(budgets)),
        "n_check": ("point", np.array([p.check_n for p in points])),
        "escalated_from": ("point", np.array(escalated_from, dtype=int)),
    }
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs.update(
        {
            "scan_format": SCAN_FORMAT,
            "provenance": spec.to_json(),
            "seed": spec.seed,
            "rgflow_version": __version__,
            "verdict_tolerance": TOLERANCE,
            "rate_tolerance": vd.RATE_TOLERANCE,
            "min_window": vd.MIN_WINDOW,
            "verdict_rules": vd.RULES,
            "trust_rules": trust.TRUST_RULES,
            "n_eff_min": trust.N_EFF_MIN,
            "heavy_tail_ratio": trust.HEAVY_TAIL_RATIO,
            "fixed_window_rules": FIXED_WINDOW_RULES,
        }
    )
    ds.attrs.update({k: v for k, v in (provenance or {}).items() if v is not None})
    return describe(ds)
