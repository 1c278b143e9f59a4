"""Command line of rgflow (an edge: argument parsing and printing only, no physics)."""

from __future__ import annotations

import argparse
import sys


class UsageError(Exception):
    """Bad command-line input: reported in one line with exit status 2."""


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
            chi = rg.isotropic_fraction(fast)
            print(
                f"  normal {'xyz'[normal]}: max |P_fast - P_reference| = {err:.1e}, "
                f"median chi {np.median(rg.isotropic_fraction(p1)):.3f} -> {np.median(chi):.3f}"
            )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rgflow", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="join a few random ensembles and print what it finds")
    demo.add_argument("--n", type=int, default=10000, help="pairs per ensemble (default 10000)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rgflow`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (UsageError, ValueError) as exc:
        if args.debug:
            raise
        print(f"rgflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rgflow: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
