"""Validation, provenance and the initial population of a pool run."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from rgflow import ensembles as ens
from rgflow._version import __version__
from rgflow.checks import int_in, one_of
from rgflow.errors import InputError
from rgflow.files.populations import load_population
from rgflow.pool import statistics as st
from rgflow.pool import step

#: Default of ``run_pool(statistics=...)``.
DEFAULT_STATISTICS = "subsample"
STATISTICS = ("subsample", "exact")


@dataclass(frozen=True)
class RunSetup:
    """A checked run: its provenance (every parameter that fixes its numbers), the initial
    population (canonical rows; lattice mode: flat cells), the statistics subsample size
    (None: every member) and the lattice's grid shape (None in pool mode)."""

    provenance: dict[str, Any]
    rows: np.ndarray
    members: int | None
    grid_shape: tuple[int, ...] | None


def prepare_run(
    dim: int,
    ensemble: str,
    n: int,
    generations: int,
    seed: int,
    schedule: str,
    mode: str,
    normal: int | None,
    statistics: str | None,
    ensemble_params: dict[str, Any],
    schedule_seed: int | None = None,
) -> RunSetup:
    """Check every argument of :func:`rgflow.pool.run_pool` (one-line
    :class:`~rgflow.errors.InputError`\\ s naming the argument) and draw or load the initial
    population."""
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    n = int_in("n", n, 2, 10**9)
    generations = int_in("generations", generations, 1, 10**6)
    seed = int_in("seed", seed, 0, 2**63 - 1)
    one_of("mode", mode, step.MODES)
    step.check_schedule(schedule, dim, mode, normal)
    statistics = DEFAULT_STATISTICS if statistics is None else statistics
    one_of("statistics", statistics, STATISTICS)
    members = st.SUBSAMPLE_MEMBERS if statistics == "subsample" else None
    grid_shape = step.lattice_shape(dim, n) if mode == "lattice" else None
    if mode == "lattice" and generations > step.max_lattice_generations(dim, n):
        raise InputError(
            f"generations: a lattice of {n} cells supports at most "
            f"{step.max_lattice_generations(dim, n)} generations, got {generations}"
        )
    record = ens.ensemble(ensemble)
    if record.lattice_only and mode != "lattice":
        raise InputError(f"ensemble: {ensemble!r} is a lattice-mode field; use mode='lattice'")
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
    if schedule_seed is not None:  # only when given: provenance of older runs stays valid
        provenance["schedule_seed"] = int_in("schedule_seed", schedule_seed, 0, 2**63 - 1)
    if not record.drawn:  # a user's population
        if isinstance(population, (str, os.PathLike)):
            provenance["population_file"] = str(population)
            population = load_population(population)
        rows = ens.rows_from_population(population, dim, None if grid_shape else n, grid_shape)
        provenance["population_digest"] = _digest(rows)
    else:
        if population is not None:
            raise InputError("population: only for ensemble 'from_array'")
        rows = ens.draw_ensemble(dim, ensemble, n, seed, grid_shape, **params)
    return RunSetup(provenance, rows, members, grid_shape)


def _digest(rows: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(rows).tobytes()).hexdigest()[:16]
