"""``rgflow scan``: the stability scan (no arguments: the default scan) with its figures."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rgflow.cli._args import FIGURE_FORMATS
from rgflow.cli.plot import print_skipped, render_scan_figures
from rgflow.cli.scan_config import PRESETS, default_out, generations_arg, scan_spec
from rgflow.errors import FigureUnavailable, InputError
from rgflow.report import verdict_table
from rgflow.scan import LIMITS, POOLS, ScanPlan, ScanSpec, run_scan
from rgflow.scan.store import RESULTS_NAME


def _warm_up(spec: ScanSpec, quiet: bool) -> None:
    """Compile (or load) the kernels before the runs start, announcing a first compilation,
    so that the progress bar's estimate never counts it."""
    from rgflow import warmup

    compiling = not warmup.kernels_cached(spec.dims)
    parallel = warmup.compiles_in_parallel(spec.dims, cached=not compiling)
    if not quiet and compiling:
        # measured on the project's 2-core machine, shared with other jobs: 1.5-2 minutes
        how = "in 2 processes, about 1.5-2 minutes" if parallel else "about 1-2 minutes"
        print(
            "rgflow scan: compiling the numba kernels (first run on this machine, or the "
            f"kernels changed): {how}; later runs load them from the cache",
            flush=True,
        )
    begin = time.perf_counter()
    warmup.warm_up(spec.dims, spec.modes, spec.ensembles, parallel=parallel)
    if not quiet and compiling:
        print(f"rgflow scan: kernels compiled in {time.perf_counter() - begin:.0f} s", flush=True)


