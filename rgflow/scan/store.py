"""A scan's folder: per-task files, claims, the results Dataset and its netCDF file (an edge).

Layout of an output folder::

    OUT/scan.json          the scan's parameters (a folder belongs to one scan)
    OUT/tasks/KEY.npz      one finished run each (written atomically; resumption skips them);
                           once ``results.nc`` holds its numbers, a marker of a few bytes
                           (a rerun reads the run from ``results.nc``: every number is on
                           disk once; with ``results.nc`` deleted, the runs run again)
    OUT/tasks/KEY.sample.npz  the population sample (float32) of a run that keeps one
                           (replica 0 of N), until ``results.nc`` holds it
    OUT/tasks/KEY.claim    the process running that task now (host, pid, start time)
    OUT/results.nc         the assembled xarray.Dataset (h5netcdf), written atomically

Faults:

* every file is written to a temporary next to it and renamed
  (:func:`rgflow.files.atomic.atomic_write`): a kill or a full disk leaves the previous file and
  every finished task intact; a failed write is an :class:`~rgflow.errors.OutputError` naming
  the file (the scan resumes when run again); ``results.nc`` is encoded in memory first, so h5py
  never writes to a full disk; temporaries of killed writers are removed when a scan starts
  (only those of dead processes of this host);
* a task file that cannot be read (truncated, bit-flipped: the archive's CRC-32 no longer
  matches) is an :class:`~rgflow.errors.InputError` naming it and saying what to do (delete it:
  the next run reruns that task); it is never silently replaced;
* a task is claimed before it runs (``KEY.claim``, created with ``O_CREAT | O_EXCL``), so that
  scans of the same parameters into one folder share the work: each task runs once.  A claim of
  a process of this host that is no longer alive is taken over; a claim of another host never is
  (delete ``tasks/*.claim`` if that machine died).  Two processes that take over the same stale
  claim at the same instant may both run the task: double work, never a wrong or lost result.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.files import atomic as rio
from rgflow.files.arrays import load_failure
from rgflow.files.netcdf import read_netcdf, write_netcdf
from rgflow.scan.dataset import check_scan
from rgflow.scan.spec import ScanSpec, Task
from rgflow.scan.tasks import (
    GENERATION_VARIABLES,
    QUANTILE_VARIABLES,
    SAMPLE_DTYPE,
    sample_generations,
)

RESULTS_NAME = "results.nc"
MANIFEST_NAME = "scan.json"
TASKS_DIR = "tasks"
TIME_ATTRS = ("start_time", "end_time", "host", "numba_threads", "workers")


def prepare_folder(out: Path, spec: ScanSpec) -> None:
    """Create ``out`` (or check it belongs to this scan) and check that it is writable."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / TASKS_DIR).mkdir(exist_ok=True)
        probe = out / f".write-test.{os.getpid()}"  # per process: scans may share a folder
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        full = " (disk full): free some space" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
        raise InputError(f"out: cannot write to folder {out} ({exc.strerror}){full}") from None
    rio.clean_stale_temporaries(out)
    rio.clean_stale_temporaries(out / TASKS_DIR)
    manifest = out / MANIFEST_NAME
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError):
            raise InputError(f"out: {manifest} is not an rgflow scan manifest") from None
        if old != json.loads(spec.to_json()):
            raise InputError(
                f"out: folder {out} holds results of a different scan; choose another --out "
                "or delete it"
            )
    elif (out / RESULTS_NAME).exists():
        raise InputError(f"out: {out / RESULTS_NAME} exists but has no manifest; not this scan")
    else:
        rio.atomic_write(manifest, lambda fh: fh.write(spec.to_json().encode()))


def task_path(out: Path, task: Task) -> Path:
    return out / TASKS_DIR / f"{task.key()}.npz"


def sample_path(out: Path, task: Task) -> Path:
    """The file of a task's population sample (until ``results.nc`` holds it)."""
    return out / TASKS_DIR / f"{task.key()}.sample.npz"


def keeps_sample(task: Task) -> bool:
    """Whether a task stores a population sample (replica 0 of the full pool)."""
    return task.pool == 0 and task.replica == 0


