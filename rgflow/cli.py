"""Command line of rgflow (an edge: parsing, files and printing; the physics lives in the core).

Commands: ``rgflow scan`` (stability scan; no arguments: the default scan), ``rgflow show FILE``
(verdict table of a results file), ``rgflow plot FILE`` (figures), ``rgflow demo``.
Bad input gives a one-line message and exit status 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
import time
import tomllib
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from rgflow import scan as sc
from rgflow.errors import InputError

PRESETS: dict[str, sc.ScanSpec] = {
    "default": sc.ScanSpec(),
    "quick": sc.ScanSpec(eps=(0.01,), n=(4096,), replicas=2),  # auto generations, small N
}
CONFIG_TYPES: dict[str, tuple[type, ...]] = {
    "dims": (int,),
    "ensembles": (str,),
    "eps": (int, float),
    "offset": (int, float),
    "n": (int,),
    "generations": (int, str),
    "schedules": (str,),
    "modes": (str,),
    "replicas": (int,),
    "seed": (int,),
    "sample_size": (int,),
}
#: Largest --n of ``rgflow demo`` (its arrays take about 1.5 kB a pair in d = 3).
DEMO_MAX_N = 10**6
SCALAR_KEYS = ("generations", "replicas", "seed", "sample_size")
EXTRA_CONFIG = {"out": (str,), "workers": (int,), "preset": (str,)}


class UsageError(InputError):
    """Bad command-line input: reported in one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        raise UsageError(f"{self.prog}: {message} (see --help)")


# ------------------------------------------------------------------------------ scan
def _generations_arg(text: str) -> int | str:
    """``auto`` or an integer (the range is checked with the rest of the scan's parameters)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or an integer, got {text!r}") from None


def _int_range(low: int, high: int):
    """An argparse type: an integer in ``[low, high]`` (the message names the range; argparse
    prefixes the option's name)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{low}, {high}], got {text!r}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}], got {value}")
        return value

    return parse


def _read_config(path: str) -> dict[str, Any]:
    file = Path(path)
    try:
        raw = tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise UsageError(f"--config: file {file} does not exist") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"--config: {file} is not valid TOML ({exc})") from None
    allowed = {**CONFIG_TYPES, **EXTRA_CONFIG}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in allowed:
            raise UsageError(
                f"--config: unknown key {key!r} in {file}; allowed: {', '.join(sorted(allowed))}"
            )
        types = allowed[key]
        values = value if isinstance(value, list) else [value]
        scalar_only = key in SCALAR_KEYS or key in EXTRA_CONFIG
        if scalar_only and isinstance(value, list):
            raise UsageError(f"--config: key {key!r} takes a single value, got a list")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, types):
                names = " or ".join(t.__name__ for t in types)
                raise UsageError(f"--config: key {key!r} expects {names}, got {v!r}")
        out[key] = value
    return out


def _scan_spec(args: argparse.Namespace) -> tuple[sc.ScanSpec, dict[str, Any]]:
    config = _read_config(args.config) if args.config else {}
    preset = args.preset or config.pop("preset", "default")
    if preset not in PRESETS:
        raise UsageError(f"--preset: unknown {preset!r}; allowed: {', '.join(PRESETS)}")
    fields = asdict(PRESETS[preset])
    extras = {k: config.pop(k) for k in list(config) if k in EXTRA_CONFIG}
    fields.update(config)
    for name in CONFIG_TYPES:
        value = getattr(args, name)
        if value is not None:
            fields[name] = value
    for name in ("dims", "ensembles", "eps", "offset", "n", "schedules", "modes"):
        value = fields[name]
        fields[name] = tuple(value) if isinstance(value, (list, tuple)) else (value,)
    spec = sc.validate_spec(sc.ScanSpec(**fields))
    return spec, extras


def _default_out(spec: sc.ScanSpec) -> Path:
    digest = hashlib.sha256(spec.to_json().encode()).hexdigest()[:8]
    return Path("rgflow-out") / f"scan-{digest}"


