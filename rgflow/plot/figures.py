"""The standard figures of a scan result: :func:`scan_figures` (called by ``rgflow scan``)."""

from __future__ import annotations

import re
from pathlib import Path

from rgflow.errors import InputError
from rgflow.moments import trajectories_from_scan
from rgflow.plot._style import new_grid, save, styled
from rgflow.plot.cobweb import plot_cobweb
from rgflow.plot.distributions import plot_distributions
from rgflow.plot.moments import move_legend, plot_moment_flow
from rgflow.plot.plane import plot_constraint_plane
from rgflow.plot.scan import plot_scan_summary
from rgflow.results import point_info, point_stats, sample_history, scan_families, select_points
from rgflow.schema import check_scan, open_scan

FORMATS = ("png", "pdf", "svg")
KINDS = ("summary", "plane", "moments", "distributions", "cobweb")
#: Per-point figures (plane, distributions) are written for at most this many points.
MAX_POINT_FIGURES = 24


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise InputError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    return fmt


@styled
def _moment_figure(trajectories):
    dim = trajectories[0].dim
    fig, axes = new_grid(None, 2, ncols=2, panel=(5.2, 4.2))
    plot_moment_flow(trajectories, ax=axes[0], title=f"off-set mean vs spread (d = {dim})")
    plot_moment_flow(
        trajectories, ax=axes[1], relative=True, title=f"drift of the mean (d = {dim})"
    )
    move_legend(axes[0], axes[1])
    return fig, axes


def kind_figures(ds, kind: str, out_dir, fmt: str = "png", points=None) -> list[Path]:
    """Write the figures of one ``kind`` for a scan dataset; returns the paths.

    Raises ``ValueError`` (one line) for an unknown kind or a kind the file cannot support.
    """
    ds = check_scan(ds)
    fmt = _check_format(fmt)
    out = Path(out_dir)
    if kind not in KINDS:
        raise InputError(f"kind: unknown {kind!r}; allowed: {', '.join(KINDS)}")
    all_points = list(range(ds.sizes["point"])) if points is None else list(points)
    bad = [p for p in all_points if not 0 <= p < ds.sizes["point"]]
    if bad:
        raise InputError(f"point: {bad[0]} out of range 0..{ds.sizes['point'] - 1}")
    d2_points = [p for p in all_points if p in select_points(ds, dim=2)]
    sel_dims = sorted({int(ds["dim"].values[p]) for p in all_points})
    where = "the file has" if points is None else "the selected points have"
    only = f"{where} only " + " and ".join(f"d = {d}" for d in sel_dims)
    _make_folder(out)
    written: list[Path] = []

    def emit(fig, name: str) -> None:
        path = out / f"{name}.{fmt}"
        save(fig, path, fmt)
        written.append(path)

    if kind == "summary":
        fig, _ = plot_scan_summary(ds, title="scan summary")
        emit(fig, "scan_summary")
    elif kind == "plane":
        if not d2_points:
            raise InputError(f"kind: 'plane' needs a d = 2 point; {only}")
        for p in d2_points[:MAX_POINT_FIGURES]:
            info = point_info(ds, p)
            fig, _ = plot_constraint_plane(sample_history(ds, p), title=f"{info['label']}")
            emit(fig, f"plane_point{p:03d}")
    elif kind == "distributions":
        for p in all_points[:MAX_POINT_FIGURES]:
            info = point_info(ds, p)
            fig, _ = plot_distributions(
                sample_history(ds, p), point_stats(ds, p), title=f"{info['label']}"
            )
            emit(fig, f"distributions_point{p:03d}")
    elif kind == "moments":
        trajs = trajectories_from_scan(ds, all_points)
        if not trajs:
            raise InputError(
                "kind: 'moments' needs a point of a near_fpa or near_pressureless ensemble; "
                f"{where} none"
            )
        for dim in (2, 3):
            for cls in ("fpa", "pressureless"):
                group = [t for t in trajs if t.cls == cls and t.dim == dim]
                if group:
                    fig, _ = _moment_figure(group)
                    emit(fig, f"moment_flow_{cls}" + ("_d3" if dim == 3 else ""))
    elif kind == "cobweb":
        families = scan_families(ds)
        for name, members in families.items():
            if points is not None:
                keep = {point_info(ds, p)["eps"] for p in all_points}
                members = {e: v for e, v in members.items() if e in keep}
            if not members:
                continue
            step = int(name.split()[0][2:]) if "alternating" in name else 1
            seqs = {f"ε = {eps:g}": seq for eps, seq in sorted(members.items())}
            if min(len(s) for s in seqs.values()) <= step:
                step = 1
            fig, _ = plot_cobweb(seqs, step=step, title=name)
            emit(fig, f"cobweb_{_slug(name)}")
    return written