#: Rows and Mandel components of a constraint per dimension (the rest of a stored sample's
#: ``(3, 6)`` block is NaN padding, never written to a task file).
SAMPLE_BLOCK = {2: (1, 3), 3: (3, 6)}


#: Arrays of a task's population sample (its own file, :func:`sample_path`).
SAMPLE_ARRAYS = ("sample_rows", "sample_generation")


def save_task(out: Path, task: Task, arrays: Mapping[str, np.ndarray]) -> None:
    """Write a finished task's arrays (atomically, compressed).

    A population sample goes to its own file (:func:`sample_path`), written first, at
    ``SAMPLE_DTYPE`` precision and without its NaN padding (d = 2: one row of three
    components of the ``(3, 6)`` block); the statistics file written last marks the task
    finished.
    """
    arrays = dict(arrays)
    sample = {k: arrays.pop(k) for k in SAMPLE_ARRAYS if k in arrays}
    if "sample_rows" in sample:
        c, m = SAMPLE_BLOCK[task.point.dim]
        sample["sample_rows"] = np.ascontiguousarray(
            sample["sample_rows"][..., :c, :m], dtype=SAMPLE_DTYPE
        )
        rio.atomic_write(sample_path(out, task), lambda fh: np.savez(fh, **sample))
    rio.atomic_write(task_path(out, task), lambda fh: np.savez_compressed(fh, **arrays))


def _pad_sample(rows: np.ndarray) -> np.ndarray:
    """A stored sample back in its ``(..., 3, 6)`` block (float64, NaN padded)."""
    full = np.full(rows.shape[:-2] + (3, 6), np.nan)
    full[..., : rows.shape[-2], : rows.shape[-1]] = rows
    return full


def _read_npz(path: Path) -> dict[str, np.ndarray] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        return None
    except Exception as exc:  # BadZipFile (bad CRC-32, truncated), ValueError, zlib.error, ...
        raise _damaged_task(path, load_failure(exc)) from None


#: Key of a task file that only marks its run finished: its arrays are in ``results.nc``.
IN_RESULTS = "in_results"


def _is_marker(path: Path) -> bool | None:
    """Whether a task file is a marker (its arrays in ``results.nc``); None if unreadable."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return IN_RESULTS in data.files
    except FileNotFoundError:
        return False
    except Exception:
        return None


def load_task(out: Path, task: Task, *, sample: bool = True) -> dict[str, np.ndarray] | None:
    """A finished task's arrays, or None if it has not run.

    Read from its task file and, if it keeps one, its sample file; once ``results.nc``
    holds them (:func:`release_to_results`), from ``results.nc`` (the same stored numbers).
    ``sample=False`` leaves the population sample out (to tell whether the task has
    finished).  A task whose numbers are lost (``results.nc`` deleted after its files were
    released) has not run: None (the next run runs it again).

    Raises
    ------
    InputError
        The task file or its sample file exists but is damaged (truncated, corrupt, or not
        this task's arrays): the message names it and says to delete it (the next run reruns
        that task).
    """
    path = task_path(out, task)
    if not has_result(out, task):
        return None
    arrays = _read_npz(path)
    if arrays is None:
        return None
    if IN_RESULTS in arrays:
        arrays = arrays_from_results(out, task, sample=sample)
        if arrays is None:
            return None
    chi = arrays.get("chi")
    if chi is None or chi.ndim != 2 or chi.shape[0] != task.generations + 1:
        got = "no 'chi'" if chi is None else f"'chi' of shape {chi.shape}"
        raise _damaged_task(path, f"{got}, expected {task.generations + 1} generations")
    if sample and keeps_sample(task) and "sample_rows" not in arrays:
        stored = _read_npz(sample_path(out, task))
        if stored is None:
            stored = arrays_from_results(out, task)
        if stored is None or "sample_rows" not in stored:
            raise _damaged_task(
                path, f"its population sample is neither in {sample_path(out, task).name} "
                f"nor in {RESULTS_NAME}"
            )
        arrays.update({k: stored[k] for k in SAMPLE_ARRAYS})
    if "sample_rows" in arrays:
        arrays["sample_rows"] = _pad_sample(arrays["sample_rows"])
    return arrays


_RESULTS_CACHE: dict[tuple, dict[str, np.ndarray]] = {}
#: What a task's arrays are rebuilt from (with the point coordinates).
_TASK_VARIABLES = QUANTILE_VARIABLES + GENERATION_VARIABLES + ("landmark_distance",)


def _results_arrays(path: Path) -> dict[str, np.ndarray] | None:
    """The point coordinates and per-run variables of a folder's ``results.nc`` (read once
    per version of the file: a rerun looks up every task in it)."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        return None
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _RESULTS_CACHE:
        _RESULTS_CACHE.clear()
        try:
            with xr.open_dataset(path, engine="h5netcdf") as ds:
                if "sample_generation" not in ds["sample_rows"].dims:
                    return None
                names = ("dim", "ensemble", "eps", "offset", "n", "schedule", "mode",
                         "generations", "sample_generation", "sample_rows", "landmark")
                _RESULTS_CACHE[key] = {k: np.asarray(ds[k].values)
                                       for k in names + _TASK_VARIABLES}
        except Exception:  # a damaged or foreign results.nc: nothing is taken from it
            return None
    return _RESULTS_CACHE[key]


