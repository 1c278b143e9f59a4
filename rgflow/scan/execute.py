"""Running a scan's tasks: one task (:func:`run_task`), and many serially, on local worker
processes, or on a dask.distributed cluster (processes and clusters come from
:mod:`rgflow.parallel`).

Each finished task is written to the output folder at once (atomically), so an interrupted or
killed scan loses at most the tasks that were running.  Results do not depend on where or in
which order tasks ran: a task's seed is part of the task.

Every task is claimed before it runs (:func:`rgflow.scan.store.claim_task`), so that several
scans of the same parameters into one folder share the work; a scan waits for the tasks that
another live process runs, and runs those whose claimant died.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path

import numpy as np

from rgflow import parallel
from rgflow import verdicts as vd
from rgflow.parallel import POLL_SECONDS
from rgflow.pool import run_pool
from rgflow.pool.result import QUANTILE_MEDIAN
from rgflow.scan import store
from rgflow.scan.spec import Task
from rgflow.scan.tasks import (
    LANDMARK_SAMPLE,
    QUANTILE_VARIABLES,
    sample_generations,
)

RAN, DONE, BUSY = "ran", "done", "busy"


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
        if generation == 0 and point.record.axes == "fixed":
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
    landmarks[:, 0] = ds["distance_fpa"].values[:, QUANTILE_MEDIAN]
    landmarks[:, 1] = ds["distance_pressureless"].values[:, QUANTILE_MEDIAN]
    out["landmark_distance"] = landmarks
    if keep:
        out["sample_rows"] = samples
        out["sample_generation"] = kept
    return out


def _claim_run_save(out: str, task: Task, progress: bool = False) -> tuple[str, str]:
    """Claim, run and save one task: ``(key, "ran")``; ``"done"`` if its result already
    exists, ``"busy"`` if another live process holds its claim."""
    folder = Path(out)
    if not store.claim_task(folder, task):
        return task.key(), BUSY
    try:
        if store.has_result(folder, task):  # finished while we were not looking
            return task.key(), DONE
        store.save_task(folder, task, run_task(task, progress=progress))
        return task.key(), RAN
    finally:
        store.release_task(folder, task)


def run_tasks(
    tasks: Sequence[Task],
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[Task], None] | None = None,
    progress: bool = False,
    poll: float = POLL_SECONDS,
) -> None:
    """Run every task whose result file is missing in ``out``.

    ``workers=1`` runs in this process; more use spawned worker processes; ``scheduler`` sends
    the tasks to an existing dask.distributed scheduler at that address instead (results come
    back to this process, which writes them).  ``progress`` shows a bar over the generations
    of each run when the runs are serial (``workers=1``).  Tasks claimed by another live
    process (another scan into the same folder) are not run twice: this call waits for their
    results, checking every ``poll`` seconds, and runs those whose claimant died.
    """
    todo = [t for t in tasks if store.load_task(out, t, sample=False) is None]
    for task in tasks:
        if task not in todo and on_done is not None:
            on_done(task)
    while todo:
        if scheduler is not None:
            busy = _run_dask(todo, out, scheduler, on_done)
        else:
            busy = _run_local(todo, out, workers, on_done, progress)
        todo = _wait_for_others(busy, out, on_done, poll)


def _wait_for_others(
    busy: Sequence[Task],
    out: Path,
    on_done: Callable[[Task], None] | None,
    poll: float,
) -> list[Task]:
    """Wait until each task another process runs has its result; return (early) the tasks
    whose claimant died without one, with those still running."""
    waiting = list(busy)
    while waiting:
        still = []
        for task in waiting:
            if store.load_task(out, task, sample=False) is not None:
                if on_done is not None:
                    on_done(task)
            else:
                still.append(task)
        waiting = still
        if any(store.task_is_orphaned(out, t) for t in waiting):
            return waiting
        if waiting:
            time.sleep(poll)
    return []


def _run_local(
    todo: Sequence[Task],
    out: Path,
    workers: int | None,
    on_done: Callable[[Task], None] | None,
    progress: bool,
) -> list[Task]:
    n_workers, threads = parallel.plan_workers(len(todo), workers)
    busy: list[Task] = []
    by_key = {t.key(): t for t in todo}

    def finished(key: str, status: str) -> None:
        if status == BUSY:
            busy.append(by_key[key])
        elif on_done is not None:
            on_done(by_key[key])

    if n_workers == 1:
        parallel.set_numba_threads(threads)
        for task in todo:
            finished(*_claim_run_save(str(out), task, progress))  # a bar over generations too
        return busy
    with parallel.process_pool(n_workers, threads=threads) as pool:
        pending = {pool.submit(_claim_run_save, str(out), t) for t in todo}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    finished(*fut.result())
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    return busy


def _run_dask(
    todo: Sequence[Task], out: Path, scheduler: str, on_done: Callable[[Task], None] | None
) -> list[Task]:
    from dask.distributed import as_completed

    client = parallel.connect_dask(scheduler)
    busy: list[Task] = []
    claimed: list[Task] = []  # this process writes the results: it holds the claims
    try:
        for task in todo:
            if not store.claim_task(out, task):
                busy.append(task)
            elif store.has_result(out, task):
                store.release_task(out, task)
                if on_done is not None:
                    on_done(task)
            else:
                claimed.append(task)
        futures = {
            client.submit(run_task, t, pure=False, key=f"rgflow-{t.key()}"): t for t in claimed
        }
        for fut in as_completed(futures):
            task = futures[fut]
            store.save_task(out, task, fut.result())
            store.release_task(out, task)
            if on_done is not None:
                on_done(task)
    finally:
        for task in claimed:
            store.release_task(out, task)
        client.close()
    return busy
