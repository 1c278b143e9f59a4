"""Compiling (or loading) the numba kernels of a scan before its runs start.

On a fresh numba cache the first scan compiles every kernel it uses.  :func:`warm_up` does it
in two processes at once on an empty cache (the machine this project runs on has 2 cores):
this process compiles the d = 3 pool step (the biggest kernel), the ensembles' draws, the
first-principles join and the lattice mode's tile join by direct kernel calls
(:func:`compile_direct`), while a spawned process compiles everything else through small real
runs (:func:`compile_runs`).  Both write numba's cache (one index file per function: safe for
writers of different functions); the two sets are disjoint by construction, and the spawned
process waits for this one before a run that uses one of its kernels.  Then
:func:`serial_warm_up` in this process loads every kernel from the cache and compiles whatever
is still missing, so that the scan's worker processes find all of them cached.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Sequence
from pathlib import Path

import numba
import numpy as np
from numba.core.caching import _CacheLocator

from rgflow import _numba
from rgflow import blockmap as bm
from rgflow import ensembles as ens
from rgflow import parallel as processes
from rgflow import representation as rep
from rgflow.kernels import join as kjoin
from rgflow.kernels import pool as kpool
from rgflow.kernels import tiles as ktiles
from rgflow.pool import run_pool

#: Qualified names of kernels whose cache index files tell that the scan's kernels are cached
#: (the biggest of each dimension; a partly filled cache still counts as cached).
MARKERS: dict[int, tuple[str, ...]] = {
    2: ("pool_step_stats_d2",),
    3: ("pool_step_d3", "join_chunk_d3", "keys_pass_d3"),
}


#: The ensemble of :func:`compile_runs`' small runs (no parameters; :func:`compile_direct`
#: draws every other ensemble of the scan).
RUN_ENSEMBLE = "gaussian"

#: Marker kernels of the commands other than ``scan`` (their first call compiles these).
COMMAND_MARKERS: dict[str, tuple[str, ...]] = {
    "demo": ("join_batch_d2", "join_batch_d3", "first_principles_join"),
    "stability": ("pool_step_stats_d2", "pool_step_d3"),
    "homogenize": ("draw_base_plus_noise", "join_batch_d2"),
    "response": ("draw_base_plus_noise", "march_d2"),
}


#: The folder of this checkout's kernel modules (numba's cache keys on its absolute path).
KERNELS_DIR = Path(_numba.__file__).resolve().parent / "kernels"


def _index_stamp(index: Path):
    """The source stamp stored in a numba cache index file (None if unreadable)."""
    try:
        with index.open("rb") as f:
            pickle.load(f)  # numba's version
            stamp, _overloads = pickle.loads(f.read())
    except Exception:  # any unreadable or foreign index counts as not cached
        return None
    return stamp


def cached(names: Sequence[str]) -> bool:
    """Whether numba's cache holds a fresh copy of every kernel named in ``names`` (function
    names, as in :data:`MARKERS`) for *this* checkout's sources; False when the cache is off
    (every process compiles).

    A kernel counts as cached when its index file lies in the cache folder numba uses for
    :data:`KERNELS_DIR` (a folder named after a hash of that directory's absolute path, so
    another checkout's kernels do not count) and its stored source stamp (a hash of the
    module's source) is that of the module as it is now (an edited module does not count)."""
    if not _numba.CACHE:
        return False
    folder = Path(numba.config.CACHE_DIR or "")
    if not folder.is_dir():
        return False
    sub = folder / _CacheLocator.get_suitable_cache_subpath(str(KERNELS_DIR / "x.py"))

    def fresh(name: str) -> bool:
        for index in sub.glob(f"*.{name}-*.nbi"):
            source = KERNELS_DIR / (index.name.split(".", 1)[0] + ".py")
            if source.is_file() and _index_stamp(index) == hashlib.sha256(
                    source.read_bytes()).digest():
                return True
        return False

    return all(fresh(name) for name in names)


def kernels_cached(dims: Sequence[int] = (2, 3)) -> bool:
    """Whether numba's cache holds the kernels of a scan over ``dims`` (else the first run
    compiles them)."""
    return cached([m for d in dims for m in MARKERS.get(d, ())])


def compiles_in_parallel(dims: Sequence[int], cached: bool | None = None) -> bool:
    """Whether :func:`warm_up` compiles in two processes: the cache is on and does not hold
    the kernels yet (``cached``, default :func:`kernels_cached`), the scan has d = 3 and the
    machine has at least 2 cores."""
    if not (_numba.CACHE and 3 in dims and (os.cpu_count() or 1) >= 2):
        return False
    return not (kernels_cached(dims) if cached is None else cached)


def _rows(n: int, dim: int, seed: int) -> np.ndarray:
    """Orthonormal rows ``(n, c, m)`` made with numpy only: inputs for compiling the joins
    without touching a kernel that the other process compiles."""
    g = np.random.default_rng(seed)
    if dim == 2:
        rows = g.normal(size=(n, 1, 3))
        return np.ascontiguousarray(rows / np.linalg.norm(rows, axis=-1, keepdims=True))
    q, _ = np.linalg.qr(g.normal(size=(n, 6, 3)))
    return np.ascontiguousarray(np.swapaxes(q, -1, -2))


def compile_direct(
    dims: Sequence[int], modes: Sequence[str], ensembles: Sequence[str] = (), d3_done=None
) -> None:
    """Compile, by direct kernel calls with the argument types of the scan's calls, the d = 3
    canonical gauge and pool step and the parents of special members, then set ``d3_done``
    (if given); then the draws of the scan's ``ensembles``, the first-principles join and, for
    the lattice mode in d = 3, the tile join of ``blockmap.combine_rows``.  Inputs are made
    with numpy only, so that no kernel of the other process is compiled here (the draws load
    two small ones, the generation key and the d = 2 gauge, that it compiled in its first
    seconds)."""
    rows = _rows(64, 3, 0)
    out = np.empty_like(rows)
    status = np.empty(rows.shape[0], dtype=np.int8)
    tangential = bm.tangential_basis(0, 3)
    tols = (bm.DEGENERATE_TOL, rep.RANK_TOL)
    if 3 in dims:  # first: the other process waits for these before its d = 3 runs
        # as rgflow.representation.canonical_rows calls it
        kjoin.canonicalise_d3(rows.copy(), np.empty(rows.shape[0], dtype=np.bool_), rep.RANK_TOL)
        # as rgflow.pool.pool_generation calls it (the key: a generation key, np.uint64)
        kpool.pool_step_d3(rows, out, status, np.uint64(1), tangential, *tols)
    # the parents of a generation's special members (pool_generation, any dimension): a scan
    # meets them (the first default scan compiled this in its runs), these small runs do not
    kpool.parents_of(rows.shape[0], np.uint64(1), np.arange(2, dtype=np.int64))
    if d3_done is not None:
        d3_done.set()
    for dim in sorted(dims):
        for ensemble in ensembles:
            record = ens.ensemble(ensemble)
            # not drawn here: the runs' ensemble (the other process), lattice fields, a
            # user's population
            if record.drawn and not record.lattice_only and ensemble != RUN_ENSEMBLE:
                ens.draw_ensemble(dim, ensemble, 64, 0)
        # the join of degenerate pairs (most pairs near the FPA attractor)
        pairs = _rows(16, dim, 0)
        bm.first_principles_rows(pairs, pairs[::-1], 0, dim)
    if 3 in dims and "lattice" in modes:
        ktiles.join_pairs_d3(rows, _rows(64, 3, 1), tangential, out, status, *tols)


def compile_runs(dims: Sequence[int], modes: Sequence[str], d3_done=None, joins_done=None) -> None:
    """Compile (or load) the other kernels of a scan through small real runs (of the gaussian
    ensemble); waits for ``d3_done`` (set by :func:`compile_direct` in the other process) and
    ``joins_done`` (set when it has finished) before the d = 3 runs that use the kernels
    compiled there."""
    for dim in sorted(dims):
        if dim == 3 and d3_done is not None:
            d3_done.wait()
        run_pool(dim, RUN_ENSEMBLE, 256, 2, seed=0, progress=False)
        if "lattice" in modes:
            if dim == 3 and joins_done is not None:
                joins_done.wait()
            n = 4**dim if dim == 2 else 8**2
            run_pool(dim, RUN_ENSEMBLE, n, 2, seed=0, mode="lattice", progress=False)


def serial_warm_up(
    dims: Sequence[int], modes: Sequence[str], ensembles: Sequence[str] = ()
) -> None:
    """Compile (or load) the kernels of a scan over ``dims``, ``modes`` and ``ensembles`` in
    this process."""
    compile_direct(dims, modes, ensembles)
    compile_runs(dims, modes)


def warm_up(
    dims: Sequence[int],
    modes: Sequence[str],
    ensembles: Sequence[str] = (),
    parallel: bool | None = None,
) -> None:
    """Compile (or load) the kernels of a scan over ``dims``, ``modes`` and ``ensembles``
    before its runs.

    ``parallel`` (default :func:`compiles_in_parallel`): compile in this and one spawned
    process at once, then load all of them here.  Else :func:`serial_warm_up`.
    """
    if parallel is None:
        parallel = compiles_in_parallel(dims)
    if parallel:
        ctx = processes.spawn_context()
        d3_done, joins_done = ctx.Event(), ctx.Event()
        # the other process exits with this one: an interrupted or killed scan takes it along
        child = processes.start_process(
            compile_runs, (tuple(dims), tuple(modes), d3_done, joins_done), "rgflow-compile"
        )
        try:
            compile_direct(dims, modes, ensembles, d3_done)
        finally:
            d3_done.set()  # never leave the other process waiting
            joins_done.set()
            try:
                child.join()
            finally:
                if child.is_alive():  # interrupted while waiting
                    child.terminate()
                    child.join()
    # load everything here (and compile whatever the other process did not, e.g. if it died)
    serial_warm_up(dims, modes, ensembles)
