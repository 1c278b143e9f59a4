"""Stability scans: a grid of pool runs, their replicas, fitted rates and verdicts (numerics).

A scan is a function of its :class:`ScanSpec` alone.  Each grid point is run ``replicas`` times
at the full population size ``n`` and at ``n // 4`` (the finite-pool check; lattice mode: the
lattice of half the side, ``n // 2**d``); every run is an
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

These fixed-window fits are kept for continuity; the point's ``verdict`` (format 2) is the
asymptotic verdict of :mod:`rgflow.verdicts` (trusted horizon from the ``n // 4`` check, early /
previous / late windows, turnovers, landmark distances), whose rules are stated there.  With
``generations = "auto"`` each point runs its own budget (:func:`generation_budget`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Final

import numpy as np
from scipy import stats as sps

from rgflow import ensembles as ens
from rgflow import pool as pl
from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.runner import QUANTILE_VARIABLES as RUN_QUANTILE_VARIABLES

TOLERANCE: Final = 0.05
LINEAR_CONTRACTION: Final = 1.0 / math.sqrt(2.0)
POOLS: Final = ("N", "N/4")
#: Default members of the stored population sample (``ScanSpec.sample_size``).
SAMPLE_MEMBERS: Final = 2048
#: Generations 0..SAMPLE_DENSE keep a population sample each; later ones every SAMPLE_EVERY.
SAMPLE_DENSE: Final = 12
SAMPLE_EVERY: Final = 10
#: Members per generation on which the landmark distances are measured (stride sample).
LANDMARK_SAMPLE: Final = 2048
#: Generation budget of ``generations = "auto"`` in pool mode, per dimension.
AUTO_GENERATIONS: Final = {2: 60, 3: 120}
MAX_GENERATIONS: Final = 400
#: Largest pool a pool-limited point is escalated to (four times N per round).
MAX_ESCALATED_N: Final = 2**20
#: Smallest resolved projector distance (double precision); distances below count as on the set.
DISTANCE_FLOOR: Final = 1e-15
#: Smallest chart spread whose child / parent ratio is resolved (chart coordinates are O(1)).
SPREAD_FLOOR: Final = 1e-8
SCAN_FORMAT: Final = "rgflow-scan-2"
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
#: Ensembles whose members share one principal-axis frame (narrow, single-axis perturbations);
#: the others have disordered axes.  Every stability statement names which.
FIXED_AXES_ENSEMBLES: Final = ("near_pressureless", "near_fpa", "staggered")
GENERATION_VARIABLES: Final = ("parent_chart_spread", "hyperbolic_fraction", "n_members")


@dataclass(frozen=True)
class ScanSpec:
    """Parameters of a scan (every field is a grid axis except generations, replicas, seed and
    sample_size).

    ``sample_size`` is the number of members of the population sample that replica 0 of the
    full pool stores at each sample generation (a stride sample; what ``results.nc``'s
    ``sample_rows`` holds and the distribution figures draw): it sets most of the size of
    ``results.nc`` and ``tasks/``, and changes no statistic or verdict except the final median
    constraint, which is taken from the sample.
    """

    dims: tuple[int, ...] = (2, 3)
    ensembles: tuple[str, ...] = ("near_pressureless", "near_fpa", "fpa_random_axes")
    eps: tuple[float, ...] = (0.001, 0.01, 0.1)
    offset: tuple[float, ...] = (0.0, 0.01)
    n: tuple[int, ...] = (32768,)
    generations: int | str = "auto"
    schedules: tuple[str, ...] = ("alternating",)
    modes: tuple[str, ...] = ("pool",)
    replicas: int = 4
    seed: int = 0
    sample_size: int = SAMPLE_MEMBERS

    def to_json(self) -> str:
        """The parameters as JSON; ``sample_size`` only when it is not the default, so that
        folders (and default ``--out`` names) of scans from before the option still match."""
        fields = asdict(self)
        if fields["sample_size"] == SAMPLE_MEMBERS:
            del fields["sample_size"]
        return json.dumps(fields, sort_keys=True)


#: Allowed values and ranges, used by validation and by the CLI's --help.
LIMITS: Final[Mapping[str, str]] = {
    "dims": "2 and/or 3",
    "ensembles": ", ".join(SCAN_ENSEMBLES),
    "eps": "each in [0, 1]",
    "offset": "each in [-1, 1] (mean displacement off the invariant set: the isotropic part of "
    "near_fpa / fpa_random_axes, the offset of near_pressureless)",
    "n": "each an integer in [16, 10^7] (lattice mode: L^d cells, L a power of 2)",
    "generations": f"'auto' (per point: pool d = 2: {AUTO_GENERATIONS[2]}, d = 3: "
    f"{AUTO_GENERATIONS[3]}; lattice: d log2 L - 2d) or an integer in [2, {MAX_GENERATIONS}] "
    "(lattice: at most d log2 L)",
    "schedules": ", ".join(pl.SCHEDULES[:1] + pl.SCHEDULES[2:]),
    "modes": ", ".join(pl.MODES),
    "replicas": "integer in [2, 64]",
    "seed": "integer in [0, 2^63 - 1]",
    "sample_size": "integer in [1, 10^7]: members of the population sample stored per sample "
    "generation (replica 0 of N; at most N)",
}


def _int_in(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise InputError(f"{name}: must be in [{low}, {high}], got {value}")
    return int(value)


def validate_spec(spec: ScanSpec) -> ScanSpec:
    """Check every field; return the spec with tuples normalised (ValueError on bad input)."""

    def seq(name: str, values: Any) -> tuple:
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            values = (values,)
        if len(values) == 0:
            raise InputError(f"{name}: needs at least one value ({LIMITS[name]})")
        return tuple(values)

    dims = tuple(_int_in("dims", d, 2, 3) for d in seq("dims", spec.dims))
    ensembles = seq("ensembles", spec.ensembles)
    for name in ensembles:
        if name not in SCAN_ENSEMBLES:
            raise InputError(f"ensembles: unknown {name!r}; allowed: {LIMITS['ensembles']}")
    eps = tuple(_float_in("eps", e, 0.0, 1.0) for e in seq("eps", spec.eps))
    offsets = tuple(_float_in("offset", e, -1.0, 1.0) for e in seq("offset", spec.offset))
    ns = tuple(_int_in("n", n, 16, 10**7) for n in seq("n", spec.n))
    if isinstance(spec.generations, str) and spec.generations != "auto":
        raise InputError(
            f"generations: expected 'auto' or an integer in [2, {MAX_GENERATIONS}], "
            f"got {spec.generations!r}"
        )
    generations = (
        "auto"
        if spec.generations == "auto"
        else _int_in("generations", spec.generations, 2, MAX_GENERATIONS)
    )
    schedules = seq("schedules", spec.schedules)
    for s in schedules:
        if s not in pl.SCHEDULES or s == "fixed":
            raise InputError(f"schedules: unknown {s!r}; allowed: {LIMITS['schedules']}")
    modes = seq("modes", spec.modes)
    for m in modes:
        if m not in pl.MODES:
            raise InputError(f"modes: unknown {m!r}; allowed: {LIMITS['modes']}")
    replicas = _int_in("replicas", spec.replicas, 2, 64)
    seed = _int_in("seed", spec.seed, 0, 2**63 - 1)
    sample_size = _int_in("sample_size", spec.sample_size, 1, 10**7)
    out = ScanSpec(
        dims, ensembles, eps, offsets, ns, generations, schedules, modes, replicas, seed,
        sample_size,
    )  # fmt: skip
    for point in grid_points(out):  # catches lattice sizes, staggered in pool mode, ...
        point.check()
    return out


def _float_in(name: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number in [{low:g}, {high:g}], got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(
            f"{name}: expected a number in [{low:g}, {high:g}], got {value!r}"
        ) from None
    if not (math.isfinite(number) and low <= number <= high):
        raise InputError(f"{name}: must be in [{low:g}, {high:g}], got {value!r}")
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
    def check_n(self) -> int:
        """Size of the finite-pool check run: ``n // 4`` in pool mode; in lattice mode the
        lattice of half the side, ``n // 2**d`` (``n // 4`` is no cube in d = 3)."""
        return self.n // 4 if self.mode == "pool" else self.n // 2**self.dim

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
            raise InputError("ensembles: 'staggered' needs modes = lattice")
        if self.mode == "lattice":
            for run, size in (("main run", self.n), ("finite-pool check", self.check_n)):
                try:
                    pl.lattice_shape(self.dim, size)
                except ValueError as exc:
                    raise InputError(f"{exc} (the {run} of n = {self.n})") from None
            if self.schedule != "alternating":
                raise InputError("schedules: lattice mode needs 'alternating'")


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
    sample_size: int = SAMPLE_MEMBERS

    @property
    def n(self) -> int:
        return self.point.n if self.pool == 0 else self.point.check_n

    @property
    def seed(self) -> int:
        """Seed derived from the scan seed and the task's physical identity."""
        text = f"{self.scan_seed}|{self.point.key()}|{self.pool}|{self.replica}"
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1

    def key(self) -> str:
        text = f"{self.point.key()}|{self.pool}|{self.replica}|{self.generations}|{self.scan_seed}"
        if self.sample_size != SAMPLE_MEMBERS:  # keys of default-sample tasks stay as before
            text += f"|sample={self.sample_size}"
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def generation_budget(point: GridPoint, generations: int | str) -> int:
    """Generations a point runs: ``generations`` itself, or its ``"auto"`` budget.

    ``"auto"``: pool mode ``AUTO_GENERATIONS[d]`` (long enough for the asymptotic windows of
    :mod:`rgflow.verdicts`: four windows of at least ``MIN_WINDOW`` generations; d = 3
    random-axes FPA ensembles turn over after about 20-35 generations); lattice mode the
    lattice's ``d log2 L`` less ``2 d`` generations (the last ones have too few cells for
    statistics); the check's lattice of half the side supports ``d`` fewer, still enough.
    """
    if generations != "auto":
        return int(generations)
    if point.mode == "lattice":
        # the check's lattice (half the side) supports d generations fewer: still enough
        return max(2, pl.max_lattice_generations(point.dim, point.n) - 2 * point.dim)
    return AUTO_GENERATIONS[point.dim]