def _warm_up(spec: sc.ScanSpec, quiet: bool) -> None:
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


def _task_cost(task: sc.Task) -> float:
    """Relative cost of a run (a d = 3 member-join costs about 8 d = 2 ones)."""
    return float(task.n) * task.generations * (8.0 if task.point.dim == 3 else 1.0)


def _cmd_scan(args: argparse.Namespace) -> int:
    from rgflow import execution, scan_io

    spec, extras = _scan_spec(args)
    out = Path(args.out or extras.get("out") or _default_out(spec))
    workers = args.workers if args.workers is not None else extras.get("workers")
    scan_io.prepare_folder(out, spec)
    tasks = sc.tasks_of(spec)
    points = sc.grid_points(spec)
    n_workers, threads = execution.plan_workers(len(tasks), workers)
    if not args.quiet:
        where = (
            f"dask scheduler {args.scheduler}"
            if args.scheduler
            else (f"{n_workers} worker(s) x {threads} numba thread(s)")
        )
        budgets = sorted({t.generations for t in tasks})
        gens = f"{budgets[0]}" if len(budgets) == 1 else f"{budgets[0]}-{budgets[-1]}"
        print(
            f"rgflow scan: {len(points)} grid points x {len(sc.POOLS)} pool sizes x "
            f"{spec.replicas} replicas = {len(tasks)} runs of {gens} generations on {where}"
        )
        print(f"rgflow scan: output folder {out.resolve()}")
    if args.scheduler is None:
        _warm_up(spec, args.quiet)
    bar = None
    if not args.quiet:
        from tqdm.auto import tqdm

        total = sum(_task_cost(t) for t in tasks)
        bar = tqdm(
            total=100.0,
            desc="runs (% of the work)",
            unit="%",
            file=sys.stderr,
            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} % [{elapsed}<{remaining}]",
        )

    def done(task: sc.Task) -> None:
        if bar is not None:  # escalated runs (pool-limited points at 4N) come on top
            bar.update(min(100.0 * _task_cost(task) / total, max(100.0 - bar.n, 0.0)))

    try:
        ds = sc.run_scan(
            spec, out=out, workers=n_workers, scheduler=args.scheduler, on_done=done,
            progress=not args.quiet,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    path = out / scan_io.RESULTS_NAME
    # the verdicts first: a figure that fails never hides them
    print(verdict_table(ds))
    print(f"\nresults: {path.resolve()}")
    figures = [] if args.no_figures else _figures(ds, out, args.format, n_workers, path, args)
    for fig in figures:
        print(f"figure:  {Path(fig).resolve()}")
    from rgflow.plot.cli import print_skipped  # one line per figure not written, with why

    print_skipped(figures)
    return 0


def _figures(ds, out: Path, fmt: str, workers: int, source: Path, args) -> list[Path]:
    """The scan's figures; a figure that fails is named in one line on stderr (the verdicts and
    the results file are complete by then) and the others are still written."""
    from rgflow.plot import scan_figures

    try:
        return scan_figures(ds, out / "figures", fmt=fmt, workers=workers, source=source)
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
            except Exception as exc:
                if isinstance(exc, ValueError) and str(exc).startswith("kind:"):
                    continue  # a kind this scan has no data for (as scan_figures skips it)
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


def _fmt(x: float, width: int = 6, digits: int = 3) -> str:
    if not math.isfinite(x):
        return "-".rjust(width)
    return f"{x:{width}.{digits}f}"


def _number(point, name: str) -> float:
    """A per-point number, NaN if the file predates the variable."""
    return float(point[name]) if name in point else math.nan


def _text(point, name: str) -> str:
    return str(point[name].values) if name in point else ""


def verdict_table(ds) -> str:
    """Plain-text table of a scan's verdicts, one row per grid point.

    Format-2 files show the asymptotic verdict (late-window slope, its window, turnover,
    trusted horizon, nearest landmark); format-1 files their fixed-window fits.
    """
    if "slope_late" not in ds:
        return _verdict_table_v1(ds)
    header = (
        f"{'grid point':<50} {'axes':>10} {'contraction':>11} {'theory':>6} {'late slope/gen':>17} "
        f"{'window':>9} {'net':>6} {'turnover':>8} {'trust':>5} {'set dist.':>9} "
        f"{'nearest point':>22} "
        f"{'verdict':>12}"
    )
    lines = [header, "-" * len(header)]
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        late = f"{_fmt(float(p.slope_late), 7, 4)} ± {_fmt(float(p.slope_late_se), 6, 4)}"
        start, end = float(p.window_start), float(p.window_end)
        window = f"{start:.0f}-{end:.0f}" if math.isfinite(start) else "-"
        turn = float(p.turnover_generation)
        trust = float(p.trusted_generations)
        set_distance = math.nan
        cls = _text(p, "verdict_class")
        if cls in ("fpa", "pressureless"):
            set_distance = float(p.landmark_final.sel(landmark=f"{cls}_set"))
        k = _text(p, "landmark_nearest")
        nearest = "-"
        if k:
            dist = float(p.landmark_final.sel(landmark=k))
            nearest = f"{k} {dist:.1e}"
        lines.append(
            f"{str(p.label.values)[:50]:<50} {_text(p, 'axes'):>10} "
            f"{_fmt(float(p.contraction), 11)} {_fmt(float(p.contraction_predicted))} "
            f"{late:>17} {window:>9} "
            f"{_fmt(float(p.net_change), 6, 2)} "
            f"{(f'g={turn:.0f}' if math.isfinite(turn) else '-'):>8} "
            f"{(f'{trust:.0f}' if math.isfinite(trust) else '-'):>5} "
            f"{(f'{set_distance:9.1e}' if math.isfinite(set_distance) else '-'):>9} "
            f"{nearest:>22} "
            f"{str(p.verdict.values):>12}"
        )
    lines.append("")
    lines.append(
        "contraction: chart-spread ratio child/parent per generation over the run (theory: "
        "1/sqrt2 near a fixed point, 1 for Cauchy-distributed axes in d = 2); "
        "late slope: slope of log median distance to the point's invariant set (FPA or "
        "pressureless) in the late window (generations shown), replica mean ± standard error; "
        "net: change of log distance over the trusted run; turnover: generation where the "
        "drift changed sign (transient growth then decay, or the reverse); trust: last "
        "generation at which N and N/4 agree; set dist.: median distance to the tested set at "
        "the end; nearest point: the named axis-aligned constraint (or the start point) "
        "nearest to the population at the end, with its median distance; axes: fixed (one "
        "principal-axis frame) or disordered (random frames). Verdict rules (rate tolerance "
        f"{ds.attrs.get('rate_tolerance', '?')}/gen, windows of at least "
        f"{ds.attrs.get('min_window', '?')} generations): see the file's attrs verdict_rules "
        "or rgflow.verdicts; 'transient' means the run is too short or the rate still changes."
    )
    return "\n".join(lines)


def _verdict_table_v1(ds) -> str:
    header = (
        f"{'grid point':<54} {'contraction [95% CI]':>24} {'theory':>6} "
        f"{'drift/gen [95% CI]':>26} {'theory':>6} {'final d':>8} {'pool':>5} {'fluct.':>9} "
        f"{'verdict':>9}"
    )
    lines = [header, "-" * len(header)]
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        c = (
            f"{_fmt(float(p.contraction))} [{_fmt(float(p.contraction_lo), 5)},"
            f"{_fmt(float(p.contraction_hi), 5)}]"
        )
        # older format-1 files lack some variables: shown as '-'
        drift = "drift_distance" if "drift_distance" in p else "drift_chi"
        d = (
            f"{_fmt(_number(p, drift), 7)} [{_fmt(_number(p, drift + '_lo'), 7)},"
            f"{_fmt(_number(p, drift + '_hi'), 7)}]"
        )
        final = _number(p, "distance_final")
        limited = _number(p, "pool_limited")
        pool = "-" if not math.isfinite(limited) else ("LIM" if int(limited) else "ok")
        lines.append(
            f"{str(p.label.values)[:54]:<54} {c:>24} "
            f"{_fmt(_number(p, 'contraction_predicted'))} "
            f"{d:>26} {_fmt(_number(p, 'drift_predicted'))} "
            f"{(f'{final:8.1e}' if math.isfinite(final) else '-'):>8} {pool:>5} "
            f"{(_text(p, 'verdict_fluctuations') or '-'):>9} {str(p.verdict.values):>9}"
        )
    lines.append("")
    lines.append(
        "contraction: chart-spread ratio child/parent per generation (theory: linear "
        "1/sqrt2 near a fixed point, 1 for Cauchy-distributed axes in d = 2); drift: "
        "slope of log median distance to the point's invariant set per generation (theory: "
        "linear, -ln(2)/2 for a centred ensemble, 0 for a persisting mean offset); "
        "pool: LIM if N and N/4 disagree beyond 3 standard errors; verdict: "
        f"stable/neutral/unstable/undecided at tolerance {sc.TOLERANCE} per generation."
    )
    return "\n".join(lines)


def _cmd_show(args: argparse.Namespace) -> int:
    from rgflow import scan_io

    ds = scan_io.read_results(args.file)
    print(verdict_table(ds))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    import numpy as np

    import rgflow as rg
    from rgflow import representation as rep

    rng = np.random.default_rng(args.seed)
    for dim in (2, 3):
        c = rep.n_constraints(dim)
        q = rng.normal(size=(2, args.n, c, dim, dim))
        q = q + np.swapaxes(q, -1, -2)
        p1, p2 = rg.q_to_p(q[0]), rg.q_to_p(q[1])
        print(f"d = {dim}: joining {args.n} random pairs of Gaussian constraints")
        for normal in range(dim):
            fast = rg.combine(p1, p2, normal)
            ref = rg.combine_reference(p1, p2, normal)
            err = float(np.max(np.abs(rg.projector(fast) - rg.projector(ref))))
            print(
                f"  normal {'xyz'[normal]}: max |P_fast - P_reference| = {err:.1e}, "
                f"median chi {np.median(rg.isotropic_fraction(p1)):.3f} -> "
                f"{np.median(rg.isotropic_fraction(fast)):.3f}"
            )
    return 0


# ------------------------------------------------------------------------------ homogenize
def _homogenize_parser(sub) -> None:
    from rgflow.homogenize import DEFAULT_STENCIL, METHODS, STENCILS
    from rgflow.homogenize_batch import BATCH_ENSEMBLES

    p = sub.add_parser(
        "homogenize",
        help="direct solve: the exact effective constraint of a field, against the 2x1 rule",
        description="Solve force balance and the local constraints over a periodic field (an "
        "ensemble's lattice-mode field, or a .npy file of full p tensors) for its exact "
        "effective constraint; print it with the hierarchical 2x1 rule's constraint on the "
        "same grid, their projector distance and the count of effective constraints with the "
        "singular values that decide it. Several replicas: a table and mean +- standard error.",
    )
    p.add_argument("--dim", type=int, default=2, choices=(2, 3), help="dimension (default 2)")
    p.add_argument("--ensemble", help=f"initial ensemble; allowed: {', '.join(BATCH_ENSEMBLES)}")
    p.add_argument("--field", metavar="FILE.npy", help="a field of full p tensors instead")
    p.add_argument(
        "--side",
        type=int,
        nargs="+",
        metavar="L",
        help="cells per axis, a power of 2; several: one batch per side (default 16)",
    )
    p.add_argument("--replicas", type=int, default=1, help="independent fields (default 1)")
    p.add_argument("--seed", type=int, default=0, help="batch seed (default 0)")
    p.add_argument("--eps", type=float, help="ensemble amplitude (the ensemble's default)")
    p.add_argument("--isotropic", type=float, help="isotropic part of near_fpa / fpa_random_axes")
    p.add_argument("--offset", type=float, help="offset of near_pressureless")
    p.add_argument("--refine", type=int, default=1, help="sub-cells per cell and axis (default 1)")
    p.add_argument(
        "--method", default="auto", choices=METHODS, help="linear algebra (default auto)"
    )
    p.add_argument(
        "--stencil", default=DEFAULT_STENCIL, choices=tuple(STENCILS),
        help=f"shear-stress stencil (default {DEFAULT_STENCIL})",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="write homogenize.nc and figures here")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler instead")
    p.add_argument(
        "--format", default="png", choices=("png", "pdf", "svg"), help="figure format (default png)"
    )
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.set_defaults(func=_cmd_homogenize)


def _rows_text(rows, indent: str = "  ") -> str:
    import numpy as np

    rows = np.asarray(rows, float)
    rows = rows[np.all(np.isfinite(rows), axis=-1)]
    if rows.size == 0:
        return f"{indent}(none)"
    return "\n".join(indent + "[" + ", ".join(f"{x: .10f}" for x in r) + "]" for r in rows)


def homogenize_report(ds) -> str:
    """Plain text of a direct-solve Dataset: one field in full, or a table over replicas."""
    import numpy as np

    from rgflow.homogenize_batch import rule_error_summary

    lines = [
        f"rgflow homogenize: {ds.attrs.get('label', '')}, {ds.attrs.get('cells', '?')} cells, "
        f"method {ds.attrs.get('method', '?')}, stencil {ds.attrs.get('stencil', '?')}, "
        f"refine {ds.attrs.get('refine', 1)}"
    ]
    if ds.sizes["replica"] == 1:
        r = ds.isel(replica=0)
        sv = r.singular_values.values
        sv = sv[np.isfinite(sv)]
        lines += [
            f"effective constraints: {int(r.n_effective)} (a block has c = {int(r.n_block)})",
            "singular values: "
            + ", ".join(f"{x:.6e}" for x in sv)
            + f"; gap {float(r.rank_gap):.6g} (rank_tol {ds.attrs.get('rank_tol')})",
            f"nullity {int(r.nullity)}, residual {float(r.residual):.3e}",
            "p_eff (Mandel rows):",
            _rows_text(r.rows_effective.values),
            "rule p (Mandel rows):",
            _rows_text(r.rows_rule.values),
            f"projector distance |P_eff - P_rule| = {float(r.rule_distance):.10g}",
            f"chi: exact {float(r.chi_exact):.10g}, rule {float(r.chi_rule):.10g}",
        ]
        if int(r.n_effective) != int(r.n_block):
            lines.append(
                "the effective constraint is no block constraint (n_effective != c): no "
                "distance to the rule"
            )
        return "\n".join(lines)
    header = f"{'replica':>7} {'n_eff':>5} {'gap':>10} {'nullity':>7} {'distance':>14} " \
        f"{'chi exact':>12} {'chi rule':>12}"  # fmt: skip
    lines += [header, "-" * len(header)]
    for i in range(ds.sizes["replica"]):
        r = ds.isel(replica=i)
        lines.append(
            f"{i:>7d} {int(r.n_effective):>5d} {float(r.rank_gap):>10.3g} {int(r.nullity):>7d} "
            f"{float(r.rule_distance):>14.10g} {float(r.chi_exact):>12.5g} "
            f"{float(r.chi_rule):>12.5g}"
        )
    s = rule_error_summary(ds)
    lines.append(
        f"rule distance: mean {s['mean']:.10g} +- {s['se']:.10g} (standard error) over "
        f"{s['n']} replicas; {s['n_excluded']} excluded (n_effective != c)"
    )
    return "\n".join(lines)


def _cmd_homogenize(args: argparse.Namespace) -> int:
    from rgflow import homogenize_batch as hb
    from rgflow import homogenize_io as hio

    solve = {"method": args.method, "stencil": args.stencil}
    sides = args.side or [16]
    if args.field is not None:
        if args.ensemble is not None:
            raise UsageError("rgflow homogenize: give --ensemble or --field, not both")
        given = [n for n in ("eps", "isotropic", "offset", "side") if getattr(args, n) is not None]
        if given or args.replicas != 1:
            extra = ", ".join(
                f"--{n}" for n in given + (["replicas"] if args.replicas != 1 else [])
            )
            raise UsageError(f"rgflow homogenize: {extra} belong to an ensemble, not to --field")
        field = hio.load_field(args.field)
        ds = hio.homogenize_file(args.field, refine=args.refine, **solve)
    elif args.ensemble is None:
        raise UsageError("rgflow homogenize: give --ensemble NAME or --field FILE.npy")
    else:
        params = {n: getattr(args, n) for n in ("eps", "isotropic", "offset")}
        params = {k: v for k, v in params.items() if v is not None}
        batches = [
            hb.homogenize_ensemble(
                args.dim, args.ensemble, side, replicas=args.replicas, seed=args.seed,
                refine=args.refine, workers=args.workers, scheduler=args.scheduler, **solve,
                **params,
            )
            for side in sides
        ]  # fmt: skip
        ds = batches[0] if len(batches) == 1 else hb.combine_sides(batches)
        field = None
    print("\n\n".join(homogenize_report(one) for one in hb.split_sides(ds)))
    if args.out is None:
        return 0
    out = Path(args.out)
    path = hio.write_results(out / hio.RESULTS_NAME, ds)
    print(f"\nresults: {path.resolve()}")
    if args.no_figures:
        return 0
    from rgflow.homogenize import homogenize, refine_field
    from rgflow.plot import homogenize as hp
    from rgflow.plot._style import save

    if field is None:  # the first replica of the first side
        first = hb.split_sides(ds)[0]
        seed0 = int(first.replica_seed.values[0])
        field = hb.draw_field(args.dim, args.ensemble, sides[0], seed0, **params)
    fine = refine_field(field, args.refine) if args.refine != 1 else field
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    fig, _ = hp.solution_map(homogenize(fine, **solve))
    written.append(figures / f"solution_map.{args.format}")
    save(fig, written[-1])
    if "side" in ds.attrs or "side" in ds.dims:
        fig, _ = hp.rule_error(ds)
        written.append(figures / f"rule_error.{args.format}")
        save(fig, written[-1])
    for file in written:
        print(f"figure:  {file.resolve()}")
    return 0


# ------------------------------------------------------------------------------ parser
def _scan_parser(sub) -> None:
    d = sc.ScanSpec()
    lim = sc.LIMITS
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
        type=_generations_arg,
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
        "--format", default="png", choices=("png", "pdf", "svg"), help="figure format (default png)"
    )
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_scan)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rgflow", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _scan_parser(sub)
    show = sub.add_parser("show", help="print the verdict table of a scan results file")
    show.add_argument("file", metavar="FILE")
    show.set_defaults(func=_cmd_show)
    from rgflow.plot.cli import add_plot_parser

    add_plot_parser(sub)
    _homogenize_parser(sub)
    demo = sub.add_parser("demo", help="join a few random ensembles and print what it finds")
    demo.add_argument(
        "--n",
        type=_int_range(1, DEMO_MAX_N),
        default=10000,
        help=f"pairs per ensemble, in [1, {DEMO_MAX_N}] (default 10000)",
    )
    demo.add_argument(
        "--seed",
        type=_int_range(0, 2**63 - 1),
        default=0,
        help="random seed, in [0, 2^63 - 1] (default 0)",
    )
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rgflow`` console script."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv == [] or argv == ["--debug"]:
        argv = argv + ["scan"]  # no command: the main job
    debug = "--debug" in argv
    if debug:  # accepted anywhere on the line, not only before the command
        argv = ["--debug"] + [a for a in argv if a != "--debug"]
    try:
        args = parser.parse_args(argv)
        return int(args.func(args))
    except (UsageError, InputError) as exc:
        if debug:
            raise
        print(f"rgflow: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rgflow: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not bad input: say so, and how to see the traceback
        if debug:
            raise
        print(
            f"rgflow: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the "
            "traceback, and please report it)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
