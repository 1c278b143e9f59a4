"""Processes and executors, in one place: worker planning, spawned workers that exit with
their parent, and a map over jobs on local processes or a dask.distributed cluster.

Every process rgflow starts is spawned here (:func:`process_pool`, :func:`start_process`).
Spawned processes exit when the process that started them dies, whatever killed it
(``SIGKILL`` included): on Linux through ``prctl(PR_SET_PDEATHSIG)``, everywhere through a
watchdog thread that polls the parent pid (:func:`exit_with_parent`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from rgflow.errors import InputError

#: Seconds between checks of a worker's parent (and of work other processes hold).
POLL_SECONDS = 0.5


def plan_workers(n_tasks: int, workers: int | None, cores: int | None = None) -> tuple[int, int]:
    """Worker processes and numba threads per worker, with workers x threads <= cores."""
    cores = cores or os.cpu_count() or 1
    if workers is None:
        workers = min(cores, max(1, n_tasks))
    if workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    return workers, max(1, cores // workers)


def run_provenance(start: str, end: str, workers: int, threads: int) -> dict[str, Any]:
    """Where and how a batch of runs ran: start and end times, host, workers, threads."""
    return {
        "start_time": start,
        "end_time": end,
        "host": platform.node(),
        "numba_threads": threads,
        "workers": workers,
    }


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


def set_numba_threads(threads: int) -> None:
    """Use ``threads`` numba threads in this process (at most numba's configured number)."""
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _init_worker(
    threads: int | None,
    parent: int | None,
    initializer: Callable[..., None] | None = None,
    initargs: tuple = (),
) -> None:
    if parent is not None:
        exit_with_parent(parent)
    if threads is not None:
        set_numba_threads(threads)
    if initializer is not None:
        initializer(*initargs)


def spawn_context():
    """The multiprocessing context of every rgflow process (``spawn``: no forked numba or
    OpenMP state)."""
    return multiprocessing.get_context("spawn")


def process_pool(
    workers: int,
    *,
    threads: int | None = None,
    initializer: Callable[..., None] | None = None,
    initargs: tuple = (),
) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes that exit with this one.

    ``threads``: numba threads per worker (None: numba's default, and numba is not imported
    for it); ``initializer(*initargs)`` runs in each worker after that.  A script that uses
    it must do so under ``if __name__ == "__main__":`` (spawned workers import the main
    module).
    """
    return ProcessPoolExecutor(
        workers,
        mp_context=spawn_context(),
        initializer=_init_worker,
        initargs=(threads, os.getpid(), initializer, initargs),
    )


def _process_main(parent: int, target: Callable[..., None], args: tuple) -> None:
    exit_with_parent(parent)
    target(*args)


def start_process(target: Callable[..., None], args: tuple = (), name: str | None = None):
    """Start a spawned daemon process running ``target(*args)`` that exits with this one."""
    process = spawn_context().Process(
        target=_process_main, args=(os.getpid(), target, args), name=name, daemon=True
    )
    process.start()
    return process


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
    """``[fn(job) for job in jobs]`` on local processes or a cluster, results in order.

    ``workers=1``: in this process (numba threads as :func:`plan_workers` plans them); more:
    spawned local processes that exit with this one (a script must call this under
    ``if __name__ == "__main__":``); ``scheduler``: a dask.distributed scheduler.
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
        set_numba_threads(threads)
        return [fn(job) for job in jobs]
    with process_pool(n_workers, threads=threads) as pool:
        futures = [pool.submit(fn, job) for job in jobs]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise
