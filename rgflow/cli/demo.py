"""``rgflow demo``: join random ensembles with the fast and the first-principles block map."""

from __future__ import annotations

import argparse

import numpy as np

import rgflow as rg
from rgflow import representation as rep
from rgflow.cli._args import announce_compile, int_range

#: Largest --n of ``rgflow demo`` (its arrays take about 1.5 kB a pair in d = 3).
DEMO_MAX_N = 10**6


def add_parser(sub) -> None:
    demo = sub.add_parser(
        "demo",
        help="join a few random ensembles and print what it finds",
        description="Join pairs of random Gaussian constraints (d = 2 and 3, each joining "
        "normal) with the fast block map and with its first-principles reference (the linear "
        "algebra of force balance across the joining plane), and print the largest "
        "difference of their projectors (round-off, about 1e-15, when the two agree) and the "
        "median isotropic fraction chi before and after the join (chi = 0 on the FPA set, 1 "
        "on the pressureless one).",
    )
    demo.add_argument(
        "--n",
        type=int_range(1, DEMO_MAX_N),
        default=10000,
        help=f"pairs per ensemble, in [1, {DEMO_MAX_N}] (default 10000)",
    )
    demo.add_argument(
        "--seed",
        type=int_range(0, 2**63 - 1),
        default=0,
        help="random seed, in [0, 2^63 - 1] (default 0)",
    )
    demo.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    announce_compile("demo")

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
