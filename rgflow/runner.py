"""``run_pool``: the notebook-facing driver of the pool engine and lattice mode.

It strings the pure generation and statistics functions of ``rgflow.pool`` together, shows a
progress bar, and writes / resumes checkpoints through ``rgflow.io``.  A run is a function of
its parameters and seed: the same call gives bit-identical results for any numba thread count
and across kill-and-resume.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rgflow import __version__
from rgflow import ensembles as ens
from rgflow import io as rio
from rgflow import pool as pl
from rgflow import representation as rep
from rgflow import statistics as st
from rgflow.errors import InputError

QUANTILE_MEDIAN = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])
QUANTILE_VARIABLES = (
    "chi",
    "one_minus_chi",
    "distance_fpa",
    "distance_pressureless",
    "distance_median",
    "chart_spread",
    "next_chart_spread",
)
#: Default of ``run_pool(statistics=...)``.
DEFAULT_STATISTICS = "subsample"
STATISTICS = ("subsample", "exact")
SCALAR_VARIABLES = ("parent_chart_spread", "n_members", "n_reference", "n_redrawn")
D2_VARIABLES = ("hyperbolic_fraction", "compressive_fraction")


@dataclass
class PoolResult:
    """Result of :func:`run_pool`.

    Attributes
    ----------
    stats : xarray.Dataset
        Per-generation statistics, dims ``generation`` x ``quantile`` (and ``axis`` for the
        joining normal); provenance in ``attrs``.
    rows : numpy.ndarray
        Final population as canonical Mandel rows ``(N, c, m)`` (lattice: grid shape + (c, m)).
    """

    stats: xr.Dataset
    rows: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def population(self) -> np.ndarray:
        """Final population as full ``p_ijkl`` tensors (computed on access)."""
        return rep.rows_to_p(self.rows)

    @property
    def contraction(self) -> xr.DataArray:
        """Per-generation contraction factor of the chart spread (child / parent, same chart)."""
        return self.stats["chart_spread"].sel(quantile=0.5) / self.stats["parent_chart_spread"]


def _check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(f"{name}: must be {rng}, got {value}")
    return int(value)


def run_pool(
    dim: int,
    ensemble: str,
    n: int,
    generations: int,
    *,
    seed: int,
    schedule: str = "alternating",
    mode: str = "pool",
    normal: int | None = None,
    checkpoint: str | os.PathLike | None = None,
    restart: bool = False,
    progress: bool | None = None,
    on_generation: Callable[[int, np.ndarray], None] | None = None,
    statistics: str | None = None,
    reuse_buffers: bool = False,
    **ensemble_params: Any,
) -> PoolResult:
    """Iterate a disordered ensemble of block constraints with the 2x1 block map.

    Parameters
    ----------
    dim : {2, 3}
        Space dimension.
    ensemble : str
        Initial ensemble: ``near_pressureless``, ``near_fpa``, ``fpa_random_axes``,
        ``gaussian``, ``staggered`` (lattice mode) or ``from_array`` (give ``population=``, an
        array of full ``p`` or a ``.npy``/``.npz`` path).  See :mod:`rgflow.ensembles`.
    n : int
        Population size (pool), or number of cells ``L^d`` with ``L`` a power of 2 (lattice).
    generations : int
        Number of RG generations (lattice: at most ``d log2 L``).
    seed : int
        Seed of every random stream (non-negative, < 2**63).
    schedule : {"alternating", "fixed", "random_axis", "random_direction"}
        Joining normals: x, y(, z) in turn; always ``normal``; a random axis per generation; a
        uniformly random direction on the circle/sphere per generation (oblique joins).
    mode : {"pool", "lattice"}
        Population dynamics with random pairs, or the hierarchical lattice (neighbours joined,
        the grid halved each generation, keeping spatial correlations).
    normal : int, optional
        Axis index for ``schedule="fixed"``.
    checkpoint : path, optional
        After every generation the state is written here atomically; if the file exists the
        run resumes from it (it must belong to the same parameters and version, else
        ``ValueError``).  The resumed run is bit-identical to an uninterrupted one.  Before
        use the checkpoint is validated (checksums of its arrays, shape, dtype, finiteness,
        member count and generation consistent with these parameters); a damaged one raises
        :class:`rgflow.io.CheckpointDamagedError` (an ``InputError`` naming the file).
        Temporaries of writes of this checkpoint interrupted by a kill are removed first.
    restart : bool
        Ignore an existing ``checkpoint`` (damaged, or of other parameters) and start the run
        from generation 0, overwriting it.
    progress : bool, optional
        Show a tqdm bar over generations (default: only for long runs on a terminal).
    on_generation : callable, optional
        Called as ``on_generation(generation, rows)`` with the canonical rows of generation 0
        and of every new generation (for example to keep samples of the population).
    statistics : {"subsample", "exact"}, optional
        Pool mode: per-generation quantiles over a stride subsample of at most
        ``statistics.SUBSAMPLE_MEMBERS`` (65536) members of each generation (default; every
        member when the population is not larger), or over every member; lattice mode is
        always exact (its cells are spatially correlated).  The subsample's
        size and the standard error of each quantile's population level are in the
        Dataset's attrs (``statistics_members``, ``quantile_level_error``).
    reuse_buffers : bool
        With ``on_generation``: the callback keeps no reference to the ``rows`` it is given
        (it copies what it keeps), so that the run may reuse their memory for a later
        generation, as it does without a callback (spares page faults).
    **ensemble_params
        Parameters of the ensemble (e.g. ``eps``, ``isotropic``, ``angle``).

    Returns
    -------
    PoolResult
    """
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    n = _check_int("n", n, 2, 10**9)
    generations = _check_int("generations", generations, 1, 10**6)
    seed = _check_int("seed", seed, 0, 2**63 - 1)
    if mode not in pl.MODES:
        raise InputError(f"mode: unknown {mode!r}; allowed: {', '.join(pl.MODES)}")
    pl.check_schedule(schedule, dim, mode, normal)
    statistics = DEFAULT_STATISTICS if statistics is None else statistics
    if statistics not in STATISTICS:
        raise InputError(
            f"statistics: unknown {statistics!r}; allowed: {', '.join(STATISTICS)}"
        )
    members = st.SUBSAMPLE_MEMBERS if statistics == "subsample" else None
    grid_shape = pl.lattice_shape(dim, n) if mode == "lattice" else None
    if mode == "lattice" and generations > pl.max_lattice_generations(dim, n):
        raise InputError(
            f"generations: a lattice of {n} cells supports at most "
            f"{pl.max_lattice_generations(dim, n)} generations, got {generations}"
        )
    if ensemble == "staggered" and mode != "lattice":
        raise InputError("ensemble: 'staggered' is a lattice-mode field; use mode='lattice'")
    params = ens.check_parameters(ensemble, ensemble_params)
    population = params.pop("population", None)
    provenance = {
        "dim": dim,
        "ensemble": ensemble,
        "n": n,
        "generations": generations,
        "seed": seed,
        "schedule": schedule,
        "mode": mode,
        "normal": normal,
        "statistics": statistics,
        "ensemble_params": params,
        "rgflow_version": __version__,
    }
    if ensemble == "from_array":
        if isinstance(population, (str, os.PathLike)):
            provenance["population_file"] = str(population)
            population = rio.load_population(population)
        rows = ens.rows_from_population(population, dim, None if grid_shape else n, grid_shape)
        provenance["population_digest"] = _digest(rows)
    else:
        if population is not None:
            raise InputError("population: only for ensemble 'from_array'")
        rows = ens.draw_ensemble(dim, ensemble, n, seed, grid_shape, **params)

    records: dict[str, list] = {}
    start = 0
    if checkpoint is not None:
        rio.clean_stale_temporaries(Path(checkpoint).parent, Path(checkpoint).name)
    if checkpoint is not None and Path(checkpoint).exists() and not restart:
        meta, arrays = rio.load_checkpoint(checkpoint)
        if meta.get("provenance") != json.loads(json.dumps(provenance)):
            raise rio.CheckpointMismatchError(
                f"checkpoint: {checkpoint} belongs to other parameters or another rgflow version "
                f"({_first_difference(meta.get('provenance', {}), provenance)}); "
                "delete it, choose another path, or pass restart=True"
            )
        start = _check_checkpoint(checkpoint, meta, arrays, dim, n, generations, mode)
        rows = arrays["rows"]
        records = {k[len("stat_") :]: list(v) for k, v in arrays.items() if k.startswith("stat_")}

    c, m = rep.n_constraints(dim), rep.n_components(dim)
    if mode == "lattice":
        rows = rows.reshape(grid_shape + (c, m)) if start == 0 else rows

    def flat(state: np.ndarray) -> np.ndarray:
        return state.reshape(-1, c, m)

    def normal_of(generation: int):
        return pl.schedule_normal(schedule, dim, generation, seed, normal)

    # work arrays of the statistics, owned by this run (released when it returns)
    workspace = pl.StatisticsWorkspace()

    def record(state: np.ndarray, generation: int, counts: pl.StepCounts, stats=None) -> None:
        # own chart: the normal that produced this generation (generation 0: the first one);
        # next chart: the normal of the next join, whose spread is the next parent spread
        own = normal_of(max(generation, 1))
        if stats is None:
            # the lattice's cells are spatially correlated (no simple random subsample)
            stats = pl.population_statistics(
                flat(state), dim, own, normal_of(generation + 1), workspace=workspace,
                members=members if mode == "pool" else None,
            )  # fmt: skip
        parents = records.get("next_chart_spread")
        stats["parent_chart_spread"] = float(parents[-1][QUANTILE_MEDIAN]) if parents else math.nan
        stats["n_members"] = flat(state).shape[0]
        stats["n_reference"] = counts.n_reference
        stats["n_redrawn"] = counts.n_redrawn
        stats["normal"] = pl.normal_as_vector(own, dim)
        for key, value in stats.items():
            records.setdefault(key, []).append(np.asarray(value))

    if start == 0:
        record(rows, 0, pl.StepCounts())
        _save(checkpoint, provenance, 0, rows, records)
        if on_generation is not None:
            on_generation(0, rows)

    show = progress if progress is not None else (sys.stderr.isatty() and n * generations >= 10**7)
    bar = None
    if show:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=generations,
            initial=start,
            desc=f"rgflow d={dim} {ensemble}",
            unit="gen",
            leave=False,
        )
    # Two alternating buffers for the pool's generations (fresh arrays cost page faults, ~10 %
    # of a generation at N = 10^6).  Only arrays this loop made are reused: never the initial
    # population (it may be the caller's), nor any array a callback has seen.
    spare = None
    for generation in range(start + 1, generations + 1):
        stats = None
        if mode == "pool":
            parents = rows
            rows, counts, stats = pl.pool_generation_with_statistics(
                rows, dim, generation, seed, normal_of(generation), normal_of(generation + 1),
                out=spare, workspace=workspace, members=members,
            )  # fmt: skip
            made_here = generation > start + 1
            lent = on_generation is not None and not reuse_buffers
            spare = parents if made_here and not lent else None
        else:
            rows, counts = pl.lattice_generation(rows, dim, generation)
        record(rows, generation, counts, stats)
        _save(checkpoint, provenance, generation, rows, records)
        if on_generation is not None:
            on_generation(generation, rows)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    ds = _dataset(records, provenance, dim)
    # the lattice's cells are spatially correlated (no simple random subsample): always exact
    n_stat = n
    if mode == "pool" and members is not None:
        n_stat = len(range(0, n, st.subsample_stride(n, members)))
    ds.attrs["statistics_members"] = n_stat
    ds.attrs["quantile_level_error"] = json.dumps(
        [float(x) for x in st.quantile_level_error(n, n_stat, pl.QUANTILES)]
    )
    return PoolResult(stats=ds, rows=rows, params=provenance)


def _save(checkpoint, provenance, generation, rows, records) -> None:
    if checkpoint is None:
        return
    arrays = {"rows": rows}
    arrays.update({f"stat_{k}": np.asarray(v) for k, v in records.items()})
    rio.save_checkpoint(checkpoint, {"provenance": provenance, "generation": generation}, arrays)


def _check_checkpoint(
    path: str | os.PathLike,
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
    dim: int,
    n: int,
    generations: int,
    mode: str,
) -> int:
    """The generation a checkpoint of these parameters resumes from, after checking that its
    arrays are what such a run writes (``CheckpointDamagedError`` naming the file if not)."""

    def damaged(what: str) -> rio.CheckpointDamagedError:
        return rio._damaged(path, what)

    generation = meta.get("generation")
    if isinstance(generation, bool) or not isinstance(generation, int):
        raise damaged(f"generation {generation!r} is not an integer")
    if not 0 <= generation <= generations:
        raise damaged(f"generation {generation} outside 0..{generations}")
    rows = arrays.get("rows")
    if rows is None:
        raise damaged("no 'rows' array")
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    members = n // 2**generation if mode == "lattice" else n
    if rows.dtype != np.float64 or rows.shape[-2:] != (c, m):
        raise damaged(f"rows of dtype {rows.dtype} and shape {rows.shape}, expected float64 "
                      f"(..., {c}, {m})")  # fmt: skip
    if mode == "pool" and rows.shape != (n, c, m):
        raise damaged(f"{rows.shape[0] if rows.ndim else 0} members, expected n = {n}")
    if mode == "lattice" and (rows.ndim != dim + 2 or math.prod(rows.shape[:-2]) != members):
        raise damaged(f"rows of shape {rows.shape}, expected a {dim}-d grid of {members} cells")
    if not np.all(np.isfinite(rows)):
        raise damaged("rows contain NaN or inf")
    if "stat_chi" not in arrays:
        raise damaged("no statistics")
    for name, values in arrays.items():
        if name.startswith("stat_") and (values.ndim == 0 or values.shape[0] != generation + 1):
            raise damaged(f"{name} has {values.shape[:1]} entries, expected {generation + 1}")
    return generation


def _digest(rows: np.ndarray) -> str:
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(rows).tobytes()).hexdigest()[:16]


def _first_difference(old: dict, new: dict) -> str:
    new = json.loads(json.dumps(new))
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f"{key}: {old.get(key)!r} in the file, {new.get(key)!r} now"
    return "no difference found"


def _dataset(records: dict[str, list], provenance: dict, dim: int) -> xr.Dataset:
    n_gen = len(records["chi"])
    coords = {"generation": np.arange(n_gen), "quantile": pl.QUANTILES, "axis": list("xyz"[:dim])}
    data = {}
    for name in QUANTILE_VARIABLES:
        data[name] = (("generation", "quantile"), np.stack(records[name]))
    for name in SCALAR_VARIABLES + (D2_VARIABLES if dim == 2 else ()):
        data[name] = (("generation",), np.asarray(records[name], dtype=float))
    data["normal"] = (("generation", "axis"), np.stack(records["normal"]))
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        {
            k: json.dumps(v) if isinstance(v, (dict, list)) or v is None else v
            for k, v in provenance.items()
        }
    )
    descriptions = {
        "chi": "isotropic fraction |P_q (I/sqrt d)|^2 (0 on FPA, 1 on pressureless)",
        "one_minus_chi": "1 - chi, computed without cancellation",
        "distance_fpa": "projector distance to the FPA set, sqrt(2 chi)",
        "distance_pressureless": "projector distance to the pressureless set, sqrt(2 (1-chi))",
        "distance_median": "projector distance to the population's median constraint",
        "chart_spread": "|X - X_med| in the chart Q_tt = I of this generation's normal",
        "next_chart_spread": "|X - X_med| in the chart of the next generation's normal",
        "parent_chart_spread": "median |X - X_med| of the parent generation in this "
        "generation's chart (NaN at generation 0)",
        "hyperbolic_fraction": "fraction with det q < 0 (hyperbolic stress propagation)",
        "compressive_fraction": "fraction admitting a positive-definite stress (= det q < 0)",
        "n_members": "population size",
        "n_reference": "pairs with both blocks degenerate, joined by first principles",
        "n_redrawn": "rank-changing pairs replaced by a fresh pair",
        "normal": "joining normal that produced this generation (generation 0: the first)",
    }
    for name, text in descriptions.items():
        if name in ds:
            ds[name].attrs["description"] = text
    ds["quantile"].attrs["description"] = "nearest-rank quantile level"
    return ds
