"""Fixed-window fits of a grid point and its verdict (pure numerics on task arrays).

The fixed-window fits (contraction, drift, pool check: :data:`FIXED_WINDOW_RULES`) are kept
for continuity; a point's ``verdict`` is the asymptotic verdict of :mod:`rgflow.verdicts`
(trusted horizon from the ``n // 4`` check, early / previous / late windows, turnovers,
landmark distances), whose rules are :data:`rgflow.verdicts.RULES`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow import trust
from rgflow import verdicts as vd
from rgflow.pool.result import QUANTILE_MEDIAN
from rgflow.scan.spec import GridPoint

TOLERANCE: Final = 0.05
#: Smallest resolved projector distance (double precision); distances below count as on the set.
DISTANCE_FLOOR: Final = 1e-15
#: Smallest chart spread whose child / parent ratio is resolved (chart coordinates are O(1)).
SPREAD_FLOOR: Final = 1e-8

#: The fixed-window verdict rules (results files carry this text in ``fixed_window_rules``).
FIXED_WINDOW_RULES: Final = """(per grid point; ``TOLERANCE`` = 0.05 per generation):

* contraction factor ``c``: geometric mean over generations of the chart-spread ratio child /
  parent (same chart); replica mean with a 95 % Student-t interval.  Fluctuations are
  *stable* if the interval lies below ``1 - TOLERANCE``, *unstable* above ``1 + TOLERANCE``,
  *neutral* inside ``[1 - TOLERANCE, 1 + TOLERANCE]``, else *undecided*.
* drift ``s``: least-squares slope over generations of ``log`` median distance to the point's
  invariant set (FPA: ``sqrt(2 chi)``; pressureless: ``sqrt(2 (1 - chi))``), with its interval.
  The class verdict is *stable* (the ensemble approaches the set) if the interval lies below
  ``-TOLERANCE``, *unstable* above ``+TOLERANCE``, *neutral* inside ``+-TOLERANCE``, else
  *undecided*.  Points with no invariant set get the fluctuation verdict.
* pool-limited: contraction or drift at ``n`` and ``n // 4`` differ by more than 3 combined
  standard errors.

These fixed-window fits are kept for continuity; the point's ``verdict`` (format 2) is the
asymptotic verdict of :mod:`rgflow.verdicts` (trusted horizon of :mod:`rgflow.trust`: the
``n // 4`` distance check, the law check and the genealogy bound; early / previous / late
windows, turnovers, landmark distances), whose rules are stated there.  The contraction is
fitted over the trusted generations only; a point with no invariant set whose trusted run is
shorter than ``MIN_WINDOW`` generations is *pool-limited*.  With
``generations = "auto"`` each point runs its own budget (:func:`generation_budget`)."""


def contraction_of_run(chart_spread_median: np.ndarray, parent: np.ndarray) -> float:
    """Geometric-mean contraction over generations 1..G of child / parent chart spread.

    Generations whose parent spread is below ``SPREAD_FLOOR`` are left out: there the chart
    coordinates (of order one) no longer resolve the spread in double precision, and a long
    run of a contracting ensemble would otherwise read as neutral at its end.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 of an eps = 0 run
        ratio = chart_spread_median[1:] / parent[1:]
    resolved = np.asarray(parent[1:], dtype=float) > SPREAD_FLOOR
    ratio = ratio[np.isfinite(ratio) & (ratio > 0) & resolved]
    return float(np.exp(np.mean(np.log(ratio)))) if ratio.size else math.nan


