"""A scan's runs: generation budgets, the task list, escalation, stored samples.

:func:`rgflow.scan.execute.run_task` runs one of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np

from rgflow.pool import step as pl
from rgflow.pool.result import QUANTILE_VARIABLES as RUN_QUANTILE_VARIABLES
from rgflow.scan.spec import AUTO_GENERATIONS, POOLS, GridPoint, ScanSpec, Task, grid_points

#: Generations 0..SAMPLE_DENSE keep a population sample each; later ones every SAMPLE_EVERY.
SAMPLE_DENSE: Final = 12
SAMPLE_EVERY: Final = 10
#: Precision of a stored population sample (task files, ``results.nc``): float32 resolves
#: chi down to about 1e-14 (rows of unit norm to 6e-8), below the floor of the distribution
#: figures (``CHI_FLOOR = 1e-12``); every statistic and verdict is computed by the run at
#: double precision before anything is stored.
SAMPLE_DTYPE: Final = np.float32
#: Members per generation on which the landmark distances are measured (stride sample).
LANDMARK_SAMPLE: Final = 2048
#: Largest pool a pool-limited point is escalated to (four times N per round).
MAX_ESCALATED_N: Final = 2**20
#: Per-generation quantile statistics kept in scan results (the run's, less the next chart).
QUANTILE_VARIABLES: Final = tuple(v for v in RUN_QUANTILE_VARIABLES if v != "next_chart_spread")
GENERATION_VARIABLES: Final = ("parent_chart_spread", "hyperbolic_fraction", "n_members")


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


def tasks_of(spec: ScanSpec, points: Sequence[GridPoint] | None = None) -> list[Task]:
    """Every run of the grid: each point (default ``grid_points(spec)``) at each pool size
    (``POOLS``), each replica."""
    return [
        Task(p, pool, r, generation_budget(p, spec.generations), spec.seed, spec.sample_size)
        for p in (grid_points(spec) if points is None else points)
        for pool in range(len(POOLS))
        for r in range(spec.replicas)
    ]


def escalation_tasks(spec: ScanSpec, points: Sequence[GridPoint]) -> list[Task]:
    """Every run of extra (escalated) points: :func:`tasks_of` of those points."""
    return tasks_of(spec, points)


def task_cost(task: Task) -> float:
    """Relative cost of a run (a d = 3 member-join costs about 8 d = 2 ones)."""
    return float(task.n) * task.generations * (8.0 if task.point.dim == 3 else 1.0)


def sample_generations(generations: int) -> np.ndarray:
    """Generations whose population sample a scan keeps: 0..SAMPLE_DENSE, then every
    SAMPLE_EVERY, and the last."""
    dense = np.arange(min(generations, SAMPLE_DENSE) + 1)
    sparse = np.arange(SAMPLE_DENSE + SAMPLE_EVERY, generations + 1, SAMPLE_EVERY)
    return np.unique(np.concatenate([dense, sparse, [generations]])).astype(int)


def escalated_point(point: GridPoint) -> GridPoint | None:
    """The same point with a four times larger pool (``None`` above ``MAX_ESCALATED_N`` or in
    lattice mode, whose size fixes its generations)."""
    if point.mode != "pool" or 4 * point.n > MAX_ESCALATED_N:
        return None
    return GridPoint(point.dim, point.ensemble, point.eps, point.offset, 4 * point.n,
                     point.schedule, point.mode)  # fmt: skip
