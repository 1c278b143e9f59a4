"""Running scan tasks: serially, on local worker processes, or on a dask.distributed cluster.

Each finished task is written to the output folder at once (atomically), so an interrupted or
killed scan loses at most the tasks that were running.  Results do not depend on where or in
which order tasks ran: a task's seed is part of the task.

Every task is claimed before it runs (:func:`rgflow.scan_io.claim_task`), so that several scans
of the same parameters into one folder share the work; a scan waits for the tasks that another
live process runs, and runs those whose claimant died.  Local worker processes exit when the
process that started them dies, whatever killed it (``SIGKILL`` included): on Linux through
``prctl(PR_SET_PDEATHSIG)``, everywhere through a watchdog thread that polls the parent pid.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from rgflow import scan as sc
from rgflow import scan_io
from rgflow.errors import InputError

#: Seconds between checks of the tasks another process runs, and of a worker's parent.
POLL_SECONDS = 0.5
RAN, DONE, BUSY = "ran", "done", "busy"


def plan_workers(n_tasks: int, workers: int | None, cores: int | None = None) -> tuple[int, int]:
    """Worker processes and numba threads per worker, with workers x threads <= cores."""
    cores = cores or os.cpu_count() or 1
    if workers is None:
        workers = min(cores, max(1, n_tasks))
    if workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    return workers, max(1, cores // workers)


def exit_with_parent(parent: int, poll: float = POLL_SECONDS) -> None:
    """Make this (worker) process exit as soon as process ``parent`` is gone.

    Linux delivers ``SIGKILL`` at the parent's death (``PR_SET_PDEATHSIG``, even while a
    kernel holds the GIL); a daemon thread checks ``os.getppid()`` every ``poll`` seconds
    elsewhere too (a dead parent's children are re-parented).
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # it died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(poll)

    threading.Thread(target=watch, name="rgflow-parent-watchdog", daemon=True).start()


def _init_worker(threads: int, ignore_interrupt: bool = False, parent: int | None = None) -> None:
    import numba

    if parent is not None:
        exit_with_parent(parent)
    if ignore_interrupt:  # Ctrl-C is handled by the parent, which stops the workers
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _claim_run_save(out: str, task: sc.Task, progress: bool = False) -> tuple[str, str]:
    """Claim, run and save one task: ``(key, "ran")``; ``"done"`` if its result already
    exists, ``"busy"`` if another live process holds its claim."""
    folder = Path(out)
    if not scan_io.claim_task(folder, task):
        return task.key(), BUSY
    try:
        if scan_io.task_path(folder, task).exists():  # finished while we were not looking
            return task.key(), DONE
        scan_io.save_task(folder, task, sc.run_task(task, progress=progress))
        return task.key(), RAN
    finally:
        scan_io.release_task(folder, task)


def run_tasks(
    tasks: Sequence[sc.Task],
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[sc.Task], None] | None = None,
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
    todo = [t for t in tasks if scan_io.load_task(out, t) is None]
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
    busy: Sequence[sc.Task],
    out: Path,
    on_done: Callable[[sc.Task], None] | None,
    poll: float,
) -> list[sc.Task]:
    """Wait until each task another process runs has its result; return (early) the tasks
    whose claimant died without one, with those still running."""
    waiting = list(busy)
    while waiting:
        still = []
        for task in waiting:
            if scan_io.load_task(out, task) is not None:
                if on_done is not None:
                    on_done(task)
            else:
                still.append(task)
        waiting = still
        if any(scan_io.task_is_orphaned(out, t) for t in waiting):
            return waiting
        if waiting:
            time.sleep(poll)
    return []


def _run_local(
    todo: Sequence[sc.Task],
    out: Path,
    workers: int | None,
    on_done: Callable[[sc.Task], None] | None,
    progress: bool,
) -> list[sc.Task]:
    n_workers, threads = plan_workers(len(todo), workers)
    busy: list[sc.Task] = []
    by_key = {t.key(): t for t in todo}

    def finished(key: str, status: str) -> None:
        if status == BUSY:
            busy.append(by_key[key])
        elif on_done is not None:
            on_done(by_key[key])

    if n_workers == 1:
        _init_worker(threads)
        for task in todo:
            finished(*_claim_run_save(str(out), task, progress))  # a bar over generations too
        return busy
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        n_workers, mp_context=ctx, initializer=_init_worker,
        initargs=(threads, False, os.getpid()),
    ) as pool:  # fmt: skip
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


def connect_dask(scheduler: str):
    """A dask.distributed client of ``scheduler``; one-line errors if dask is missing or the
    scheduler cannot be reached."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError(
            "scheduler: dask.distributed is not installed (pip install 'rgflow[dask]')"
        ) from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"scheduler: cannot connect to {scheduler} ({exc})") from None


def map_jobs(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    *,
    workers: int | None = 1,
    scheduler: str | None = None,
) -> list[Any]:
    """``[fn(job) for job in jobs]`` on the scan's executor, results in order.

    ``workers=1``: in this process (numba threads as :func:`plan_workers` plans them); more:
    spawned local processes that exit with this one (a script must call this under
    ``if __name__ == "__main__":``); ``scheduler``: a dask.distributed scheduler.  For jobs
    without the scan's task files (the scan itself uses :func:`run_tasks`).
    """
    jobs = list(jobs)
    if not jobs:
        return []
    if scheduler is not None:
        client = connect_dask(scheduler)
        try:
            return client.gather([client.submit(fn, job, pure=False) for job in jobs])
        finally:
            client.close()
    n_workers, threads = plan_workers(len(jobs), workers)
    if n_workers == 1:
        _init_worker(threads)
        return [fn(job) for job in jobs]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        n_workers, mp_context=ctx, initializer=_init_worker,
        initargs=(threads, False, os.getpid()),
    ) as pool:  # fmt: skip
        futures = [pool.submit(fn, job) for job in jobs]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _run_dask(
    todo: Sequence[sc.Task], out: Path, scheduler: str, on_done: Callable[[sc.Task], None] | None
) -> list[sc.Task]:
    from dask.distributed import as_completed

    client = connect_dask(scheduler)
    busy: list[sc.Task] = []
    claimed: list[sc.Task] = []  # this process writes the results: it holds the claims
    try:
        for task in todo:
            if not scan_io.claim_task(out, task):
                busy.append(task)
            elif scan_io.task_path(out, task).exists():
                scan_io.release_task(out, task)
                if on_done is not None:
                    on_done(task)
            else:
                claimed.append(task)
        futures = {
            client.submit(sc.run_task, t, pure=False, key=f"rgflow-{t.key()}"): t for t in claimed
        }
        for fut in as_completed(futures):
            task = futures[fut]
            scan_io.save_task(out, task, fut.result())
            scan_io.release_task(out, task)
            if on_done is not None:
                on_done(task)
    finally:
        for task in claimed:
            scan_io.release_task(out, task)
        client.close()
    return busy
