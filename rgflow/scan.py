"""Stability scans: a grid of pool runs, their replicas, fitted rates and verdicts (numerics).

A scan is a function of its :class:`ScanSpec` alone.  Each grid point is run ``replicas`` times
at the full population size ``n`` and at ``n // 4`` (the finite-pool check); every run is an
independent :class:`Task` whose seed is derived from the scan seed and the point's physical
parameters, so adding or removing other grid points never changes a point's numbers.

Verdict rules (per grid point; ``TOLERANCE`` = 0.05 per generation):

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
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Final

import numpy as np
from scipy import stats as sps

from rgflow import ensembles as ens
from rgflow import pool as pl
from rgflow.runner import QUANTILE_VARIABLES as RUN_QUANTILE_VARIABLES

TOLERANCE: Final = 0.05
LINEAR_CONTRACTION: Final = 1.0 / math.sqrt(2.0)
POOLS: Final = ("N", "N/4")
SAMPLE_MEMBERS: Final = 2048
SCAN_FORMAT: Final = "rgflow-scan-1"
SCAN_ENSEMBLES: Final = (
    "near_pressureless",
    "near_fpa",
    "fpa_random_axes",
    "gaussian",
    "staggered",
)
CLASS_OF_ENSEMBLE: Final = {
    "near_pressureless": "pressureless",
    "near_fpa": "fpa",
    "fpa_random_axes": "fpa",
    "gaussian": "none",
    "staggered": "none",
}
#: Per-generation quantile statistics kept in scan results (the runner's, less the next chart).
#: The ensemble parameter that displaces the mean off the point's invariant set.
OFFSET_PARAMETER: Final = {
    "near_pressureless": "offset",
    "near_fpa": "isotropic",
    "fpa_random_axes": "isotropic",
}
QUANTILE_VARIABLES: Final = tuple(v for v in RUN_QUANTILE_VARIABLES if v != "next_chart_spread")
GENERATION_VARIABLES: Final = ("parent_chart_spread", "hyperbolic_fraction", "n_members")


@dataclass(frozen=True)
class ScanSpec:
    """Parameters of a scan (every field is a grid axis except generations, replicas, seed)."""

    dims: tuple[int, ...] = (2, 3)
    ensembles: tuple[str, ...] = ("near_pressureless", "near_fpa", "fpa_random_axes")
    eps: tuple[float, ...] = (0.001, 0.01, 0.1)
    offset: tuple[float, ...] = (0.0, 0.01)
    n: tuple[int, ...] = (32768,)
    generations: int = 12
    schedules: tuple[str, ...] = ("alternating",)
    modes: tuple[str, ...] = ("pool",)
    replicas: int = 4
    seed: int = 0

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


#: Allowed values and ranges, used by validation and by the CLI's --help.
LIMITS: Final[Mapping[str, str]] = {
    "dims": "2 and/or 3",
    "ensembles": ", ".join(SCAN_ENSEMBLES),
    "eps": "each in [0, 1]",
    "offset": "each in [-1, 1] (mean displacement off the invariant set: the isotropic part of "
    "near_fpa / fpa_random_axes, the offset of near_pressureless)",
    "n": "each an integer in [16, 10^7] (lattice mode: L^d cells, L a power of 2)",
    "generations": "integer in [2, 200] (lattice: at most d log2 L)",
    "schedules": ", ".join(pl.SCHEDULES[:1] + pl.SCHEDULES[2:]),
    "modes": ", ".join(pl.MODES),
    "replicas": "integer in [2, 64]",
    "seed": "integer in [0, 2^63 - 1]",
}


def _int_in(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name}: must be in [{low}, {high}], got {value}")
    return int(value)


def validate_spec(spec: ScanSpec) -> ScanSpec:
    """Check every field; return the spec with tuples normalised (ValueError on bad input)."""

    def seq(name: str, values: Any) -> tuple:
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            values = (values,)
        if len(values) == 0:
            raise ValueError(f"{name}: needs at least one value ({LIMITS[name]})")
        return tuple(values)

    dims = tuple(_int_in("dims", d, 2, 3) for d in seq("dims", spec.dims))
    ensembles = seq("ensembles", spec.ensembles)
    for name in ensembles:
        if name not in SCAN_ENSEMBLES:
            raise ValueError(f"ensembles: unknown {name!r}; allowed: {LIMITS['ensembles']}")
    eps = tuple(_float_in("eps", e, 0.0, 1.0) for e in seq("eps", spec.eps))
    offsets = tuple(_float_in("offset", e, -1.0, 1.0) for e in seq("offset", spec.offset))
    ns = tuple(_int_in("n", n, 16, 10**7) for n in seq("n", spec.n))
    generations = _int_in("generations", spec.generations, 2, 200)
    schedules = seq("schedules", spec.schedules)
    for s in schedules:
        if s not in pl.SCHEDULES or s == "fixed":
            raise ValueError(f"schedules: unknown {s!r}; allowed: {LIMITS['schedules']}")
    modes = seq("modes", spec.modes)
    for m in modes:
        if m not in pl.MODES:
            raise ValueError(f"modes: unknown {m!r}; allowed: {LIMITS['modes']}")
    replicas = _int_in("replicas", spec.replicas, 2, 64)
    seed = _int_in("seed", spec.seed, 0, 2**63 - 1)
    out = ScanSpec(dims, ensembles, eps, offsets, ns, generations, schedules, modes, replicas, seed)
    for point in grid_points(out):  # catches lattice sizes, staggered in pool mode, ...
        point.check()
    return out


def _float_in(name: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name}: expected a number in [{low:g}, {high:g}], got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}: expected a number in [{low:g}, {high:g}], got {value!r}"
        ) from None
    if not (math.isfinite(number) and low <= number <= high):
        raise ValueError(f"{name}: must be in [{low:g}, {high:g}], got {value!r}")
    return number


# ------------------------------------------------------------------------------ grid
@dataclass(frozen=True)
class GridPoint:
    """One physical parameter set of a scan."""

    dim: int
    ensemble: str
    eps: float
    offset: float
    n: int
    schedule: str
    mode: str

    @property
    def fixed_point_class(self) -> str:
        return CLASS_OF_ENSEMBLE[self.ensemble]

    def ensemble_params(self) -> dict[str, float]:
        spec = ens.PARAMETERS[self.ensemble]
        params: dict[str, float] = {}
        if "eps" in spec:
            params["eps"] = self.eps
        name = OFFSET_PARAMETER.get(self.ensemble)
        if name is not None:
            params[name] = self.offset
        return params

    def label(self) -> str:
        parts = [f"d={self.dim}", self.ensemble]
        if "eps" in ens.PARAMETERS[self.ensemble]:
            parts.append(f"eps={self.eps:g}")
        if self.ensemble in OFFSET_PARAMETER and self.offset:
            parts.append(f"offset={self.offset:g}")
        parts.append(f"N={self.n}")
        if self.schedule != "alternating":
            parts.append(self.schedule)
        if self.mode != "pool":
            parts.append(self.mode)
        return " ".join(parts)

    def key(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    def check(self) -> None:
        if self.ensemble == "staggered" and self.mode != "lattice":
            raise ValueError("ensembles: 'staggered' needs modes = lattice")
        if self.mode == "lattice":
            for size in (self.n, self.n // 4):
                pl.lattice_shape(self.dim, size)
            if self.schedule != "alternating":
                raise ValueError("schedules: lattice mode needs 'alternating'")


def grid_points(spec: ScanSpec) -> list[GridPoint]:
    """Grid points in a fixed order; axes an ensemble does not have collapse to one value."""
    points: list[GridPoint] = []
    seen: set[str] = set()
    for dim, name, eps, off, n, schedule, mode in itertools.product(
        spec.dims, spec.ensembles, spec.eps, spec.offset, spec.n, spec.schedules, spec.modes
    ):
        params = ens.PARAMETERS[name]
        point = GridPoint(
            dim,
            name,
            eps if "eps" in params else 0.0,
            off if name in OFFSET_PARAMETER else 0.0,
            n,
            schedule,
            mode,
        )
        if point.key() not in seen:
            seen.add(point.key())
            points.append(point)
    return points


@dataclass(frozen=True)
class Task:
    """One run: a grid point, a pool size (full or quarter) and a replica."""

    point: GridPoint
    pool: int  # index into POOLS
    replica: int
    generations: int
    scan_seed: int

    @property
    def n(self) -> int:
        return self.point.n if self.pool == 0 else self.point.n // 4

    @property
    def seed(self) -> int:
        """Seed derived from the scan seed and the task's physical identity."""
        text = f"{self.scan_seed}|{self.point.key()}|{self.pool}|{self.replica}"
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1

    def key(self) -> str:
        text = f"{self.point.key()}|{self.pool}|{self.replica}|{self.generations}|{self.scan_seed}"
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def tasks_of(spec: ScanSpec) -> list[Task]:
    return [
        Task(p, pool, r, spec.generations, spec.seed)
        for p in grid_points(spec)
        for pool in range(len(POOLS))
        for r in range(spec.replicas)
    ]


def run_task(task: Task, progress: bool = False) -> dict[str, np.ndarray]:
    """Run one task and return its statistics as plain arrays (picklable, no xarray).

    Replica 0 of the full pool also keeps stride samples (<= ``SAMPLE_MEMBERS``) of its
    population at every generation, NaN-padded to ``(generation, member, 3, 6)``.
    """
    from rgflow.runner import run_pool

    point = task.point
    keep = task.pool == 0 and task.replica == 0
    samples = np.full((task.generations + 1, SAMPLE_MEMBERS, 3, 6), np.nan) if keep else None

    def collect(generation: int, rows: np.ndarray) -> None:
        flat = rows.reshape(-1, *rows.shape[-2:])
        sample = flat[:: max(1, flat.shape[0] // SAMPLE_MEMBERS)][:SAMPLE_MEMBERS]
        samples[generation, : sample.shape[0], : sample.shape[1], : sample.shape[2]] = sample

    result = run_pool(
        point.dim,
        point.ensemble,
        task.n,
        task.generations,
        seed=task.seed,
        schedule=point.schedule,
        mode=point.mode,
        progress=progress,
        on_generation=collect if keep else None,
        **point.ensemble_params(),
    )
    ds = result.stats
    out = {name: ds[name].values for name in QUANTILE_VARIABLES}
    out["parent_chart_spread"] = ds["parent_chart_spread"].values
    out["n_members"] = ds["n_members"].values.astype(float)
    out["hyperbolic_fraction"] = (
        ds["hyperbolic_fraction"].values
        if point.dim == 2
        else np.full(task.generations + 1, np.nan)
    )
    if keep:
        out["sample_rows"] = samples
    return out


# ------------------------------------------------------------------------------ fits
def mean_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float, float, float]:
    """Mean, standard error and Student-t interval of replica values (NaN-free)."""
    vals = np.asarray(values, dtype=float)
    vals = vals[np.isfinite(vals)]
    if vals.size < 2:
        return (float(vals.mean()) if vals.size else math.nan, math.nan, math.nan, math.nan)
    mean = float(vals.mean())
    se = float(vals.std(ddof=1) / math.sqrt(vals.size))
    half = float(sps.t.ppf(0.5 + level / 2, vals.size - 1)) * se
    return mean, se, mean - half, mean + half


def contraction_of_run(chart_spread_median: np.ndarray, parent: np.ndarray) -> float:
    """Geometric-mean contraction over generations 1..G of child / parent chart spread."""
    ratio = chart_spread_median[1:] / parent[1:]
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    return float(np.exp(np.mean(np.log(ratio)))) if ratio.size else math.nan


def log_slope(series: np.ndarray) -> float:
    """Least-squares slope of ``log(series)`` against generation (positive entries only)."""
    gen = np.arange(series.shape[0], dtype=float)
    ok = np.isfinite(series) & (series > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan
    return float(np.polyfit(gen[ok], np.log(series[ok]), 1)[0])


def classify(low: float, high: float, centre: float) -> str:
    """Interval ``[low, high]`` against ``centre +- TOLERANCE``."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "undecided"
    if high < centre - TOLERANCE:
        return "stable"
    if low > centre + TOLERANCE:
        return "unstable"
    if centre - TOLERANCE <= low and high <= centre + TOLERANCE:
        return "neutral"
    return "undecided"


def predicted_contraction(point: GridPoint) -> float:
    """Analytic contraction of the chart spread, where the theory gives one.

    Near a fixed point the join averages two independent chart coordinates: 1/sqrt2 per
    generation (``symbolic.stability``'s linear recursion halves the covariance).  For
    ``fpa_random_axes`` in d = 2 the chart coordinate is ``tan 2 theta``, a standard Cauchy
    variable whose law is stable under averaging: contraction 1.
    """
    if point.ensemble in ("near_pressureless", "near_fpa"):
        return LINEAR_CONTRACTION
    if point.ensemble == "fpa_random_axes" and point.dim == 2 and point.eps == 0.0:
        return 1.0
    return math.nan


def predicted_drift(point: GridPoint) -> float:
    """Linear-theory slope of log distance to the invariant set per generation.

    Near a fixed point the members' distance to the set is the fluctuation spread plus the mean
    offset: a centred ensemble approaches the set like the spread, ``log(1/sqrt2) = -0.347`` per
    generation (until the second-order drift, O(eps^2), is reached); a mean offset is conserved
    by the exact recursion, so an offset ensemble with small fluctuations has slope 0 (neutral).
    """
    if point.ensemble not in ("near_pressureless", "near_fpa"):
        return math.nan
    return 0.0 if point.offset else math.log(LINEAR_CONTRACTION)


@dataclass
class PointVerdict:
    """Fitted numbers and verdicts of one grid point (see the module docstring)."""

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


def _distance_series(run: Mapping[str, np.ndarray], cls: str) -> np.ndarray:
    median = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])
    name = {"fpa": "distance_fpa", "pressureless": "distance_pressureless"}.get(cls)
    return run[name][:, median] if name else np.full(run["chi"].shape[0], np.nan)


def fit_point(point: GridPoint, runs: Sequence[Sequence[Mapping[str, np.ndarray]]]) -> PointVerdict:
    """Fit rates and verdicts from ``runs[pool][replica]`` statistics."""
    median = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])
    cls = point.fixed_point_class
    per_pool = []
    for pool_runs in runs:
        contraction = [
            contraction_of_run(r["chart_spread"][:, median], r["parent_chart_spread"])
            for r in pool_runs
        ]
        drift_chi = [log_slope(r["chi"][:, median]) for r in pool_runs]
        drift_dist = [log_slope(_distance_series(r, cls)) for r in pool_runs]
        final = [float(_distance_series(r, cls)[-1]) for r in pool_runs]
        per_pool.append(
            (
                mean_interval(contraction),
                mean_interval(drift_chi),
                mean_interval(drift_dist),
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
    verdict = fluct if cls == "none" else classify(dd_lo, dd_hi, 0.0)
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
    )
