"""The standard figures of a scan result: :func:`scan_figures` (called by ``rgflow scan``)."""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rgflow.errors import FigureUnavailable, InputError
from rgflow.moments import trajectories_from_scan
from rgflow.plot._style import new_grid, save, styled
from rgflow.plot.cobweb import plot_cobweb
from rgflow.plot.distributions import plot_distributions
from rgflow.plot.moments import move_legend, plot_moment_flow
from rgflow.plot.plane import plot_constraint_plane
from rgflow.plot.scan import plot_scan_summary
from rgflow.results import (
    family_points,
    point_info,
    point_stats,
    sample_history,
    scan_families,
    select_points,
    trusted_generation,
    verdict_label,
)
from rgflow.scan.dataset import check_scan
from rgflow.scan.store import open_scan

FORMATS = ("png", "pdf", "svg")
KINDS = ("summary", "plane", "moments", "distributions", "cobweb")
#: Per-point figures (plane, distributions) of the standard set are written for at most this
#: many points (the default scan has 36 grid points, and one escalated point at 4N for each
#: pool-limited one); the others are listed as skipped, with the command that draws them.
MAX_POINT_FIGURES = 80


@dataclass(frozen=True)
class Skipped:
    """A figure that was not written: its name (the file name without the format suffix) and
    why."""

    figure: str
    reason: str

    def __str__(self) -> str:
        return f"{self.figure}: {self.reason}"


class Figures(list):
    """The paths of the figures written (a ``list`` of ``Path``), and ``skipped``: a list of
    :class:`Skipped`, every figure of the set that was not written, with its reason."""

    def __init__(self, paths: Iterable[Path] = (), skipped: Iterable[Skipped] = ()):
        super().__init__(paths)
        self.skipped = list(skipped)

    def add(self, other: Figures) -> None:
        self.extend(other)
        self.skipped.extend(getattr(other, "skipped", ()))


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


def _plane_skip(p: int, dim: int) -> Skipped:
    return Skipped(
        f"plane_point{p:03d}", f"d = {dim} point: the constraint plane is the d = 2 figure"
    )


def _over_cap(kind: str, p: int) -> Skipped:
    return Skipped(
        f"{kind}_point{p:03d}",
        f"the standard set draws at most {MAX_POINT_FIGURES} points; draw it with "
        f"'rgflow plot FILE --kind {kind} --point {p}'",
    )