#: Per-point figures per job when the figures are rendered in several processes.
POINTS_PER_JOB = 6
_SLOWEST_FIRST = ("moments", "distributions", "plane", "cobweb", "summary")


def figure_jobs(ds) -> list[tuple[str, list[int] | None]]:
    """The standard figures of a scan as independent jobs ``(kind, points)`` for
    :func:`kind_figures`, in the order :func:`scan_figures` writes them: one job per kind, the
    per-point kinds split into groups of ``POINTS_PER_JOB`` points."""
    ds = check_scan(ds)
    every = list(range(ds.sizes["point"]))
    per_point = {
        "plane": [p for p in every if p in select_points(ds, dim=2)][:MAX_POINT_FIGURES],
        "distributions": every[:MAX_POINT_FIGURES],
    }
    jobs: list[tuple[str, list[int] | None]] = []
    for kind in KINDS:
        if kind not in per_point:
            jobs.append((kind, None))
            continue
        pts = per_point[kind]
        jobs += [(kind, pts[i : i + POINTS_PER_JOB]) for i in range(0, len(pts), POINTS_PER_JOB)]
    return jobs


def _job_figures(ds, kind: str, points, out_dir, fmt: str) -> list[Path]:
    try:
        return kind_figures(ds, kind, out_dir, fmt, points)
    except ValueError as exc:
        if not str(exc).startswith("kind:"):
            raise
        return []  # a kind the scan cannot support (e.g. no d = 2 point for 'plane')


_WORKER_SCAN = None


def _load_worker_scan(source: str) -> None:
    global _WORKER_SCAN
    _WORKER_SCAN = open_scan(source)


def _worker_job(kind: str, points, out_dir: str, fmt: str) -> list[Path]:
    return _job_figures(_WORKER_SCAN, kind, points, out_dir, fmt)


def scan_figures(
    ds, out_dir, fmt: str = "png", *, workers: int = 1, source=None
) -> list[Path]:
    """Write the standard figures of a scan result into ``out_dir``; returns their paths.

    Summary, moment-flow diagrams (near-FPA / near-pressureless points; one per class and
    dimension: ``moment_flow_fpa``, ``moment_flow_pressureless`` for d = 2, the same with
    ``_d3`` for d = 3), cobwebs (one per family of points differing in eps), and per point (at
    most ``MAX_POINT_FIGURES``) the distributions against generation and, for d = 2, the
    constraint plane.

    With ``workers > 1`` and ``source``, the scan's results file (whose contents ``ds`` is),
    the figures are rendered by that many spawned processes, each reading ``source`` once:
    the same files, written faster (rendering is most of a default scan's time).
    """
    ds = check_scan(ds)
    if workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    fmt = _check_format(fmt)
    jobs = figure_jobs(ds)
    if workers == 1 or source is None or len(jobs) < 2:
        return [path for kind, pts in jobs for path in _job_figures(ds, kind, pts, out_dir, fmt)]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    _make_folder(Path(out_dir))
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_load_worker_scan,
        initargs=(str(source),),
    ) as pool:
        # the slowest kinds first (measured on the default scan), so that no worker is left
        # with a long job at the end; the paths come back in the serial order
        rank = {kind: i for i, kind in enumerate(_SLOWEST_FIRST)}
        order = sorted(range(len(jobs)), key=lambda j: rank.get(jobs[j][0], len(rank)))
        futures = {j: pool.submit(_worker_job, *jobs[j], str(out_dir), fmt) for j in order}
        try:
            return [path for j in range(len(jobs)) for path in futures[j].result()]
        except BaseException:  # Ctrl-C or a failed job: start no further job
            for future in futures.values():
                future.cancel()
            raise


def _make_folder(folder: Path) -> None:
    """Create the figure folder, or say in one line why it cannot be."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"out: cannot create or write folder {folder} ({exc.strerror})") from None
