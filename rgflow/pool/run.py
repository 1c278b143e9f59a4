"""``run_pool``: the pool engine's and lattice mode's generation loop.

It strings the pure generation and statistics functions of :mod:`rgflow.pool.step` and
:mod:`rgflow.pool.statistics` together, shows a progress bar, and writes / resumes checkpoints
(:mod:`rgflow.pool.resume`).  A run is a function of its parameters and seed: the same call
gives bit-identical results for any numba thread count and across kill-and-resume.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from rgflow import representation as rep
from rgflow.pool import statistics as st
from rgflow.pool import step
from rgflow.pool.result import QUANTILE_MEDIAN, PoolResult, statistics_dataset
from rgflow.pool.resume import resume_state, save_state
from rgflow.pool.setup import prepare_run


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
    schedule_seed: int | None = None,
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
        :class:`rgflow.errors.CheckpointDamagedError` (an ``InputError`` naming the file).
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
    schedule_seed : int, optional
        Seed of the schedule's random normals (default ``seed``): independent pools that
        share it see the same realisation of normals (the replica-agreement check of
        ``rgflow.trust`` compares such pools, and the tree route with the same
        ``schedule_seed`` sees the same normals).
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
    setup = prepare_run(
        dim, ensemble, n, generations, seed, schedule, mode, normal, statistics, ensemble_params,
        schedule_seed,
    )
    provenance, members, grid_shape = setup.provenance, setup.members, setup.grid_shape
    n, generations, seed = provenance["n"], provenance["generations"], provenance["seed"]
    start, resumed, records = resume_state(
        checkpoint, restart, provenance, dim, n, generations, mode
    )
    rows = setup.rows if resumed is None else resumed

    c, m = rep.n_constraints(dim), rep.n_components(dim)
    if mode == "lattice":
        rows = rows.reshape(grid_shape + (c, m)) if start == 0 else rows

    def flat(state: np.ndarray) -> np.ndarray:
        return state.reshape(-1, c, m)

    normals_seed = seed if schedule_seed is None else provenance["schedule_seed"]

    def normal_of(generation: int):
        return step.schedule_normal(schedule, dim, generation, normals_seed, normal)

    # work arrays of the statistics, owned by this run (released when it returns)
    workspace = st.StatisticsWorkspace()

    def record(state: np.ndarray, generation: int, counts: step.StepCounts, stats=None) -> None:
        # own chart: the normal that produced this generation (generation 0: the first one);
        # next chart: the normal of the next join, whose spread is the next parent spread
        own = normal_of(max(generation, 1))
        if stats is None:
            # the lattice's cells are spatially correlated (no simple random subsample)
            stats = st.population_statistics(
                flat(state), dim, own, normal_of(generation + 1), workspace=workspace,
                members=members if mode == "pool" else None,
            )  # fmt: skip
        parents = records.get("next_chart_spread")
        stats["parent_chart_spread"] = float(parents[-1][QUANTILE_MEDIAN]) if parents else math.nan
        stats["n_members"] = flat(state).shape[0]
        stats["n_reference"] = counts.n_reference
        stats["n_redrawn"] = counts.n_redrawn
        stats["normal"] = step.normal_as_vector(own, dim)
        for key, value in stats.items():
            records.setdefault(key, []).append(np.asarray(value))

    if start == 0:
        record(rows, 0, step.StepCounts())
        save_state(checkpoint, provenance, 0, rows, records)
        if on_generation is not None:
            on_generation(0, rows)

    show = progress if progress is not None else (sys.stderr.isatty() and n * generations >= 10**7)
    bar = None
    if show:
        from tqdm.auto import tqdm  # noqa: PLC0415 (loads IPython when installed)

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
            rows, counts, stats = step.pool_generation_with_statistics(
                rows, dim, generation, seed, normal_of(generation), normal_of(generation + 1),
                out=spare, workspace=workspace, members=members,
            )  # fmt: skip
            made_here = generation > start + 1
            lent = on_generation is not None and not reuse_buffers
            spare = parents if made_here and not lent else None
        else:
            rows, counts = step.lattice_generation(rows, dim, generation)
        record(rows, generation, counts, stats)
        save_state(checkpoint, provenance, generation, rows, records)
        if on_generation is not None:
            on_generation(generation, rows)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    ds = statistics_dataset(records, provenance, dim)
    # the lattice's cells are spatially correlated (no simple random subsample): always exact
    n_stat = n
    if mode == "pool" and members is not None:
        n_stat = len(range(0, n, st.subsample_stride(n, members)))
    ds.attrs["statistics_members"] = n_stat
    ds.attrs["quantile_level_error"] = json.dumps(
        [float(x) for x in st.quantile_level_error(n, n_stat, st.QUANTILES)]
    )
    return PoolResult(stats=ds, rows=rows, params=provenance)
