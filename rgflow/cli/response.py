"""``rgflow response``: the point-load response of a slab on the command line.

``add_parser(subparsers)`` registers the command on an argparse sub-parser collection;
``run(args)`` executes it and returns the exit status.  Bad input raises
:class:`rgflow.errors.InputError` (the console script reports it in one line, status 2).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rgflow import ensembles as ens
from rgflow.cli._args import FIGURE_FORMATS, announce_compile
from rgflow.errors import InputError
from rgflow.files.arrays import load_failure
from rgflow.files.response import write_response
from rgflow.plot import response as rplot
from rgflow.plot import save
from rgflow.report import response_report
from rgflow.response import METHODS, point_load
from rgflow.response.march import DEFAULT_LIMITER, LIMITERS

#: Ensembles a field can be drawn from (cell (x, z) = member x H + z): the independent-member
#: laws of the ensemble records.
FIELD_ENSEMBLES = ens.LEAF_LAWS


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``response`` on ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    p = subparsers.add_parser(
        "response",
        help="point-load response of a slab of local constraints (d = 2)",
        description="Stress under a point load on the surface of a slab of local constraints "
        "(periodic in x): a depth march for hyperbolic fields, a boundary-value solve for "
        "elliptic ones; mixed fields are refused. Prints the row sums, centre, second moment, "
        "negative mass and (march) the two rays at a few depths.",
    )
    p.add_argument("--ensemble", help=f"draw the field; allowed: {', '.join(FIELD_ENSEMBLES)}")
    p.add_argument("--field", metavar="FILE.npy", help="a field (L, H, 2, 2, 2, 2) of full p")
    p.add_argument("--width", type=int, default=256, help="columns L of a drawn field (256)")
    p.add_argument("--depth", type=int, default=128, help="rows H of a drawn field (128)")
    p.add_argument("--seed", type=int, default=0, help="ensemble seed (default 0)")
    p.add_argument("--eps", type=float, help="ensemble amplitude (the ensemble's default)")
    p.add_argument("--isotropic", type=float, help="isotropic part (near_fpa, fpa_random_axes)")
    p.add_argument("--offset", type=float, help="offset of near_pressureless")
    p.add_argument("--angle", type=float, help="principal-axis angle of near_fpa (rad)")
    p.add_argument("--x0", type=int, help="load column (default L / 2)")
    p.add_argument("--force", type=float, nargs=2, default=(0.0, 1.0), metavar=("FX", "FZ"),
                   help="load (F_x, F_z) (default 0 1)")  # fmt: skip
    p.add_argument("--method", default="auto", choices=METHODS, help="default auto")
    p.add_argument("--limiter", default=DEFAULT_LIMITER, choices=tuple(LIMITERS),
                   help=f"march wave limiter (default {DEFAULT_LIMITER})")  # fmt: skip
    p.add_argument("--max-substeps", type=int, default=64, help="march sub-steps per row (64)")
    p.add_argument("--smooth", type=float, default=4.0, help="profile smoothing width (cells)")
    p.add_argument("--report-depths", type=int, nargs="+", metavar="Z",
                   help="planes in the printed table (default 5 spread over the depth)")
    p.add_argument("--out", metavar="DIR", help="write response.npz, response.json, figures")
    p.add_argument(
        "--format", default="png", choices=FIGURE_FORMATS, help="figure format (default png)"
    )
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.set_defaults(func=run)
    return p


def _field(args: argparse.Namespace) -> tuple[np.ndarray, dict]:
    if (args.field is None) == (args.ensemble is None):
        raise InputError("rgflow response: give exactly one of --ensemble NAME or --field FILE")
    if args.field is not None:
        path = Path(args.field)
        try:
            field = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InputError(f"--field: cannot read {path}: {load_failure(exc)}") from None
        return field, {"field": str(path.resolve())}
    if args.ensemble not in FIELD_ENSEMBLES:
        raise InputError(
            f"--ensemble: expected one of {', '.join(FIELD_ENSEMBLES)}, got {args.ensemble!r}"
        )
    for name in ("width", "depth"):
        if not 1 <= getattr(args, name) <= 1 << 14:
            raise InputError(f"--{name}: must be in 1..16384, got {getattr(args, name)}")
    params = {n: getattr(args, n) for n in ("eps", "isotropic", "offset", "angle")}
    params = {k: v for k, v in params.items() if v is not None}
    field = ens.draw_field(2, args.ensemble, (args.width, args.depth), args.seed, **params)
    return field, {"ensemble": args.ensemble, "seed": args.seed, "params": params}


def run(args: argparse.Namespace) -> int:
    """Run ``rgflow response``; return the exit status (0)."""
    announce_compile("response")

    field, source = _field(args)
    if np.ndim(field) != 6:
        raise InputError(
            f"--field: rgflow response takes d = 2 fields (L, H, 2, 2, 2, 2), got shape "
            f"{np.shape(field)} (d = 3: rgflow.response.march3.march_d3 from Python)"
        )
    n_cols = int(np.shape(field)[0]) if np.ndim(field) >= 1 else 0
    x0 = n_cols // 2 if args.x0 is None else args.x0
    start = time.time()
    result = point_load(field, x0, tuple(args.force), args.method, limiter=args.limiter,
                        max_substeps=args.max_substeps)  # fmt: skip
    elapsed = time.time() - start
    depths = args.report_depths
    if depths is None:
        depths = sorted({int(round(f * result.depth)) for f in (0, 0.125, 0.25, 0.5, 1.0)})
    bad = [z for z in depths if not 0 <= z <= result.depth]
    if bad:
        raise InputError(f"--report-depths: each must be in 0..{result.depth}, got {bad}")
    print(response_report(result, depths, args.smooth))
    if args.out is None:
        return 0
    out = Path(args.out)
    meta = {"source": source, "limiter": args.limiter, "max_substeps": args.max_substeps,
            "elapsed_s": round(elapsed, 3)}  # fmt: skip
    arrays = write_response(out, result, meta)
    print(f"\nresults: {arrays.resolve()}")
    if args.no_figures:
        return 0

    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    shown = [z for z in depths if z > 0][:4]
    for name, (fig, _) in {
        "profiles": rplot.profiles(result, shown, width=args.smooth),
        "second_moment": rplot.second_moment(result),
        "stress_map": rplot.stress_map(result),
    }.items():
        path = figures / f"{name}.{args.format}"
        save(fig, path)
        print(f"figure:  {path.resolve()}")
    return 0