def log_slope(series: np.ndarray) -> float:
    """Least-squares slope of ``log(series)`` against generation (positive entries only)."""
    gen = np.arange(series.shape[0], dtype=float)
    ok = np.isfinite(series) & (series > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan
    return float(np.polyfit(gen[ok], np.log(series[ok]), 1)[0])


def classify(low: float, high: float, centre: float) -> str:
    """Interval ``[low, high]`` against ``centre +- TOLERANCE``: the named view
    ``rgflow.verdicts.INTERVAL_VIEW`` of ``rgflow.verdicts.rate_class`` (one procedure)."""
    return vd.INTERVAL_VIEW[vd.rate_class(low - centre, high - centre, TOLERANCE)]


def fluctuation_verdict(
    fluct: str, contraction: tuple[float, float, float, float], trusted: int, last: int
) -> tuple[str, vd.Basis, str]:
    """Verdict of a point with no invariant set (:data:`FIXED_WINDOW_RULES`): its
    fluctuation verdict ``fluct`` (the contraction interval against ``1 +- TOLERANCE``), or
    *pool-limited* if the trusted run is shorter than ``MIN_WINDOW`` generations; with the
    number that decided it and the reason."""
    if trusted < min(vd.MIN_WINDOW, last):
        return ("pool-limited",
                vd.Basis("trusted horizon g", float(trusted),
                         rule=f"of {last}; the contraction needs {vd.MIN_WINDOW}"),
                f"the pool is trusted to g = {trusted} only, too short to fit the contraction")
    mean, se, low, high = contraction
    rule = {
        "stable": f"interval below 1 - {TOLERANCE:g}",
        "unstable": f"interval above 1 + {TOLERANCE:g}",
        "neutral": f"interval within 1 ± {TOLERANCE:g}",
    }.get(fluct, f"interval not clear of 1 ± {TOLERANCE:g}")
    meaning = {
        "stable": "fluctuations shrink",
        "unstable": "fluctuations grow",
        "neutral": "fluctuations keep their size",
    }.get(fluct, "too few replicas to tell whether the fluctuations shrink")
    return (fluct, vd.Basis("chart-spread contraction per generation", mean, se, low, high,
                            rule), meaning)


def predicted_contraction(point: GridPoint) -> float:
    """Analytic contraction of the chart spread of a point (its ensemble's
    :meth:`~rgflow.ensembles.Ensemble.predicted_contraction`)."""
    return point.record.predicted_contraction(point.dim, point.eps)


def predicted_drift(point: GridPoint) -> float:
    """Linear-theory slope of log distance to the invariant set per generation (its
    ensemble's :meth:`~rgflow.ensembles.Ensemble.predicted_drift`)."""
    return point.record.predicted_drift(point.offset)


@dataclass
class PointVerdict:
    """Fitted numbers and verdicts of one grid point (see :data:`FIXED_WINDOW_RULES`)."""

    contraction: float
    contraction_se: float
    contraction_lo: float
    contraction_hi: float
    contraction_predicted: float
    drift_chi: float
    drift_chi_lo: float
    drift_chi_hi: float
    drift_distance: float
    drift_distance_lo: float
    drift_distance_hi: float
    drift_predicted: float
    distance_final: float
    pool_limited: bool
    verdict_fluctuations: str
    verdict: str
    verdict_class: str
    extra: dict[str, float] = field(default_factory=dict)
    asymptotic: vd.AsymptoticVerdict | None = None
    landmark_final: np.ndarray | None = None
    landmark_slope: np.ndarray | None = None
    landmark_nearest: str = ""
    axes: str = ""
    detail: str = ""
    verdict_fixed_window: str = ""
    horizon: trust.TrustHorizon | None = None
    beyond: str = ""
    basis: vd.Basis | None = None
    reason: str = ""


def _distance_series(run: Mapping[str, np.ndarray], cls: str) -> np.ndarray:
    name = {"fpa": "distance_fpa", "pressureless": "distance_pressureless"}.get(cls)
    return run[name][:, QUANTILE_MEDIAN] if name else np.full(run["chi"].shape[0], np.nan)


def _nanmean(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    """``np.nanmean`` that returns NaN for all-NaN slices without a warning (a landmark that
    does not apply, such as ``start`` of a disordered ensemble, is NaN throughout)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)


def fit_point(point: GridPoint, runs: Sequence[Sequence[Mapping[str, np.ndarray]]]) -> PointVerdict:
    """Fit rates and verdicts from ``runs[pool][replica]`` statistics."""
    median = QUANTILE_MEDIAN
    cls = point.fixed_point_class
    # the trusted horizon on the whole law (rgflow.trust): every fit below stops there
    logs = [
        np.log(np.maximum([_distance_series(r, cls) for r in pool_runs], DISTANCE_FLOOR))
        for pool_runs in runs
    ]
    horizon = trust.trust_horizon(
        runs[0],
        runs[1],
        point.n,
        logs[0] if cls != "none" else None,
        logs[1] if cls != "none" else None,
        resampled=point.mode == "pool",
    )
    stop = horizon.trusted + 1
    per_pool = []
    for pool_runs in runs:
        contraction = [
            contraction_of_run(r["chart_spread"][:stop, median], r["parent_chart_spread"][:stop])
            for r in pool_runs
        ]
        drift_chi = [log_slope(r["chi"][:stop, median]) for r in pool_runs]
        drift_dist = [log_slope(_distance_series(r, cls)[:stop]) for r in pool_runs]
        final = [float(_distance_series(r, cls)[-1]) for r in pool_runs]
        per_pool.append(
            (
                vd.replica_interval(contraction),
                vd.replica_interval(drift_chi),
                vd.replica_interval(drift_dist),
                float(np.nanmean(final)) if cls != "none" else math.nan,
            )
        )
    (c, c_se, c_lo, c_hi), (dc, _, dc_lo, dc_hi), (dd, dd_se, dd_lo, dd_hi), final = per_pool[0]
    (c4, c4_se, _, _), _, (dd4, dd4_se, _, _), _ = per_pool[1]

    def differs(a, sa, b, sb) -> bool:
        if not all(math.isfinite(x) for x in (a, sa, b, sb)):
            return False
        return abs(a - b) > 3.0 * math.hypot(sa, sb) + 1e-12

    limited = differs(c, c_se, c4, c4_se) or differs(dd, dd_se, dd4, dd4_se)
    fluct = classify(c_lo, c_hi, 1.0)
    fixed_window = fluct if cls == "none" else classify(dd_lo, dd_hi, 0.0)
    asym = None
    last = runs[0][0]["chi"].shape[0] - 1
    if cls == "none":
        verdict, basis, reason = fluctuation_verdict(
            fluct, (c, c_se, c_lo, c_hi), horizon.trusted, last
        )
        reason = f"no invariant set: {reason}"
        detail = f"{verdict}: {reason} [{basis.describe()}]"
        needed = vd.MIN_WINDOW
    else:
        # distances below DISTANCE_FLOOR are not resolved in double precision: a population
        # on the set sits at the floor (flat, neutral) instead of log 0 = -inf
        asym = vd.asymptotic_verdict(logs[0], logs[1], cycle=point.dim, horizon=horizon.trusted)
        verdict, detail, basis, reason = asym.verdict, asym.describe(), asym.basis, asym.reason
        needed = 4 * vd.MIN_WINDOW  # the trusted run an asymptotic verdict needs
    if horizon.limited_by and verdict == "pool-limited":
        reason += f"; the {horizon.limited_by} check sets the horizon"
    if horizon.limited_by:
        detail += (
            f"; trusted horizon set by the {horizon.limited_by} check (distance "
            f"{horizon.distance}, law {horizon.law}, genealogy {horizon.genealogy})"
        )
    beyond = trust.beyond_horizon(point.dim, point.n, horizon.trusted, min(needed, last))
    if verdict == "pool-limited" and beyond:
        detail += "; " + beyond
    names = vd.landmark_names(point.dim)
    land = np.array([r["landmark_distance"] for r in runs[0]])  # (replica, generation, landmark)
    end = asym.trusted_generations if asym is not None else horizon.trusted
    lo, hi = asym.window if asym is not None else (max(0, end - end // 4), end)
    with np.errstate(divide="ignore", invalid="ignore"):
        landmark_final = _nanmean(land[:, end, :], axis=0)
        landmark_slope = np.array(
            [_nanmean(vd.window_slopes(np.log(land[:, :, k]), lo, hi)) for k in range(len(names))]
        )
    # nearest named constraint (a point, not a set: a set is always nearer than its points)
    sets = len(vd.SET_LANDMARKS)
    finite = np.isfinite(landmark_final[sets:])
    nearest = (
        names[sets + int(np.argmin(np.where(finite, landmark_final[sets:], np.inf)))]
        if finite.any()
        else ""
    )
    axes = point.record.axes
    return PointVerdict(
        c,
        c_se,
        c_lo,
        c_hi,
        predicted_contraction(point),
        dc,
        dc_lo,
        dc_hi,
        dd,
        dd_lo,
        dd_hi,
        predicted_drift(point),
        final,
        limited,
        fluct,
        verdict,
        cls,
        {"contraction_quarter": c4, "drift_distance_quarter": dd4},
        asym,
        landmark_final,
        landmark_slope,
        nearest,
        axes,
        detail,
        fixed_window,
        horizon,
        beyond,
        basis,
        reason,
    )