def arrays_from_results(out: Path, task: Task, *, sample: bool = True
                        ) -> dict[str, np.ndarray] | None:
    """A task's arrays as its files held them (the population sample unpadded, as its sample
    file), read from the folder's ``results.nc``; None if that file is missing, unreadable
    or lacks the task."""
    ds = _results_arrays(out / RESULTS_NAME)
    if ds is None or ds["sample_rows"].dtype != SAMPLE_DTYPE:
        return None  # (an older file at another precision: not the task files' numbers)
    p = task.point
    match = np.ones(ds["dim"].shape[0], bool)
    for name, value in (("dim", p.dim), ("ensemble", p.ensemble), ("eps", p.eps),
                        ("offset", p.offset), ("n", p.n), ("schedule", p.schedule),
                        ("mode", p.mode), ("generations", task.generations)):
        match &= ds[name] == value
    found = np.flatnonzero(match)
    if found.size == 0 or task.replica >= ds["chi"].shape[2]:
        return None
    i, g = int(found[0]), task.generations + 1
    run = (i, task.pool, task.replica, slice(0, g))
    arrays = {name: np.ascontiguousarray(ds[name][run])
              for name in QUANTILE_VARIABLES + GENERATION_VARIABLES}
    names = list(ds["landmark"])
    index = [names.index(k) for k in vd.landmark_names(p.dim)]
    arrays["landmark_distance"] = np.ascontiguousarray(ds["landmark_distance"][run][:, index])
    if sample and keeps_sample(task):
        kept = sample_generations(task.generations)
        have = ds["sample_generation"]
        members = min(task.sample_size, task.n)
        if not np.isin(kept, have).all() or ds["sample_rows"].shape[2] < members:
            return None
        c, m = SAMPLE_BLOCK[p.dim]
        rows = ds["sample_rows"][i][np.searchsorted(have, kept), :members, :c, :m]
        arrays["sample_rows"] = np.ascontiguousarray(rows)
        arrays["sample_generation"] = kept
    return arrays


def has_result(out: Path, task: Task) -> bool:
    """Whether a task has finished and its result can be read back whole: its task file
    and, if it keeps a sample, that sample (its file, the task file of an older version, or
    ``results.nc``); a released task file (:func:`release_to_results`) with its arrays in
    ``results.nc``.  A task whose numbers are lost (``results.nc`` deleted after release)
    has not: the next run runs it again."""
    path = task_path(out, task)
    if not path.exists():
        return False
    marker = _is_marker(path)
    if marker is None:
        return True  # damaged: load_task names it
    if not marker and (not keeps_sample(task) or sample_path(out, task).exists()):
        return True
    if not marker:
        try:
            with np.load(path, allow_pickle=False) as data:
                if "sample_rows" in data.files:
                    return True  # an older version's task file holds its sample
        except Exception:
            return True
    return arrays_from_results(out, task) is not None