def kind_figures(ds, kind: str, out_dir, fmt: str = "png", points=None) -> Figures:
    """Write the figures of one ``kind`` for a scan dataset.

    ``points``: the points of the per-point kinds (``plane``, ``distributions``) and the
    members of the families (``cobweb``) and moment diagrams; default every point (per-point
    kinds: the first ``MAX_POINT_FIGURES``).  Returns a :class:`Figures`: the paths written,
    and in ``.skipped`` every figure of the selection that was not written, with its reason
    (a d = 3 point has no constraint plane; a point without a stored sample; a figure whose
    data cannot be drawn).

    Raises :class:`~rgflow.errors.InputError` (one line) for an unknown kind, and its subclass
    :class:`~rgflow.errors.FigureUnavailable` for a kind the file cannot support at all (no
    d = 2 point for ``plane``, no near-set point for ``moments``).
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
    dims = [int(d) for d in ds["dim"].values]
    d2_points = [p for p in all_points if dims[p] == 2]
    sel_dims = sorted({dims[p] for p in all_points})
    where = "the file has" if points is None else "the selected points have"
    only = f"{where} only " + " and ".join(f"d = {d}" for d in sel_dims)
    _make_folder(out)
    written = Figures()

    def emit(name: str, draw) -> None:
        try:
            fig, _ = draw()
        except InputError as exc:  # the data of this figure cannot be drawn: say so, go on
            written.skipped.append(Skipped(name, f"cannot be drawn ({exc})"))
            return
        path = out / f"{name}.{fmt}"
        save(fig, path, fmt)
        written.append(path)

    def capped(kind_points: list[int]) -> list[int]:
        if points is not None:
            return kind_points
        written.skipped.extend(_over_cap(kind, p) for p in kind_points[MAX_POINT_FIGURES:])
        return kind_points[:MAX_POINT_FIGURES]

    def sampled(name: str, p: int) -> dict | None:
        history = sample_history(ds, p)
        if not history:
            written.skipped.append(Skipped(name, "the file stores no population sample of it"))
            return None
        return history

    if kind == "summary":
        emit("scan_summary", lambda: plot_scan_summary(ds, title="scan summary"))
    elif kind == "plane":
        if not d2_points:
            raise FigureUnavailable(f"kind: 'plane' needs a d = 2 point; {only}")
        written.skipped += [_plane_skip(p, dims[p]) for p in all_points if dims[p] != 2]
        for p in capped(d2_points):
            name = f"plane_point{p:03d}"
            history = sampled(name, p)
            if history is not None:
                emit(name, lambda p=p, h=history: point_plane(ds, p, h))
    elif kind == "distributions":
        for p in capped(all_points):
            name = f"distributions_point{p:03d}"
            history = sampled(name, p)
            if history is not None:
                emit(name, lambda p=p, h=history: point_distributions(ds, p, h))
    elif kind == "moments":
        trajs = trajectories_from_scan(ds, all_points)
        if not trajs:
            raise FigureUnavailable(
                "kind: 'moments' needs a point of a near_fpa or near_pressureless ensemble; "
                f"{where} none"
            )
        for dim in (2, 3):
            for cls in ("fpa", "pressureless"):
                group = [t for t in trajs if t.cls == cls and t.dim == dim]
                if group:
                    name = f"moment_flow_{cls}" + ("_d3" if dim == 3 else "")
                    emit(name, lambda group=group: _moment_figure(group))
    elif kind == "cobweb":
        keep = set(all_points)
        for name, members in family_points(ds).items():
            if any(i in keep for i in members.values()):
                emit(f"cobweb_{_slug(name)}", lambda name=name: family_cobweb(ds, name, keep))
    return written


def point_plane(ds, point: int, history=None, *, axes=None):
    """The constraint-plane figure of one d = 2 point: titled with the point's label, the
    panels with the sample size and the population's N (``n_members``)."""
    history = sample_history(ds, point) if history is None else history
    return plot_constraint_plane(
        history,
        axes=axes,
        title=point_info(ds, point)["label"],
        population_n=_population_n(ds, point),
        trusted=trusted_generation(ds, point),
    )


def point_distributions(ds, point: int, history=None, *, axes=None):
    """The distributions figure of one point, with the full population's quantiles."""
    history = sample_history(ds, point) if history is None else history
    horizon = (float(ds["trusted_generations"].values[point])
               if "trusted_generations" in ds else np.nan)
    trusted = int(horizon) if np.isfinite(horizon) else None
    return plot_distributions(
        history, point_stats(ds, point), axes=axes, title=point_info(ds, point)["label"],
        trusted=trusted,
    )


def family_cobweb(ds, family: str, points=None, *, ax=None):
    """The cobweb of one family of :func:`rgflow.results.family_points` (its members among
    ``points``, default all), every member labelled with its verdict from the file and its
    trusted horizon.  Raises :class:`InputError` if a member has too few generations."""
    members = {
        eps: i
        for eps, i in sorted(family_points(ds)[family].items())
        if points is None or i in points
    }
    sequences = scan_families(ds)[family]
    seqs = {f"ε = {eps:g}": sequences[eps] for eps in members}
    labels = dict(zip(seqs, members.values(), strict=True))
    step = int(family.split()[0][2:]) if "alternating" in family else 1
    lengths = {k: int(np.count_nonzero(np.isfinite(s))) for k, s in seqs.items()}
    if min(lengths.values()) <= step:
        step = 1
    short = min(lengths, key=lengths.__getitem__)
    if lengths[short] <= step:
        raise InputError(f"{short} has {lengths[short]} finite generation(s), need 2")
    return plot_cobweb(
        seqs,
        ax=ax,
        step=step,
        title=family,
        verdicts={k: verdict_label(ds, i) for k, i in labels.items()},
        trusted={k: trusted_generation(ds, i) for k, i in labels.items()},
    )


