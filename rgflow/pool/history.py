"""Every generation's population of a pool run (for figures of distributions and moments)."""

from __future__ import annotations

from typing import Any

import numpy as np

from rgflow.pool.run import run_pool


def population_history(
    dim: int,
    ensemble: str,
    n: int,
    generations: int,
    *,
    seed: int,
    schedule: str = "alternating",
    normal: int | None = None,
    **ensemble_params: Any,
) -> dict[int, np.ndarray]:
    """Populations of a pool run at every generation ``0..generations`` (canonical rows).

    The same sequence of draws as :func:`rgflow.run_pool` with the same arguments (pool mode),
    so ``history[generations]`` equals ``run_pool(...).rows``.
    """
    out: dict[int, np.ndarray] = {}

    def keep(generation: int, rows: np.ndarray) -> None:
        out[generation] = rows

    # run_pool needs one generation: for generations == 0 run one and keep the initial population
    run_pool(
        dim,
        ensemble,
        n,
        max(generations, 1),
        seed=seed,
        schedule=schedule,
        normal=normal,
        progress=False,
        on_generation=keep,
        **ensemble_params,
    )
    return {0: out[0]} if generations == 0 else out