def release_to_results(out: Path, tasks: Sequence[Task]) -> None:
    """Once ``results.nc`` holds every number of ``tasks``: remove their sample files and
    replace each task file by a marker (its run is finished; its arrays are read from
    ``results.nc``), so that each number is stored once.  Resumption is unchanged: a rerun
    reads the tasks from ``results.nc``; without it, it runs them again."""
    marker = {IN_RESULTS: np.array(1, np.int8)}
    for task in tasks:
        with contextlib.suppress(FileNotFoundError):
            sample_path(out, task).unlink()
        path = task_path(out, task)
        if _is_marker(path) is False and path.exists():
            rio.atomic_write(path, lambda fh: np.savez_compressed(fh, **marker))


def _damaged_task(path: Path, what: str) -> InputError:
    return InputError(
        f"scan: task file {path} is damaged ({what}); delete it and run the same command "
        "again: the scan reruns that task"
    )


# ------------------------------------------------------------------------------ claims
def claim_path(out: Path, task: Task) -> Path:
    return out / TASKS_DIR / f"{task.key()}.claim"


def _claim_body() -> str:
    pid = os.getpid()
    return json.dumps({"host": rio.host_name(), "pid": pid, "start": rio.process_start_time(pid)})


#: A claim file that is still empty or unreadable after this many seconds is stale (its
#: writer died between creating and writing it).
UNREADABLE_CLAIM_AGE = 30.0


def claim_is_stale(path: Path) -> bool:
    """Whether a claim belongs to a process of this host that is no longer alive."""
    try:
        text = path.read_text()
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return True
    except OSError:
        return False
    try:
        claim = json.loads(text)
        host, pid, start = claim["host"], int(claim["pid"]), claim.get("start")
    except (ValueError, KeyError, TypeError):
        return age > UNREADABLE_CLAIM_AGE
    if host != rio.host_name():
        return False  # another machine: it cannot be checked, so it is never taken over
    return not rio.pid_alive(pid, start)


def claim_task(out: Path, task: Task) -> bool:
    """Claim ``task`` for this process (atomically); False if a live process holds it.

    A stale claim (its process died) is taken over.
    """
    path = claim_path(out, task)
    for _ in range(3):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if not claim_is_stale(path):
                return False
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
            continue
        except OSError as exc:
            raise rio.write_error(path, exc) from None
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(_claim_body())
        except OSError as exc:
            with contextlib.suppress(OSError):
                path.unlink()
            raise rio.write_error(path, exc) from None
        return True
    return False


def release_task(out: Path, task: Task) -> None:
    """Remove this process's claim of ``task`` (never another process's)."""
    path = claim_path(out, task)
    try:
        if json.loads(path.read_text()).get("pid") == os.getpid():
            path.unlink()
    except (OSError, ValueError, AttributeError):
        pass


def task_is_orphaned(out: Path, task: Task) -> bool:
    """Whether a task has neither a result nor a live claim (its runner died)."""
    if has_result(out, task):
        return False
    path = claim_path(out, task)
    return not path.exists() or claim_is_stale(path)


def write_results(path: Path, ds: xr.Dataset) -> Path:
    """Write a scan's Dataset as netCDF atomically (:func:`rgflow.files.netcdf.write_netcdf`)."""
    return write_netcdf(path, ds)


def open_scan(path: str | os.PathLike) -> xr.Dataset:
    """Read a scan results file (netCDF via h5netcdf) into memory and check it
    (:class:`~rgflow.errors.InputError` with a clear message if it is not one)."""
    return check_scan(read_netcdf(path), f"FILE: {Path(path)}")



def same_results(a: xr.Dataset, b: xr.Dataset, ignore: Sequence[str] = TIME_ATTRS) -> bool:
    """Data and attributes equal, apart from run-time attributes (times, host, workers)."""
    if set(a.attrs) - set(ignore) != set(b.attrs) - set(ignore):
        return False
    if any(a.attrs[k] != b.attrs[k] for k in a.attrs if k not in ignore):
        return False
    return a.drop_attrs().identical(b.drop_attrs()) if hasattr(a, "drop_attrs") else a.equals(b)