def tasks_of(spec: ScanSpec) -> list[Task]:
    return [
        Task(p, pool, r, generation_budget(p, spec.generations), spec.seed, spec.sample_size)
        for p in grid_points(spec)
        for pool in range(len(POOLS))
        for r in range(spec.replicas)
    ]


def sample_generations(generations: int) -> np.ndarray:
    """Generations whose population sample a scan keeps: 0..SAMPLE_DENSE, then every
    SAMPLE_EVERY, and the last."""
    dense = np.arange(min(generations, SAMPLE_DENSE) + 1)
    sparse = np.arange(SAMPLE_DENSE + SAMPLE_EVERY, generations + 1, SAMPLE_EVERY)
    return np.unique(np.concatenate([dense, sparse, [generations]])).astype(int)


def run_task(task: Task, progress: bool = False) -> dict[str, np.ndarray]:
    """Run one task and return its statistics as plain arrays (picklable, no xarray).

    Every task measures the landmark distances (:func:`rgflow.verdicts.landmark_medians`) on a
    stride sample of ``LANDMARK_SAMPLE`` members per generation; ``landmark_distance`` has
    shape ``(generation, landmark)`` in the order of :func:`rgflow.verdicts.landmark_names`
    (the two set distances are the engine's exact medians).  Replica 0 of the full pool also
    keeps stride samples (``task.sample_size`` members, at most ``task.n``) of its population
    at the generations of :func:`sample_generations`, NaN-padded to ``(sample generation,
    member, 3, 6)``.
    """
    from rgflow.runner import run_pool

    point = task.point
    keep = task.pool == 0 and task.replica == 0
    kept = sample_generations(task.generations)
    members = min(task.sample_size, task.n)
    samples = np.full((kept.size, members, 3, 6), np.nan) if keep else None
    names = vd.landmark_names(point.dim)
    points = names[len(vd.SET_LANDMARKS) :]
    landmarks = np.full((task.generations + 1, len(names)), np.nan)
    start: list[np.ndarray] = []

    def collect(generation: int, rows: np.ndarray) -> None:
        flat = rows.reshape(-1, *rows.shape[-2:])
        stride = flat[:: max(1, flat.shape[0] // LANDMARK_SAMPLE)][:LANDMARK_SAMPLE]
        if generation == 0 and point.ensemble in FIXED_AXES_ENSEMBLES:
            start.append(vd.median_constraint(stride))
        medians = vd.landmark_medians(
            stride, point.dim, start[0] if start else None, orthonormal=True
        )
        landmarks[generation, len(vd.SET_LANDMARKS) :] = [medians[k] for k in points]
        if keep and generation in kept:
            k = int(np.searchsorted(kept, generation))
            sample = flat[:: max(1, flat.shape[0] // members)][:members]
            samples[k, : sample.shape[0], : sample.shape[1], : sample.shape[2]] = sample

    result = run_pool(
        point.dim,
        point.ensemble,
        task.n,
        task.generations,
        seed=task.seed,
        schedule=point.schedule,
        mode=point.mode,
        progress=progress,
        on_generation=collect,
        reuse_buffers=True,  # collect copies what it keeps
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
    median = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])
    landmarks[:, 0] = ds["distance_fpa"].values[:, median]
    landmarks[:, 1] = ds["distance_pressureless"].values[:, median]
    out["landmark_distance"] = landmarks
    if keep:
        out["sample_rows"] = samples
        out["sample_generation"] = kept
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
    asymptotic: vd.AsymptoticVerdict | None = None
    landmark_final: np.ndarray | None = None
    landmark_slope: np.ndarray | None = None
    landmark_nearest: str = ""
    axes: str = ""
    detail: str = ""
    verdict_fixed_window: str = ""


def _distance_series(run: Mapping[str, np.ndarray], cls: str) -> np.ndarray:
    median = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])
    name = {"fpa": "distance_fpa", "pressureless": "distance_pressureless"}.get(cls)
    return run[name][:, median] if name else np.full(run["chi"].shape[0], np.nan)


def _nanmean(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    """``np.nanmean`` that returns NaN for all-NaN slices without a warning (a landmark that
    does not apply, such as ``start`` of a disordered ensemble, is NaN throughout)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)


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
    fixed_window = fluct if cls == "none" else classify(dd_lo, dd_hi, 0.0)
    asym = None
    if cls == "none":
        verdict, detail = fluct, f"{fluct}: no invariant set; verdict of the fluctuations"
    else:
        # distances below DISTANCE_FLOOR are not resolved in double precision: a population
        # on the set sits at the floor (flat, neutral) instead of log 0 = -inf
        logs = [
            np.log(np.maximum([_distance_series(r, cls) for r in pool_runs], DISTANCE_FLOOR))
            for pool_runs in runs
        ]
        asym = vd.asymptotic_verdict(logs[0], logs[1], cycle=point.dim)
        verdict, detail = asym.verdict, asym.describe()
    names = vd.landmark_names(point.dim)
    land = np.array([r["landmark_distance"] for r in runs[0]])  # (replica, generation, landmark)
    end = asym.trusted_generations if asym is not None else land.shape[1] - 1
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
    axes = "fixed" if point.ensemble in FIXED_AXES_ENSEMBLES else "disordered"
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
    )


# ------------------------------------------------------------------------------ dataset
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
        "turnover_generation": a.turnover_generation,
        "trusted_generations": float(a.trusted_generations),
        "window_start": float(a.late.start),
        "window_end": float(a.late.end),
        "asymptotic": float(a.asymptotic),
    }


def escalated_point(point: GridPoint) -> GridPoint | None:
    """The same point with a four times larger pool (``None`` above ``MAX_ESCALATED_N`` or in
    lattice mode, whose size fixes its generations)."""
    if point.mode != "pool" or 4 * point.n > MAX_ESCALATED_N:
        return None
    return GridPoint(point.dim, point.ensemble, point.eps, point.offset, 4 * point.n,
                     point.schedule, point.mode)  # fmt: skip


def assemble_dataset(
    spec: ScanSpec,
    results: Mapping[str, Mapping[str, np.ndarray]],
    provenance: Mapping[str, Any] | None = None,
    extra_points: Sequence[tuple[GridPoint, int]] = (),
):
    """The scan Dataset (schema :mod:`rgflow.schema`, format ``rgflow-scan-2``) from finished
    task arrays ``results[task.key()]``; the fits and verdicts run here.

    Points with a shorter generation budget than others are NaN-padded along ``generation``.
    ``extra_points`` are ``(point, index of the grid point it escalates)`` pairs: runs of a
    pool-limited grid point at a larger N (coordinate ``escalated_from``, -1 for grid points).
    """
    import xarray as xr

    from rgflow import __version__
    from rgflow import schema as sch

    points = grid_points(spec) + [p for p, _ in extra_points]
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
        data[name] = np.full(shape + (len(pl.QUANTILES),), np.nan)
    for name in GENERATION_VARIABLES:
        data[name] = np.full(shape, np.nan)
    landmarks = np.full(shape + (n_land,), np.nan)
    members = min(spec.sample_size, max(p.n for p in points))
    samples = np.full((len(points), kept_all.size, members, 3, 6), np.nan)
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
        variables[name] = (sch.DIMS_QUANTILE, data[name])
    for name in GENERATION_VARIABLES:
        variables[name] = (sch.DIMS_GENERATION, data[name])
    variables["landmark_distance"] = (sch.DIMS_LANDMARK, landmarks)
    variables["sample_rows"] = (sch.DIMS_SAMPLE, samples)
    for name in _POINT_NUMBERS:
        variables[name] = (sch.DIMS_POINT, np.array([getattr(f, name) for f in fits], float))
    variables["contraction_quarter"] = (
        sch.DIMS_POINT,
        np.array([f.extra["contraction_quarter"] for f in fits]),
    )
    variables["pool_limited"] = (sch.DIMS_POINT, np.array([f.pool_limited for f in fits], np.int8))
    asym = [_asymptotic_numbers(f) for f in fits]
    for name in asym[0]:
        variables[name] = (sch.DIMS_POINT, np.array([a[name] for a in asym], float))
    for name in (
        "verdict",
        "verdict_fluctuations",
        "verdict_class",
        "verdict_fixed_window",
        "axes",
        "detail",
    ):
        variables[name] = (sch.DIMS_POINT, np.array([getattr(f, name) for f in fits], object))
    variables["landmark_nearest"] = (
        sch.DIMS_POINT,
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
        end = f.asymptotic.trusted_generations if f.asymptotic is not None else budgets[i]
        k = int(np.searchsorted(kept_all, end, side="right")) - 1
        rows = samples[i, k]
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
        "quantile": pl.QUANTILES,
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
            "verdict_rules": (vd.__doc__ or "").split("Rules")[-1].strip(),
            "fixed_window_rules": (__doc__ or "").split("Verdict rules")[-1].strip(),
        }
    )
    ds.attrs.update({k: v for k, v in (provenance or {}).items() if v is not None})
    return sch.describe(ds)


# ------------------------------------------------------------------------------ API
def run_scan(
    spec: ScanSpec | None = None,
    *,
    out: str | Any | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    on_done: Any = None,
    escalate: int | None = None,
    **grid: Any,
):
    """Run a stability scan and return its results as an ``xarray.Dataset``.

    Parameters
    ----------
    spec : ScanSpec, optional
        The scan's parameters; or give any of its fields as keywords (``dims=[2]``,
        ``ensembles=["near_fpa"]``, ``eps=[0.01]``, ``n=4096``, ``generations=8`` or
        ``"auto"``, ``replicas=2``, ``sample_size=512``, ...), which override ``spec``
        (default: the default scan).
    out : path, optional
        Folder for the per-run files and ``results.nc``: a rerun with the same parameters
        resumes (finished runs are not repeated) and the Dataset is also written there, as
        ``rgflow scan --out`` does.  Without it the runs go to a temporary folder that is
        removed afterwards.
    workers : int, optional
        Local worker processes.  Default 1: the runs go one after the other in this process,
        each with every numba thread.  More workers are spawned processes, which import the
        main module: in a script, call ``run_scan`` under ``if __name__ == "__main__":``
        (a notebook needs nothing).  ``rgflow scan`` uses one worker per core.
    scheduler : str, optional
        Address of a dask.distributed scheduler to send the runs to instead.
    progress : bool
        Show a progress bar over the runs.
    on_done : callable, optional
        Called with each finished :class:`Task`.
    escalate : int, optional
        Rounds of escalation: a pool-mode point whose verdict is ``pool-limited`` (the pool
        could not go far enough: N and N/4 disagree) is run again at four times N, up to
        ``MAX_ESCALATED_N``, as an extra point (``escalated_from`` names the grid point).
        Default: 1 with ``generations="auto"``, else 0.

    Returns
    -------
    xarray.Dataset
        Dims ``point``, ``pool``, ``replica``, ``generation``, ``quantile``, ``landmark``;
        per point the verdict (``verdict``, ``detail``, ``asymptotic``, ``window_start``,
        ``window_end``, ``turnover_generation``, ``trusted_generations``, ...) and the
        statistics it rests on; provenance in ``attrs``.

    Examples
    --------
    >>> ds = run_scan(dims=[2], ensembles=["near_fpa"], eps=[0.01], n=4096, generations=8,
    ...               replicas=2)  # doctest: +SKIP
    >>> ds.verdict.values  # doctest: +SKIP
    """
    import shutil
    import tempfile
    import time
    from pathlib import Path

    from rgflow import execution, scan_io

    fields = asdict(spec if spec is not None else ScanSpec())
    unknown = sorted(set(grid) - set(fields))
    if unknown:
        raise InputError(
            f"run_scan: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(fields)}"
        )
    fields.update(grid)
    for name in ("dims", "ensembles", "eps", "offset", "n", "schedules", "modes"):
        value = fields[name]
        fields[name] = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    spec = validate_spec(ScanSpec(**fields))
    workers = 1 if workers is None and scheduler is None else workers
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="rgflow-scan-"))
    try:
        scan_io.prepare_folder(folder, spec)
        tasks = tasks_of(spec)
        n_workers, threads = execution.plan_workers(len(tasks), workers)
        start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        execution.run_tasks(
            tasks, folder, workers=workers, scheduler=scheduler, on_done=on_done,
            progress=progress,
        )  # fmt: skip
        results = _load_results(scan_io, folder, tasks)
        ds = assemble_dataset(spec, results)
        rounds = (1 if spec.generations == "auto" else 0) if escalate is None else escalate
        extra: list[tuple[GridPoint, int]] = []
        grid_size = ds.sizes["point"]
        for _ in range(rounds):
            pending = []
            current = grid_points(spec) + [p for p, _ in extra]  # the Dataset's points
            origins = list(range(grid_size)) + [origin for _, origin in extra]
            for point, origin, verdict in zip(current, origins, ds.verdict.values, strict=True):
                bigger = escalated_point(point) if verdict == "pool-limited" else None
                if bigger is not None and bigger not in current:
                    pending.append((bigger, origin))
            if not pending:
                break
            new_tasks = [
                Task(
                    p,
                    pool,
                    r,
                    generation_budget(p, spec.generations),
                    spec.seed,
                    spec.sample_size,
                )  # fmt: skip
                for p, _ in pending
                for pool in range(len(POOLS))
                for r in range(spec.replicas)
            ]
            execution.run_tasks(
                new_tasks, folder, workers=workers, scheduler=scheduler, on_done=on_done,
                progress=progress,
            )  # fmt: skip
            results.update(_load_results(scan_io, folder, new_tasks))
            extra += pending
            ds = assemble_dataset(spec, results, extra_points=extra)
        provenance = scan_io.run_provenance(
            start, time.strftime("%Y-%m-%dT%H:%M:%S%z"), n_workers, threads
        )
        ds = assemble_dataset(spec, results, provenance, extra_points=extra)
        ds.attrs["escalation_rounds"] = rounds
        if out is not None:
            scan_io.write_results(folder / scan_io.RESULTS_NAME, ds)
        return ds
    finally:
        if out is None:
            shutil.rmtree(folder, ignore_errors=True)


def _load_results(scan_io: Any, folder: Any, tasks: Sequence[Task]) -> dict[str, Any]:
    results = {t.key(): scan_io.load_task(folder, t) for t in tasks}
    missing = [k for k, v in results.items() if v is None]
    if missing:
        raise RuntimeError(f"run_scan: {len(missing)} run(s) did not produce a result")
    return results