def _population_n(ds, point: int) -> int | dict[int, int]:
    """Size of the population the point's sample is drawn from: ``generation -> n_members``
    of the full pool (replica 0, the one sampled), else the grid's ``n``."""
    n = int(point_info(ds, point)["n"])
    if "n_members" not in ds:
        return n
    counts = point_stats(ds, point)["n_members"]
    sizes = {
        int(g): int(c)
        for g, c in zip(counts["generation"].values, counts.values, strict=True)
        if np.isfinite(c)
    }
    return sizes or n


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
        "plane": select_points(ds, dim=2)[:MAX_POINT_FIGURES],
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


def unlisted_figures(ds) -> list[Skipped]:
    """The per-point figures that :func:`figure_jobs` leaves out, each with its reason: the
    constraint plane of a d = 3 point, and the points beyond ``MAX_POINT_FIGURES``."""
    ds = check_scan(ds)
    dims = [int(d) for d in ds["dim"].values]
    d2 = [p for p, d in enumerate(dims) if d == 2]
    skipped = []
    for p, dim in enumerate(dims):
        if dim != 2:
            skipped.append(_plane_skip(p, dim))
        elif p in d2[MAX_POINT_FIGURES:]:
            skipped.append(_over_cap("plane", p))
        if p >= MAX_POINT_FIGURES:
            skipped.append(_over_cap("distributions", p))
    return skipped


def _job_figures(ds, kind: str, points, out_dir, fmt: str) -> Figures:
    try:
        return kind_figures(ds, kind, out_dir, fmt, points)
    except FigureUnavailable as exc:  # e.g. no near-set point for 'moments'
        reason = str(exc).removeprefix("kind: ").removeprefix(f"'{kind}' ")
        return Figures(skipped=[Skipped(f"{kind} figures", reason)])


_WORKER_SCAN = None


def load_worker_scan(source: str) -> None:
    """Initializer of a figure-rendering worker process: read the scan results file
    ``source`` once (:func:`scan_figures` with ``pool``)."""
    global _WORKER_SCAN
    _WORKER_SCAN = open_scan(source)


def _worker_job(kind: str, points, out_dir: str, fmt: str) -> Figures:
    return _job_figures(_WORKER_SCAN, kind, points, out_dir, fmt)


def scan_figures(ds, out_dir, fmt: str = "png", *, pool=None) -> Figures:
    """Write the standard figures of a scan result into ``out_dir``; returns their paths (a
    :class:`Figures`, whose ``skipped`` names every figure of the set not written, with why).

    Summary, moment-flow diagrams (near-FPA / near-pressureless points; one per class and
    dimension: ``moment_flow_fpa``, ``moment_flow_pressureless`` for d = 2, the same with
    ``_d3`` for d = 3), cobwebs (one per family of points differing in eps), and per point (at
    most ``MAX_POINT_FIGURES``) the distributions against generation and, for d = 2, the
    constraint plane.  The figures not written are in ``.skipped`` (in the order of the
    jobs, then :func:`unlisted_figures`).

    ``pool``: an executor (``concurrent.futures``) whose workers were initialised with
    :func:`load_worker_scan` on the file ``ds`` was read from (``rgflow scan`` and ``rgflow
    plot`` make one with :func:`rgflow.parallel.process_pool`): the same files, written
    faster (rendering is most of a default scan's time).  Without it, in this process.
    """
    ds = check_scan(ds)
    fmt = _check_format(fmt)
    jobs = figure_jobs(ds)
    result = Figures()
    if pool is None or len(jobs) < 2:
        for kind, pts in jobs:
            result.add(_job_figures(ds, kind, pts, out_dir, fmt))
        result.skipped += unlisted_figures(ds)
        return result
    _make_folder(Path(out_dir))
    # the slowest kinds first (measured on the default scan), so that no worker is left with a
    # long job at the end; the paths come back in the serial order
    rank = {kind: i for i, kind in enumerate(_SLOWEST_FIRST)}
    order = sorted(range(len(jobs)), key=lambda j: rank.get(jobs[j][0], len(rank)))
    futures = {j: pool.submit(_worker_job, *jobs[j], str(out_dir), fmt) for j in order}
    try:
        for j in range(len(jobs)):
            result.add(futures[j].result())
        result.skipped += unlisted_figures(ds)
        return result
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
