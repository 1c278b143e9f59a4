"""``run_scan``: a stability scan from its parameters to its Dataset, with escalation of
pool-limited points."""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rgflow import parallel
from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.scan import store
from rgflow.scan.dataset import assemble_dataset
from rgflow.scan.execute import run_tasks
from rgflow.scan.spec import GridPoint, ScanSpec, Task, grid_points, validate_spec
from rgflow.scan.tasks import escalated_point, escalation_tasks, task_cost, tasks_of


@dataclass(frozen=True)
class ScanPlan:
    """What a scan is about to run, given to ``run_scan(on_start=...)`` before the first run.

    Attributes
    ----------
    spec : ScanSpec
        The checked parameters.
    folder : pathlib.Path
        The output folder (a temporary one without ``out``).
    tasks : list of Task
        The runs of the grid (escalated runs come later, on top).
    points : list of GridPoint
        The grid points.
    workers, threads : int
        Local worker processes and numba threads per worker.
    finished : int
        Runs of ``tasks`` whose results the folder already holds (a rerun reuses them).
    """

    spec: ScanSpec
    folder: Path
    tasks: list[Task]
    points: list[GridPoint]
    workers: int
    threads: int
    finished: int = 0

    @property
    def total_cost(self) -> float:
        """Relative cost of the grid's runs (:func:`rgflow.scan.tasks.task_cost`)."""
        return sum(task_cost(t) for t in self.tasks)

    def work_fraction(self, task: Task) -> float:
        """Fraction of the grid's work that ``task`` is."""
        return task_cost(task) / self.total_cost


def checked_spec(spec: ScanSpec | None = None, **grid: Any) -> ScanSpec:
    """``spec`` (default: the default scan) with the fields given as keywords replaced,
    checked (:class:`~rgflow.errors.InputError` naming the field and its range)."""
    fields = asdict(spec if spec is not None else ScanSpec())
    unknown = sorted(set(grid) - set(fields))
    if unknown:
        raise InputError(
            f"run_scan: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(fields)}"
        )
    fields.update(grid)
    for name in ("dims", "ensembles", "eps", "offset", "n", "schedules", "modes"):
        value = fields[name]
        fields[name] = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    return validate_spec(ScanSpec(**fields))


def run_scan(
    spec: ScanSpec | None = None,
    *,
    out: str | Any | None = None,
    workers: int | str | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    on_start: Callable[[ScanPlan], None] | None = None,
    on_done: Callable[[Task], None] | None = None,
    escalate: int | None = None,
    **grid: Any,
) -> xr.Dataset:
    """Run a stability scan and return its results as an ``xarray.Dataset``.

    Parameters
    ----------
    spec : ScanSpec, optional
        The scan's parameters; or give any of its fields as keywords (``dims=[2]``,
        ``ensembles=["near_fpa"]``, ``eps=[0.01]``, ``n=4096``, ``generations=8`` or
        ``"auto"``, ``replicas=2``, ``sample_size=512``, ...), which override ``spec``
        (default: the default scan).
    out : path, optional
        Folder for the per-run files and ``results.nc``: a rerun with the same parameters
        resumes (finished runs are not repeated) and the Dataset is also written there, as
        ``rgflow scan --out`` does.  Without it the runs go to a temporary folder that is
        removed afterwards.
    workers : int or "auto", optional
        Local worker processes.  Default 1: the runs go one after the other in this process,
        each with every numba thread.  More workers are spawned processes, which import the
        main module: in a script, call ``run_scan`` under ``if __name__ == "__main__":``
        (a notebook needs nothing).  ``"auto"``: one per core (at most one per run), as
        ``rgflow scan`` does.
    scheduler : str, optional
        Address of a dask.distributed scheduler to send the runs to instead.
    progress : bool
        Show a progress bar over the generations of each run (serial runs only).
    on_start : callable, optional
        Called with the :class:`ScanPlan` once the folder is ready, before the first run
        (to announce the scan, or to compile the kernels first).
    on_done : callable, optional
        Called with each finished :class:`~rgflow.scan.spec.Task`.
    escalate : int, optional
        Rounds of escalation: a pool-mode point whose verdict is ``pool-limited`` (the pool
        could not go far enough) is run again at four times N, up to ``MAX_ESCALATED_N``,
        as an extra point (``escalated_from`` names the grid point); not a point held by the
        genealogy bound (``rgflow.trust``) that four times N, two more generations, would
        not bring to the trusted run an asymptotic verdict needs.
        Default: 1 with ``generations="auto"``, else 0.

    Returns
    -------
    xarray.Dataset
        Dims ``point``, ``pool``, ``replica``, ``generation``, ``quantile``, ``landmark``;
        per point the verdict (``verdict``, ``detail``, ``asymptotic``, ``window_start``,
        ``window_end``, ``turnover_generation``, ``trusted_generations``, ...) and the
        statistics it rests on; provenance in ``attrs``.

    Examples
    --------
    >>> ds = run_scan(dims=[2], ensembles=["near_fpa"], eps=[0.01], n=4096, generations=8,
    ...               replicas=2)  # doctest: +SKIP
    >>> ds.verdict.values  # doctest: +SKIP
    """
    spec = checked_spec(spec, **grid)
    workers = 1 if workers is None and scheduler is None else workers
    if workers == "auto":
        workers = None  # plan_workers: one per core, at most one per run
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="rgflow-scan-"))
    try:
        store.prepare_folder(folder, spec)
        points = grid_points(spec)  # the grid, computed once and passed on
        tasks = tasks_of(spec, points)
        n_workers, threads = parallel.plan_workers(len(tasks), workers)
        workers = n_workers if scheduler is None else workers
        if on_start is not None:
            finished = sum(store.has_result(folder, t) for t in tasks)
            on_start(
                ScanPlan(spec, folder, tasks, points, n_workers, threads, finished)
            )
        start = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        run_tasks(
            tasks, folder, workers=workers, scheduler=scheduler, on_done=on_done,
            progress=progress,
        )  # fmt: skip
        results = _load_results(folder, tasks)
        rounds = (1 if spec.generations == "auto" else 0) if escalate is None else escalate
        extra = _escalate(spec, points, results, rounds, folder, workers, scheduler, on_done,
                          progress)  # fmt: skip
        provenance = parallel.run_provenance(
            start, time.strftime("%Y-%m-%dT%H:%M:%S%z"), n_workers, threads
        )
        ds = assemble_dataset(spec, results, provenance, extra_points=extra, grid=points)
        ds.attrs["escalation_rounds"] = rounds
        if out is not None:
            store.write_results(folder / store.RESULTS_NAME, ds)
            # results.nc holds every number of every run now: one copy on disk (a rerun
            # reads the runs from it)
            store.release_to_results(
                folder, tasks + escalation_tasks(spec, [p for p, _ in extra])
            )
        return ds
    finally:
        if out is None:
            shutil.rmtree(folder, ignore_errors=True)