def run(args: argparse.Namespace) -> int:
    spec, extras = scan_spec(args)
    out = Path(args.out or extras.get("out") or default_out(spec))
    workers = args.workers if args.workers is not None else extras.get("workers", "auto")
    bar = None
    plan: list[ScanPlan] = []

    def started(scan: ScanPlan) -> None:
        nonlocal bar
        plan.append(scan)
        if not args.quiet:
            where = (
                f"dask scheduler {args.scheduler}"
                if args.scheduler
                else (f"{scan.workers} worker(s) x {scan.threads} numba thread(s)")
            )
            budgets = sorted({t.generations for t in scan.tasks})
            gens = f"{budgets[0]}" if len(budgets) == 1 else f"{budgets[0]}-{budgets[-1]}"
            print(
                f"rgflow scan: {len(scan.points)} grid points x {len(POOLS)} pool sizes x "
                f"{spec.replicas} replicas = {len(scan.tasks)} runs of {gens} generations on "
                f"{where}"
            )
            print(f"rgflow scan: output folder {out.resolve()}")
        if args.scheduler is None:
            _warm_up(spec, args.quiet)
        if not args.quiet:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=100.0,
                desc="runs (% of the work)",
                unit="%",
                file=sys.stderr,
                bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} % [{elapsed}<{remaining}]",
            )

    def done(task) -> None:
        if bar is not None:  # escalated runs (pool-limited points at 4N) come on top
            share = 100.0 * plan[0].work_fraction(task)
            bar.update(min(share, max(100.0 - bar.n, 0.0)))

    try:
        ds = run_scan(
            spec, out=out, workers=workers, scheduler=args.scheduler, on_start=started,
            on_done=done, progress=not args.quiet,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    path = out / RESULTS_NAME
    # the verdicts first: a figure that fails never hides them
    print(verdict_table(ds))
    print(f"\nresults: {path.resolve()}")
    n_workers = plan[0].workers if plan else 1
    figures = [] if args.no_figures else _figures(ds, out, args.format, n_workers, path, args)
    for fig in figures:
        print(f"figure:  {Path(fig).resolve()}")
    print_skipped(figures)  # one line per figure not written, with why
    return 0


def _figures(ds, out: Path, fmt: str, workers: int, source: Path, args) -> list[Path]:
    """The scan's figures; a figure that fails is named in one line on stderr (the verdicts and
    the results file are complete by then) and the others are still written."""
    try:
        return render_scan_figures(ds, out / "figures", fmt, workers, source)
    except InputError:
        raise  # e.g. an unwritable figure folder: one line, exit 2
    except Exception:
        if getattr(args, "debug", False):
            raise
    # one figure failed: render them one by one, to write the others and name the failures
    from rgflow.plot.figures import Figures, figure_jobs, kind_figures

    written = Figures()
    for kind, points in figure_jobs(ds):
        for job in [None] if points is None else [[p] for p in points]:
            try:
                done = kind_figures(ds, kind, out / "figures", fmt, job)
                written += done
                written.skipped += done.skipped
            except FigureUnavailable:
                continue  # a kind this scan has no data for (as scan_figures skips it)
            except Exception as exc:
                which = (
                    kind if job is None else f"{kind} of point {job[0]} ({ds.label.values[job[0]]})"
                )
                print(
                    f"rgflow: figure {which} not written: {type(exc).__name__}: {exc} (the "
                    f"verdicts and {source} are complete; rgflow --debug plot {source} --kind "
                    f"{kind} shows the traceback)",
                    file=sys.stderr,
                )
    return written


def add_parser(sub) -> None:
    d = ScanSpec()
    lim = LIMITS
    p = sub.add_parser(
        "scan",
        help="stability scan of the pressureless and FPA fixed points",
        description="Run the pool engine over a grid of parameters with replicas and a "
        "finite-pool check (N and N/4), fit contraction factors and drifts, give verdicts. "
        "With no arguments: the default scan (paper's stability questions, d = 2 and 3). "
        "Options override --config (TOML, same keys), which overrides --preset. Rerunning "
        "the same command resumes an interrupted scan.",
    )
    p.add_argument("--config", metavar="FILE", help="TOML file with any of the keys below")
    p.add_argument("--preset", help=f"base parameters: {', '.join(PRESETS)} (default: default)")
    p.add_argument(
        "--dims", type=int, nargs="+", help=f"dimensions; default {d.dims}; {lim['dims']}"
    )
    p.add_argument(
        "--ensembles",
        nargs="+",
        help=f"initial ensembles; default {d.ensembles}; allowed: {lim['ensembles']}",
    )
    p.add_argument(
        "--eps", type=float, nargs="+", help=f"amplitudes; default {d.eps}; {lim['eps']}"
    )
    p.add_argument(
        "--offset",
        type=float,
        nargs="+",
        help=f"mean offsets off the invariant set; default {d.offset}; {lim['offset']}",
    )
    p.add_argument("--n", type=int, nargs="+", help=f"population sizes; default {d.n}; {lim['n']}")
    p.add_argument(
        "--generations",
        type=generations_arg,
        help=f"RG generations; default {d.generations}; {lim['generations']}",
    )
    p.add_argument(
        "--schedules",
        nargs="+",
        help=f"joining schedules; default {d.schedules}; allowed: {lim['schedules']}",
    )
    p.add_argument("--modes", nargs="+", help=f"default {d.modes}; allowed: {lim['modes']}")
    p.add_argument(
        "--replicas",
        type=int,
        help=f"independent replicas per point; default {d.replicas}; {lim['replicas']}",
    )
    p.add_argument("--seed", type=int, help=f"scan seed; default {d.seed}; {lim['seed']}")
    p.add_argument(
        "--sample-size",
        type=int,
        dest="sample_size",
        metavar="M",
        help=f"stored population sample per sample generation (most of the size of "
        f"results.nc); default {d.sample_size}; {lim['sample_size']}",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="output folder (default rgflow-out/scan-<hash of the parameters>)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="local worker processes (default: one per core; threads per worker "
        "are capped so that workers x threads <= cores)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the runs to this dask.distributed scheduler instead",
    )
    p.add_argument(
        "--format", default="png", choices=FIGURE_FORMATS, help="figure format (default png)"
    )
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
