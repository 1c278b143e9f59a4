"""``rgflow homogenize``: the direct solve of a field against the 2x1 rule."""

from __future__ import annotations

import argparse
from pathlib import Path

from rgflow.cli._args import FIGURE_FORMATS, announce_compile
from rgflow.errors import UsageError
from rgflow.homogenize import batch as hb
from rgflow.homogenize import dataset as hd
from rgflow.homogenize import files as hio
from rgflow.homogenize.batch import BATCH_ENSEMBLES
from rgflow.homogenize.solve import DEFAULT_STENCIL, METHODS, STENCILS
from rgflow.plot import homogenize as hp
from rgflow.plot import save
from rgflow.report import homogenize_report


def add_parser(sub) -> None:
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
        "--method", default="auto", choices=METHODS,
        help="how the periodic problem is discretised and solved: airy (d = 2: the Airy "
        "stress function on the cells, force balance exact), staggered (any d: normal "
        "stresses at cell centres, shear stresses on the edges), residual (dense least "
        "squares on the staggered grid, an independent check for small fields), auto (airy "
        "in d = 2, staggered in d = 3); default auto",
    )  # fmt: skip
    p.add_argument(
        "--stencil", default=DEFAULT_STENCIL, choices=tuple(STENCILS),
        help=f"shear-stress stencil (default {DEFAULT_STENCIL})",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="write homogenize.nc and figures here")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler instead")
    p.add_argument(
        "--format", default="png", choices=FIGURE_FORMATS, help="figure format (default png)"
    )
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    announce_compile("homogenize")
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
        ds, solution = hio.homogenize_file(
            args.field, refine=args.refine, keep_solution=True, **solve
        )
    elif args.ensemble is None:
        raise UsageError("rgflow homogenize: give --ensemble NAME or --field FILE.npy")
    else:
        params = {n: getattr(args, n) for n in ("eps", "isotropic", "offset")}
        params = {k: v for k, v in params.items() if v is not None}
        batches, solution = [], None
        for k, side in enumerate(sides):  # the first side's first replica is drawn
            batch = hb.homogenize_ensemble(
                args.dim, args.ensemble, side, replicas=args.replicas, seed=args.seed,
                refine=args.refine, workers=args.workers, scheduler=args.scheduler,
                keep_solution=k == 0, **solve, **params,
            )  # fmt: skip
            if k == 0:
                batch, solution = batch
            batches.append(batch)
        ds = batches[0] if len(batches) == 1 else hd.combine_sides(batches)
    print("\n\n".join(homogenize_report(one) for one in hd.split_sides(ds)))
    if args.out is None:
        return 0
    out = Path(args.out)
    path = hio.write_results(out / hio.RESULTS_NAME, ds)
    print(f"\nresults: {path.resolve()}")
    if args.no_figures:
        return 0

    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    fig, _ = hp.solution_map(solution)  # the first replica, as solved for the table
    written.append(figures / f"solution_map.{args.format}")
    save(fig, written[-1])
    if "side" in ds.attrs or "side" in ds.dims:
        fig, _ = hp.rule_error(ds)
        written.append(figures / f"rule_error.{args.format}")
        save(fig, written[-1])
    for file in written:
        print(f"figure:  {file.resolve()}")
    return 0