def _escalate(
    spec: ScanSpec,
    points: list[GridPoint],
    results: dict[str, Any],
    rounds: int,
    folder: Path,
    workers: int | None,
    scheduler: str | None,
    on_done: Callable[[Task], None] | None,
    progress: bool,
) -> list[tuple[GridPoint, int]]:
    """Run pool-limited points again at four times N, ``rounds`` times at most; return the
    extra points with the grid point each escalates (``results`` gains their runs)."""
    extra: list[tuple[GridPoint, int]] = []
    if rounds < 1:
        return extra
    ds = assemble_dataset(spec, results, grid=points)
    grid_size = ds.sizes["point"]
    for _ in range(rounds):
        pending = []
        current = points + [p for p, _ in extra]  # the Dataset's points
        origins = list(range(grid_size)) + [origin for _, origin in extra]
        for point, origin, verdict, reach in zip(
            current, origins, ds.verdict.values, _escalation_reach(ds), strict=True
        ):
            # a point held by the genealogy bound gains 2 generations at 4 N: run it again
            # only if that reaches the trusted run an asymptotic verdict needs
            useful = reach >= 4 * vd.MIN_WINDOW
            bigger = escalated_point(point) if verdict == "pool-limited" and useful else None
            if bigger is not None and bigger not in current:
                pending.append((bigger, origin))
        if not pending:
            break
        new_tasks = escalation_tasks(spec, [p for p, _ in pending])
        run_tasks(
            new_tasks, folder, workers=workers, scheduler=scheduler, on_done=on_done,
            progress=progress,
        )  # fmt: skip
        results.update(_load_results(folder, new_tasks))
        extra += pending
        ds = assemble_dataset(spec, results, extra_points=extra, grid=points)
    return extra


def _escalation_reach(ds: Any) -> list[float]:
    """Trusted generations each point could reach at four times N: two more where the
    genealogy bound sets the horizon (one per doubling), unbounded otherwise."""
    reach = []
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        if str(p["trust_limited_by"].values) == "genealogy":
            reach.append(float(p["trusted_genealogy"]) + 2.0)
        else:
            reach.append(math.inf)
    return reach


def _load_results(folder: Path, tasks: Sequence[Task]) -> dict[str, Any]:
    results = {t.key(): store.load_task(folder, t) for t in tasks}
    missing = [k for k, v in results.items() if v is None]
    if missing:
        raise RuntimeError(f"run_scan: {len(missing)} run(s) did not produce a result")
    return results
