"""A scan's folder: per-task files, claims, the results Dataset and its netCDF file (an edge).

Layout of an output folder::

    OUT/scan.json          the scan's parameters (a folder belongs to one scan)
    OUT/tasks/KEY.npz      one finished run each (written atomically; resumption skips them)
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

from rgflow.errors import InputError
from rgflow.files import atomic as rio
from rgflow.files.arrays import load_failure
from rgflow.files.netcdf import read_netcdf, write_netcdf
from rgflow.scan.dataset import check_scan
from rgflow.scan.spec import ScanSpec, Task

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


#: Rows and Mandel components of a constraint per dimension (the rest of a stored sample's
#: ``(3, 6)`` block is NaN padding, never written to a task file).
SAMPLE_BLOCK = {2: (1, 3), 3: (3, 6)}


def save_task(out: Path, task: Task, arrays: Mapping[str, np.ndarray]) -> None:
    """Write a finished task's arrays (atomically); a population sample is written without
    its NaN padding (d = 2: one row of three components of the ``(3, 6)`` block)."""
    arrays = dict(arrays)
    if "sample_rows" in arrays:
        c, m = SAMPLE_BLOCK[task.point.dim]
        arrays["sample_rows"] = np.ascontiguousarray(arrays["sample_rows"][..., :c, :m])
    rio.atomic_write(task_path(out, task), lambda fh: np.savez(fh, **arrays))


def _pad_sample(rows: np.ndarray) -> np.ndarray:
    """A stored sample back in its ``(..., 3, 6)`` block, NaN padded."""
    if rows.shape[-2:] == (3, 6):
        return rows
    full = np.full(rows.shape[:-2] + (3, 6), np.nan)
    full[..., : rows.shape[-2], : rows.shape[-1]] = rows
    return full


def load_task(out: Path, task: Task) -> dict[str, np.ndarray] | None:
    """A finished task's arrays, or None if it has not run.

    Raises
    ------
    InputError
        The task file exists but is damaged (truncated, corrupt, or not this task's arrays):
        the message names it and says to delete it (the next run reruns that task).
    """
    path = task_path(out, task)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        return None
    except Exception as exc:  # BadZipFile (bad CRC-32, truncated), ValueError, zlib.error, ...
        raise _damaged_task(path, load_failure(exc)) from None
    if "sample_rows" in arrays:
        arrays["sample_rows"] = _pad_sample(arrays["sample_rows"])
    chi = arrays.get("chi")
    if chi is None or chi.ndim != 2 or chi.shape[0] != task.generations + 1:
        got = "no 'chi'" if chi is None else f"'chi' of shape {chi.shape}"
        raise _damaged_task(path, f"{got}, expected {task.generations + 1} generations")
    return arrays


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
    if task_path(out, task).exists():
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
