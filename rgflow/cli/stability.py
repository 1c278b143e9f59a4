"""``rgflow stability``: the stability table (growth rates of every perturbation) on the
command line, with its figure.

It parses and calls: :func:`rgflow.stability.store.table_in` (the table, its finished rows
checkpointed in ``rows.json``, so that the same command resumes an interrupted run and loses
no finished row) or, with ``--ensemble``, :func:`rgflow.stability.growth_rates` (one
ensemble, one observable, several kicks); :func:`rgflow.stability.store.write_result` writes
``stability.nc`` (the Dataset with its provenance: parameters, seed, version, commit); it
prints the table (:func:`rgflow.report.stability_report`) and draws the figure.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rgflow.cli._args import FIGURE_FORMATS, announce_compile, int_range
from rgflow.ensembles import STABILITY_ENSEMBLES
from rgflow.plot.stability import plot_growth, plot_stability_table
from rgflow.report import stability_report
from rgflow.schedules import LISTED_SCHEDULES
from rgflow.stability import OBSERVABLES, growth_rates, store

#: Parameters of ``--preset``: quick (about a minute on two cores) and the study's full table.
PRESETS = {
    "quick": {"n": 2048, "generations": 16, "replicas": 3, "tree_generations": 10,
              "tree_members": 128},
    "full": {"n": 8192, "generations": 30, "replicas": 4, "tree_generations": None,
             "tree_members": 64},
}


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``stability`` on ``subparsers``."""
    p = subparsers.add_parser(
        "stability",
        help="growth rates of every perturbation of the fixed points: the stability table",
        description="Growth rate per generation of every perturbation (width, distance to "
        "the set, isotropic / deviatoric offset, axis rotation) of every fixed point and "
        "fixed law, under every joining schedule, d = 2 and 3. Each rate comes with its "
        "standard error over replicas and a verdict: stable if the rate is below zero by "
        "more than its Student-t margin, unstable if above, neutral if neither (the rule is "
        "printed under the table and stored in the results file). With --ensemble: one "
        "ensemble's growth rates for several kicks.",
    )

    def preset(name: str, what: str) -> str:
        values = ", ".join(f"{key} {_shown(PRESETS[key][name])}" for key in PRESETS)
        return f"{what} (default: the preset's, {values})"

    p.add_argument("--preset", choices=tuple(PRESETS), default="quick",
                   help="table size: quick (about a minute) or full (the table of "
                   "studies/stability_spectrum.py); default quick")
    p.add_argument("--dims", type=int, nargs="+", choices=(2, 3), default=(2, 3),
                   help="dimensions (default 2 3)")
    p.add_argument("--n", type=int_range(8, 10**8),
                   help=preset("n", "pool size N (constraints per pool), in [8, 10^8]"))
    p.add_argument("--generations", type=int_range(2, 10**4),
                   help=preset("generations", "RG generations, in [2, 10^4]"))
    p.add_argument("--replicas", type=int_range(2, 10**4),
                   help=preset("replicas", "independent replicas (the standard errors are "
                               "over them), in [2, 10^4]"))
    p.add_argument("--tree-generations", type=int_range(2, 30),
                   help=preset("tree_generations", "generations of the tree route (every "
                               "member a join tree of its own fresh draws, no shared "
                               "ancestry), in [2, 30]"))
    p.add_argument("--tree-members", type=int_range(64, 2**23),
                   help=preset("tree_members", "members left at the tree route's last "
                               "generation, in [64, 2^23]"))
    p.add_argument("--seed", type=int, default=20261218, help="base seed (default 20261218)")
    p.add_argument("--ensemble", choices=STABILITY_ENSEMBLES,
                   help="one ensemble's growth rates instead of the table")
    p.add_argument("--schedule", default="alternating",
                   choices=LISTED_SCHEDULES,
                   help="with --ensemble: joining schedule (default alternating)")
    p.add_argument("--observable", default="distance", choices=OBSERVABLES,
                   help="with --ensemble: observable (default distance)")
    p.add_argument("--kicks", type=float, nargs="+", default=(1e-6, 1e-3),
                   help="with --ensemble: kick sizes (default 1e-6 1e-3)")
    p.add_argument("--out", metavar="DIR", default="rgflow-stability",
                   help="output folder (default rgflow-stability)")
    p.add_argument("--format", default="png", choices=FIGURE_FORMATS,
                   help="figure format (default png)")
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.add_argument("--restart", action="store_true",
                   help="discard the folder's checkpoint and start again")
    p.set_defaults(func=run)
    return p


def _shown(value) -> str:
    # the full preset's tree route runs to the physical range of each dimension
    return "24 in d = 2 and 22 in d = 3" if value is None else str(value)


def _parameters(args: argparse.Namespace) -> dict:
    preset = dict(PRESETS[args.preset])
    for name in ("n", "generations", "replicas", "tree_generations", "tree_members"):
        if getattr(args, name) is not None:
            preset[name] = getattr(args, name)
    preset["seed"] = args.seed
    preset["dims"] = sorted(set(args.dims))
    return preset


def run(args: argparse.Namespace) -> int:
    """Run ``rgflow stability``; returns the exit status."""
    announce_compile("stability")
    out = store.prepare_folder(args.out)
    parameters = _parameters(args)
    start = time.strftime("%Y-%m-%dT%H:%M:%S")
    if args.ensemble is not None:
        ds = _growth(args, parameters)
        kind = "growth"
    else:
        ds = store.table_in(out, parameters, restart=args.restart, on_row=_print_row,
                            on_resume=_print_resume)  # fmt: skip
        print(stability_report(ds))
        kind = "table"
    path = store.write_result(out, ds, kind=kind, parameters=parameters, start=start)
    print(f"wrote {path}")
    if not args.no_figures:
        fig, _ = plot_growth(ds) if kind == "growth" else plot_stability_table(ds)
        figure = out / f"stability_{kind}.{args.format}"
        fig.savefig(figure)
        print(f"wrote {figure}")
    return 0


def _print_resume(rows: int, checkpoint: Path) -> None:
    print(f"resuming: {rows} rows from {checkpoint}")


def _print_row(key: str, record: dict) -> None:
    print(f"  {key}: {record['rate']:+.4f} +- {record['rate_error']:.4f} /gen "
          f"({record['route']}) {record['verdict']}", flush=True)


def _growth(args: argparse.Namespace, parameters: dict):
    ds = growth_rates(parameters["dims"][0] if len(parameters["dims"]) == 1 else 2,
                      args.ensemble, args.schedule, list(args.kicks), n=parameters["n"],
                      generations=parameters["generations"], replicas=parameters["replicas"],
                      seed=parameters["seed"], observable=args.observable)
    if len(parameters["dims"]) != 1:
        print("--ensemble: one dimension; using d = 2 (give --dims 3 for d = 3)")
    for i, kick in enumerate(ds.kick.values):
        print(f"kick {kick:.1e}: rate {float(ds.rate[i]):+.4f} +- {float(ds.rate_error[i]):.4f}"
              f" /gen on {int(ds.window_start[i])}-{int(ds.window_stop[i])}, trusted to "
              f"{int(ds.horizon[i])}")
    print(f"linear regime: {'yes' if bool(ds.linear) else 'no'} ({ds.attrs['linear_rule']})")
    return ds
