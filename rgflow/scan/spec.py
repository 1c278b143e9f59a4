"""A scan's parameters and its units of work: :class:`ScanSpec`, :class:`GridPoint`,
:class:`Task` (data types at the bottom of :mod:`rgflow.scan`; no computation here).

Each grid point is run ``replicas`` times at the full population size ``n`` and at ``n // 4``
(the finite-pool check; lattice mode: the lattice of half the side, ``n // 2**d``); every run
is an independent :class:`Task` whose seed is derived from the scan seed and the point's
physical parameters (:func:`rgflow.seeds.derive_seed`), so adding or removing other grid
points never changes a point's numbers.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Final

from rgflow import ensembles as ens
from rgflow import schedules as sch
from rgflow.checks import float_in, int_in
from rgflow.errors import InputError
from rgflow.pool import step as pl
from rgflow.seeds import derive_seed, run_identity

POOLS: Final = ("N", "N/4")
#: Default members of the stored population sample (``ScanSpec.sample_size``): 1024 keeps
#: the default scan's folder under 50 MB (``benchmarks/bench_disk.py``); the distribution
#: figures' quantile lines come from the full population's statistics, not from the sample.
SAMPLE_MEMBERS: Final = 1024
#: The default before ``sample_size`` was an option, and until the folder size was cut: a
#: scan of this sample size is written without it (manifest, task keys), so that folders of
#: those scans still resume (``--sample-size 2048``).
LEGACY_SAMPLE_MEMBERS: Final = 2048
#: Generation budget of ``generations = "auto"`` in pool mode, per dimension.
AUTO_GENERATIONS: Final = {2: 60, 3: 120}
MAX_GENERATIONS: Final = 400
#: Ensembles a scan can run (``from_array`` is a user's population: run it with run_pool).
SCAN_ENSEMBLES: Final = ens.DRAWN_ENSEMBLES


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
    ensembles: tuple[str, ...] = ens.SET_ENSEMBLES
    eps: tuple[float, ...] = (0.001, 0.01, 0.1)
    offset: tuple[float, ...] = (0.0, 0.01)
    n: tuple[int, ...] = (32768,)
    generations: int | str = "auto"
    schedules: tuple[str, ...] = (sch.DEFAULT_SCHEDULE,)
    modes: tuple[str, ...] = ("pool",)
    replicas: int = 4
    seed: int = 0
    sample_size: int = SAMPLE_MEMBERS

    def to_json(self) -> str:
        """The parameters as JSON; ``sample_size`` only when it is not
        ``LEGACY_SAMPLE_MEMBERS``, so that folders (and default ``--out`` names) of scans from
        before the option still match."""
        fields = asdict(self)
        if fields["sample_size"] == LEGACY_SAMPLE_MEMBERS:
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
    "schedules": ", ".join(sch.LISTED_SCHEDULES),
    "modes": ", ".join(pl.MODES),
    "replicas": "integer in [2, 64]",
    "seed": "integer in [0, 2^63 - 1]",
    "sample_size": "integer in [1, 10^7]: members of the population sample stored per sample "
    "generation (replica 0 of N; at most N)",
}


def validate_spec(spec: ScanSpec) -> ScanSpec:
    """Check every field; return the spec with tuples normalised (ValueError on bad input)."""

    def seq(name: str, values: Any) -> tuple:
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            values = (values,)
        if len(values) == 0:
            raise InputError(f"{name}: needs at least one value ({LIMITS[name]})")
        return tuple(values)

    dims = tuple(int_in("dims", d, 2, 3) for d in seq("dims", spec.dims))
    ensembles = seq("ensembles", spec.ensembles)
    for name in ensembles:
        if name not in SCAN_ENSEMBLES:
            raise InputError(f"ensembles: unknown {name!r}; allowed: {LIMITS['ensembles']}")
    eps = tuple(float_in("eps", e, 0.0, 1.0) for e in seq("eps", spec.eps))
    offsets = tuple(float_in("offset", e, -1.0, 1.0) for e in seq("offset", spec.offset))
    ns = tuple(int_in("n", n, 16, 10**7) for n in seq("n", spec.n))
    if isinstance(spec.generations, str) and spec.generations != "auto":
        raise InputError(
            f"generations: expected 'auto' or an integer in [2, {MAX_GENERATIONS}], "
            f"got {spec.generations!r}"
        )
    generations = (
        "auto"
        if spec.generations == "auto"
        else int_in("generations", spec.generations, 2, MAX_GENERATIONS)
    )
    schedules = seq("schedules", spec.schedules)
    for s in schedules:
        if s not in sch.LISTED_SCHEDULES:
            raise InputError(f"schedules: unknown {s!r}; allowed: {LIMITS['schedules']}")
    modes = seq("modes", spec.modes)
    for m in modes:
        if m not in pl.MODES:
            raise InputError(f"modes: unknown {m!r}; allowed: {LIMITS['modes']}")
    replicas = int_in("replicas", spec.replicas, 2, 64)
    seed = int_in("seed", spec.seed, 0, 2**63 - 1)
    sample_size = int_in("sample_size", spec.sample_size, 1, 10**7)
    out = ScanSpec(
        dims, ensembles, eps, offsets, ns, generations, schedules, modes, replicas, seed,
        sample_size,
    )  # fmt: skip
    for point in grid_points(out):  # catches lattice sizes, staggered in pool mode, ...
        point.check()
    return out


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
    def record(self) -> ens.Ensemble:
        """The ensemble's record (:class:`rgflow.ensembles.Ensemble`)."""
        return ens.ENSEMBLE_RECORDS[self.ensemble]

    @property
    def fixed_point_class(self) -> str:
        return self.record.fixed_point_class

    def ensemble_params(self) -> dict[str, float]:
        spec = ens.PARAMETERS[self.ensemble]
        params: dict[str, float] = {}
        if "eps" in spec:
            params["eps"] = self.eps
        name = self.record.offset_parameter
        if name is not None:
            params[name] = self.offset
        return params

    def label(self) -> str:
        parts = [f"d={self.dim}", self.ensemble]
        if "eps" in ens.PARAMETERS[self.ensemble]:
            parts.append(f"eps={self.eps:g}")
        if self.record.offset_parameter is not None and self.offset:
            parts.append(f"offset={self.offset:g}")
        parts.append(f"N={self.n}")
        if self.schedule != sch.DEFAULT_SCHEDULE:
            parts.append(self.schedule)
        if self.mode != "pool":
            parts.append(self.mode)
        return " ".join(parts)

    def key(self) -> str:
        """The point's identity (:func:`rgflow.seeds.run_identity`)."""
        return run_identity(**asdict(self))

    def check(self) -> None:
        if self.record.lattice_only and self.mode != "lattice":
            raise InputError(f"ensembles: {self.ensemble!r} needs modes = lattice")
        if self.mode == "lattice":
            for run, size in (("main run", self.n), ("finite-pool check", self.check_n)):
                try:
                    pl.lattice_shape(self.dim, size)
                except ValueError as exc:
                    raise InputError(f"{exc} (the {run} of n = {self.n})") from None
            if not sch.schedule(self.schedule).lattice:
                allowed = " or ".join(repr(s) for s in sch.LATTICE_SCHEDULES)
                raise InputError(f"schedules: lattice mode needs {allowed}")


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
            off if ens.ENSEMBLE_RECORDS[name].offset_parameter is not None else 0.0,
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
        return derive_seed(self.scan_seed, self.point.key(), self.pool, self.replica)

    def key(self) -> str:
        text = f"{self.point.key()}|{self.pool}|{self.replica}|{self.generations}|{self.scan_seed}"
        if self.sample_size != LEGACY_SAMPLE_MEMBERS:  # keys of older folders' tasks stay
            text += f"|sample={self.sample_size}"
        return hashlib.sha256(text.encode()).hexdigest()[:20]
