"""Running scan tasks: serially, on local worker processes, or on a dask.distributed cluster.

Each finished task is written to the output folder at once (atomically), so an interrupted or
killed scan loses at most the tasks that were running.  Results do not depend on where or in
which order tasks ran: a task's seed is part of the task.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from rgflow import scan as sc
from rgflow import scan_io
from rgflow.errors import InputError


def plan_workers(n_tasks: int, workers: int | None, cores: int | None = None) -> tuple[int, int]:
    """Worker processes and numba threads per worker, with workers x threads <= cores."""
    cores = cores or os.cpu_count() or 1
    if workers is None:
        workers = min(cores, max(1, n_tasks))
    if workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    return workers, max(1, cores // workers)


def _init_worker(threads: int, ignore_interrupt: bool = False) -> None:
    import numba

    if ignore_interrupt:  # Ctrl-C is handled by the parent, which stops the workers
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _run_and_save(out: str, task: sc.Task, progress: bool = False) -> str:
    scan_io.save_task(Path(out), task, sc.run_task(task, progress=progress))
    return task.key()


def run_tasks(
    tasks: Sequence[sc.Task],
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[sc.Task], None] | None = None,
    progress: bool = False,
) -> None:
    """Run every task whose result file is missing in ``out``.

    ``workers=1`` runs in this process; more use spawned worker processes; ``scheduler`` sends
    the tasks to an existing dask.distributed scheduler at that address instead (results come
    back to this process, which writes them).  ``progress`` shows a bar over the generations
    of each run when the runs are serial (``workers=1``).
    """
    todo = [t for t in tasks if scan_io.load_task(out, t) is None]
    for task in tasks:
        if task not in todo and on_done is not None:
            on_done(task)
    if not todo:
        return
    if scheduler is not None:
        _run_dask(todo, out, scheduler, on_done)
        return
    n_workers, threads = plan_workers(len(todo), workers)
    if n_workers == 1:
        _init_worker(threads)
        for task in todo:
            _run_and_save(str(out), task, progress)  # serial: a bar over generations too
            if on_done is not None:
                on_done(task)
        return
    ctx = multiprocessing.get_context("spawn")
    by_key = {t.key(): t for t in todo}
    with ProcessPoolExecutor(
        n_workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,)
    ) as pool:
        pending = {pool.submit(_run_and_save, str(out), t) for t in todo}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    key = fut.result()
                    if on_done is not None:
                        on_done(by_key[key])
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _run_dask(
    todo: Sequence[sc.Task], out: Path, scheduler: str, on_done: Callable[[sc.Task], None] | None
) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise InputError(
            "scheduler: dask.distributed is not installed (pip install 'rgflow[dask]')"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"scheduler: cannot connect to {scheduler} ({exc})") from None
    try:
        futures = {
            client.submit(sc.run_task, t, pure=False, key=f"rgflow-{t.key()}"): t for t in todo
        }
        for fut in as_completed(futures):
            task = futures[fut]
            scan_io.save_task(out, task, fut.result())
            if on_done is not None:
                on_done(task)
    finally:
        client.close()
