"""``rgflow plot FILE [--kind KIND ...] [--out DIR] [--format png|pdf|svg] [--point I ...]
[--workers W]``: the figures of a scan results file."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from rgflow import parallel
from rgflow.errors import InputError
from rgflow.plot.figures import (
    FORMATS,
    KINDS,
    Figures,
    figure_jobs,
    kind_figures,
    load_worker_scan,
    scan_figures,
)
from rgflow.scan.store import open_scan


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``plot`` sub-command on an ``argparse`` sub-parsers object."""
    parser = subparsers.add_parser(
        "plot",
        help="draw flow-diagram figures of a scan results file",
        description="Draw the figures of an rgflow scan result (netCDF). Without --kind the "
        "standard set is written (the same as after 'rgflow scan'). Prints one 'figure: PATH' "
        "line per figure written, then one 'skipped: NAME: REASON' line per figure not written.",
    )
    parser.add_argument("file", metavar="FILE", help="scan results file (netCDF)")
    parser.add_argument(
        "--kind",
        action="append",
        metavar="KIND",
        help=f"figure kind, repeatable: {', '.join(KINDS)} (default: all)",
    )
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="output folder (default: FILE's folder/figures)"
    )
    parser.add_argument("--format", choices=FORMATS, default="png", help="image format")
    parser.add_argument(
        "--point", action="append", type=int, metavar="I", help="grid point index (repeatable)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="W",
        help="processes rendering the standard set (default: one per core; at least 1)",
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``rgflow plot``: write the figures and print their paths, then one line per figure
    not written with its reason (``skipped: NAME: REASON``); 0 on success."""
    kinds = args.kind or []
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise InputError(f"kind: unknown {unknown[0]!r}; allowed: {', '.join(KINDS)}")
    path = Path(args.file)
    ds = open_scan(path)
    out = Path(args.out) if args.out else path.parent / "figures"
    fmt = getattr(args, "format", "png")
    points = getattr(args, "point", None)
    workers = getattr(args, "workers", None)
    if workers is not None and workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    if not kinds and points is None:
        workers = workers or os.cpu_count() or 1
        written = render_scan_figures(ds, out, fmt, workers, path)
    else:
        written = Figures()
        for kind in kinds or KINDS:
            written.add(kind_figures(ds, kind, out, fmt, points))
    for fig in written:
        print(f"figure: {fig}")
    print_skipped(written)
    return 0


def render_scan_figures(ds, out: Path, fmt: str, workers: int, source: Path) -> Figures:
    """The standard figures of a scan read from ``source``: rendered by up to ``workers``
    spawned processes (each reads ``source`` once), or in this process for one worker."""
    if workers < 1:
        raise InputError(f"workers: must be >= 1, got {workers}")
    jobs = figure_jobs(ds)
    if workers == 1 or len(jobs) < 2:
        return scan_figures(ds, out, fmt)
    with parallel.process_pool(
        min(workers, len(jobs)), initializer=load_worker_scan, initargs=(str(source),)
    ) as pool:
        return scan_figures(ds, out, fmt, pool=pool)


def print_skipped(figures) -> None:
    """One line per figure of ``figures.skipped`` (a :class:`Figures`): ``skipped: NAME:
    REASON`` (nothing for a plain list)."""
    for item in getattr(figures, "skipped", ()):
        print(f"skipped: {item}")
