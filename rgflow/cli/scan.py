"""``rgflow scan``: the stability scan (no arguments: the default scan) with its figures."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rgflow import ensembles as ens
from rgflow import warmup
from rgflow.cli._args import FIGURE_FORMATS
from rgflow.cli.plot import print_skipped, render_scan_figures
from rgflow.cli.scan_config import PRESETS, default_out, generations_arg, scan_spec
from rgflow.errors import FigureUnavailable, InputError
from rgflow.plot import figures as plot_figures
from rgflow.report import verdict_table
from rgflow.scan import LIMITS, POOLS, ScanPlan, ScanSpec, run_scan
from rgflow.scan.spec import SCAN_ENSEMBLES
from rgflow.scan.store import RESULTS_NAME
from rgflow.schedules import SCHEDULE_RECORDS


def _warm_up(spec: ScanSpec, quiet: bool) -> None:
    """Compile (or load) the kernels before the runs start, announcing a first compilation,
    so that the progress bar's estimate never counts it."""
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


def reuse_message(finished: int, total: int) -> str:
    """What a (re)run of a scan reuses: ``finished`` of ``total`` runs already in its folder."""
    if finished == 0:
        return f"running all {total} runs"
    if finished == total:
        return (f"all {total} runs cached in the folder: nothing to run, the verdicts and "
                "figures are made again from them")
    return f"resuming: {finished} of {total} runs cached in the folder, {total - finished} to run"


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
            print(f"rgflow scan: {reuse_message(scan.finished, len(scan.tasks))}")
        if scan.finished == len(scan.tasks):
            return  # nothing to run: no compilation, no progress bar
        if args.scheduler is None:
            _warm_up(spec, args.quiet)
        if not args.quiet:
            # tqdm.auto loads IPython when it is installed: only for a progress bar
            from tqdm.auto import tqdm  # noqa: PLC0415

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

    # looked up at call time (a test replaces kind_figures to inject a failure)
    written = plot_figures.Figures()
    for kind, points in plot_figures.figure_jobs(ds):
        for job in [None] if points is None else [[p] for p in points]:
            try:
                done = plot_figures.kind_figures(ds, kind, out / "figures", fmt, job)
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


def _words(values) -> str:
    """A default as a user types it (``2 3``, ``near_fpa fpa_random_axes``), not a tuple."""
    if isinstance(values, (tuple, list)):
        return " ".join(str(v) for v in values)
    return str(values)


def add_parser(sub) -> None:
    d = ScanSpec()
    lim = LIMITS
    quick = PRESETS["quick"]
    p = sub.add_parser(
        "scan",
        help="stability scan of the pressureless and FPA fixed points",
        description="Iterate the 2x1 block join on disordered ensembles of block constraints "
        "(the pool Monte Carlo: N constraints, each generation joins random pairs) over a "
        "grid of dimensions, ensembles, amplitudes and mean offsets, each point with "
        "independent replicas and a finite-pool check (the same run at N/4). For each point "
        "it fits how the distance of the population to its invariant set (FPA or "
        "pressureless) changes per generation and gives a verdict: stable, neutral, "
        "unstable, transient (the run is too short) or pool-limited (the pool cannot be "
        "trusted far enough), printed with the number that decided it and the reason. With "
        "no arguments: the default scan (the paper's stability questions, d = 2 and 3). "
        "Options override --config (TOML, same keys), which overrides --preset. Rerunning "
        "the same command resumes an interrupted scan and reuses every finished run.",
    )
    p.add_argument("--config", metavar="FILE", help="TOML file with any of the keys below")
    p.add_argument(
        "--preset",
        help=f"base parameters: default (the grid below) or quick (amplitude "
        f"{_words(quick.eps)}, N = {_words(quick.n)}, {quick.replicas} replicas: about 20 s of "
        "runs once compiled); default: default",
    )
    p.add_argument(
        "--dims", type=int, nargs="+",
        help=f"space dimensions d: {lim['dims']}; default {_words(d.dims)}",
    )  # fmt: skip
    p.add_argument(
        "--ensembles",
        nargs="+",
        help="initial ensembles of block constraints: "
        + ", ".join(f"{name} ({ens.DESCRIPTIONS[name]})" for name in SCAN_ENSEMBLES)
        + f"; default {_words(d.ensembles)}",
    )
    p.add_argument(
        "--eps", type=float, nargs="+",
        help="disorder amplitudes eps: the spread of the initial constraints about the fixed "
        f"point, in units of the unit-norm constraint; {lim['eps']}; default {_words(d.eps)}",
    )  # fmt: skip
    p.add_argument(
        "--offset",
        type=float,
        nargs="+",
        help=f"mean offsets off the invariant set, in units of the unit-norm constraint "
        f"(the isotropic part of near_fpa and fpa_random_axes, the traceless displacement of "
        f"near_pressureless); each in [-1, 1]; default {_words(d.offset)}",
    )
    p.add_argument(
        "--n", type=int, nargs="+",
        help=f"population sizes N (constraints per pool; the check runs at N/4); "
        f"{lim['n']}; default {_words(d.n)}",
    )  # fmt: skip
    p.add_argument(
        "--generations",
        type=generations_arg,
        help=f"RG generations (each doubles the block: g generations are blocks of 2^g "
        f"grains); {lim['generations']}; default {d.generations}",
    )
    p.add_argument(
        "--schedules",
        nargs="+",
        help="joining schedules (the normal of each join): "
        + ", ".join(f"{s.name} ({s.description})" for s in SCHEDULE_RECORDS.values() if s.listed)
        + f"; default {_words(d.schedules)}",
    )
    p.add_argument(
        "--modes", nargs="+",
        help="pool (each generation joins random pairs drawn with replacement: members share "
        "ancestors after about log2 N generations) or lattice (a periodic lattice of N = L^d "
        "cells joined with its neighbours and halved each generation: spatial correlations "
        f"kept, no resampling, at most d log2 L generations); default {_words(d.modes)}",
    )  # fmt: skip
    p.add_argument(
        "--replicas",
        type=int,
        help=f"independent replicas per point and pool size (the standard errors are over "
        f"them); {lim['replicas']}; default {d.replicas}",
    )
    p.add_argument(
        "--seed", type=int,
        help=f"scan seed (every run's seed derives from it and the point's parameters); "
        f"{lim['seed']}; default {d.seed}",
    )  # fmt: skip
    p.add_argument(
        "--sample-size",
        type=int,
        dest="sample_size",
        metavar="M",
        help=f"members of the population sample stored per sample generation (replica 0 "
        f"of N, at most N; what the distribution figures draw, most of the size of "
        f"results.nc); an integer in [1, 10^7]; default {d.sample_size}",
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
