"""Benchmark of one pool generation: engine vs plain numpy vs a memory-access roofline.

Run by hand: ``make bench-pool`` or ``python benchmarks/bench_pool.py [--quick]``.  In one run,
for each size it measures member-joins per second of

* the engine (``rgflow.pool.pool_generation``: counter-based pair draw, join, canonical gauge),
* a plain-numpy vectorised pool step (``Generator.integers`` pairs, fancy-index gather, the same
  closed form), and
* a roofline kernel that only draws the same two random members and writes their sum (the
  memory-access limit of the pool's random-gather pattern),

and the cost of the per-generation statistics as a fraction of a generation with statistics:
``stats/gen = (t_fused - t_engine) / t_fused`` where ``t_fused`` is
``pool_generation_with_statistics`` (what ``run_pool`` runs: join and statistics in one pass) and
``t_engine`` the join alone; ``sep`` is the same fraction for the separate statistics pass over
stored rows (``population_statistics``, used for generation 0 and the lattice mode); ``floor``
is the same fraction for a kernel that only joins and computes every new member's observables
and sort keys (``_floor.py``): a lower bound of any exact statistics of every member; ``count``
the same with the window histograms added (the per-member work of the statistics' histogram
method, without references, prediction or selection).  All figures are ratios against
baselines measured in the same run; times are the best over 5 interleaved rounds (engine,
roofline, statistics, fused, floor, count in turn).
"""

from __future__ import annotations

import argparse
import math
import platform

import numba
import numpy as np
from _floor import count_generation, floor_generation
from _numpy_reference import best_of, numpy_join

from rgflow import blockmap as bm
from rgflow import pool as pl
from rgflow import representation as rep
from rgflow.kernels import pool as kpool
from rgflow.kernels import rng


def numpy_pool_step(rows: np.ndarray, gen: np.random.Generator, tangential: np.ndarray):
    n = rows.shape[0]
    idx = gen.integers(0, n, size=(2, n))
    return numpy_join(rows[idx[0]], rows[idx[1]], tangential)


ROUNDS = 5
ROUND_BUDGET = 0.3  # seconds of repeats per candidate and round (one call at least)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="sizes 1e5 and 1e6 only")
    args = parser.parse_args()
    sizes = {2: [10**5, 10**6] + ([] if args.quick else [10**7]), 3: [10**5, 10**6]}
    print(
        f"machine: {platform.node()} ({platform.machine()}), numba threads "
        f"{numba.get_num_threads()}"
    )
    header = (
        f"{'d':>2} {'N':>9} {'engine Mj/s':>12} {'numpy Mj/s':>11} {'roof Mj/s':>10} "
        f"{'x numpy':>8} {'/ roof':>7} {'stats/gen':>9} {'sep':>5} {'floor':>5} {'count':>5}"
    )
    print(header)
    for dim, ns in sizes.items():
        for n in ns:
            rows = rep.canonical_rows(
                np.random.default_rng(0).normal(
                    size=(n, rep.n_constraints(dim), rep.n_components(dim))
                )
            )
            tangential = bm.tangential_basis(0, dim)
            gen = np.random.default_rng(1)
            t_numpy = best_of(
                lambda r=rows, t=tangential, g=gen: numpy_pool_step(r, g, t),
                repeats=1 if n >= 10**7 or dim == 3 else 3,
                budget=0.0 if n >= 10**7 or dim == 3 else 2.0,
            )
            flat = np.ascontiguousarray(rows.reshape(n, -1))
            out = np.empty_like(flat)
            key = rng.generation_key(0, rng.PURPOSE_PAIRS, 1)
            # every candidate writes into one reused output, as run_pool alternates two buffers
            new = np.empty_like(rows)
            ws = pl.StatisticsWorkspace()  # the statistics' work arrays, as run_pool keeps them
            timed = {
                "engine": lambda r=rows, d=dim, o=new: pl.pool_generation(r, d, 1, 0, 0, out=o),
                "roof": lambda f=flat, o=out, k=key: kpool.roofline_step(f, o, k),
                "stats": lambda r=rows, d=dim, w=ws: pl.population_statistics(
                    r, d, 0, 1, workspace=w
                ),
                "fused": lambda r=rows, d=dim, o=new, w=ws: pl.pool_generation_with_statistics(
                    r, d, 1, 0, 0, 1, out=o, workspace=w
                ),
                "floor": floor_generation(rows, dim),
                "count": count_generation(rows, dim),
            }
            for fn in timed.values():
                fn()  # compile
            # interleaved rounds, minimum of each: the machine's load drifts within a run
            best = {name: math.inf for name in timed}
            for _ in range(ROUNDS):
                for name, fn in timed.items():
                    best[name] = min(best[name], best_of(fn, repeats=1, budget=ROUND_BUDGET))
            t_engine, t_roof, t_stats, t_fused, t_floor, t_count = (
                best[k] for k in ("engine", "roof", "stats", "fused", "floor", "count")
            )
            print(
                f"{dim:>2} {n:>9,} {n / t_engine / 1e6:>12.1f} {n / t_numpy / 1e6:>11.2f} "
                f"{n / t_roof / 1e6:>10.1f} {t_numpy / t_engine:>8.1f} "
                f"{t_roof / t_engine:>7.2f} {max(t_fused - t_engine, 0.0) / t_fused:>9.0%} "
                f"{t_stats / (t_engine + t_stats):>5.0%} "
                f"{max(t_floor - t_engine, 0.0) / t_floor:>5.0%} "
                f"{max(t_count - t_engine, 0.0) / t_count:>5.0%}"
            )
    print(
        "targets: d = 2 '/ roof' >= 0.7 and 'x numpy' >= 10; d = 3 'x numpy' >= 10; "
        "stats/gen <= 30 %"
    )


if __name__ == "__main__":
    main()
