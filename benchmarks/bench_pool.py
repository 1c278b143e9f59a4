"""Benchmark of one pool generation: engine vs plain numpy vs a memory-access roofline.

Run by hand: ``make bench-pool`` or ``python benchmarks/bench_pool.py [--quick]``.  In one run,
for each size it measures member-joins per second of

* the engine (``rgflow.pool.step.pool_generation``: counter-based pair draw, join, canonical gauge),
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

``--end-to-end``: ``run_pool(d, "gaussian", N, 30)`` as a user calls it (default statistics;
also ``statistics="exact"``), beside 30 generations of the join alone (kernel only) and 30 of
the roofline kernel, all timed in interleaved rounds in the same run.  Targets: d = 2, N = 10^6
and 10^7, at least 0.5x the roofline; d = 3, N = 10^5 and 10^6, at least 0.7x the join alone.

``--under-load``: ``run_pool(2, "gaussian", N, 30)`` at N = 10^5 and 10^6 quiet and under a
competing load of one CPU-bound process per core that the benchmark starts and stops itself
(rounds alternate quiet and loaded; the ratio of the medians).  Target: at most 2.5x.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import platform
import statistics
import time

import numba
import numpy as np
from _floor import count_generation, floor_generation
from _numpy_reference import best_of, numpy_join

from rgflow import blockmap as bm
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.kernels import pool as kpool
from rgflow.kernels import rng
from rgflow.pool import run_pool
from rgflow.pool import statistics as pst
from rgflow.pool import step as pl


def numpy_pool_step(rows: np.ndarray, gen: np.random.Generator, tangential: np.ndarray):
    n = rows.shape[0]
    idx = gen.integers(0, n, size=(2, n))
    return numpy_join(rows[idx[0]], rows[idx[1]], tangential)


ROUNDS = 5
ROUND_BUDGET = 0.3  # seconds of repeats per candidate and round (one call at least)


GENERATIONS = 30


def _clock(fn) -> float:
    begin = time.perf_counter()
    fn()
    return time.perf_counter() - begin


def end_to_end(rounds: int = 2) -> None:
    """``run_pool`` end to end beside the join alone and the roofline (30 generations each)."""
    print(
        f"end to end: run_pool(d, 'gaussian', N, {GENERATIONS}) beside {GENERATIONS} "
        "generations of the join alone and of the roofline; best of "
        f"{rounds} interleaved rounds"
    )
    print(
        f"{'d':>2} {'N':>9} {'run_pool Mj/s':>13} {'exact Mj/s':>10} {'join Mj/s':>9} "
        f"{'roof Mj/s':>9} {'/ roof':>6} {'/ join':>6} {'exact/roof':>10} {'exact/join':>10}"
    )
    shares = []
    for dim, n in ((2, 10**6), (2, 10**7), (3, 10**5), (3, 10**6)):
        rows = rep.canonical_rows(
            np.random.default_rng(0).normal(size=(n, rep.n_constraints(dim), rep.n_components(dim)))
        )
        flat = np.ascontiguousarray(rows.reshape(n, -1))
        bufs = [np.empty_like(rows), np.empty_like(rows)]
        flat_out = np.empty_like(flat)

        def join_alone(r=rows, d=dim, b=bufs):
            parent = r
            for g in range(1, GENERATIONS + 1):
                parent, _ = pl.pool_generation(parent, d, g, 0, (g - 1) % d, out=b[g % 2])

        def roof(f=flat, o=flat_out):
            for g in range(1, GENERATIONS + 1):
                kpool.roofline_step(f, o, rng.generation_key(0, rng.PURPOSE_PAIRS, g))

        timed = {
            "run_pool": lambda d=dim, n=n: run_pool(d, "gaussian", n, GENERATIONS, seed=0),
            "exact": lambda d=dim, n=n: run_pool(
                d, "gaussian", n, GENERATIONS, seed=0, statistics="exact"
            ),
            "join": join_alone,
            "roof": roof,
            # the parts of run_pool beside the join: the initial draw, once per run
            "draw": lambda d=dim, n=n: ens.draw_ensemble(d, "gaussian", n, 0),
        }
        run_pool(dim, "gaussian", 4096, 2, seed=0)  # compile
        run_pool(dim, "gaussian", 4096, 2, seed=0, statistics="exact")
        join_alone()
        roof()
        best = {name: math.inf for name in timed}
        for _ in range(rounds):
            for name, fn in timed.items():
                best[name] = min(best[name], _clock(fn))
        rate = {k: n * GENERATIONS / v / 1e6 for k, v in best.items()}
        # what run_pool spends beside the join, as fractions of its time: the draw, and the
        # rest (statistics of every generation and generation 0, bookkeeping)
        draw_share = best["draw"] / best["run_pool"]
        rest_share = (best["run_pool"] - best["join"] - best["draw"]) / best["run_pool"]
        shares.append((dim, n, draw_share, rest_share, best["join"] / best["run_pool"]))
        print(
            f"{dim:>2} {n:>9,} {rate['run_pool']:>13.1f} {rate['exact']:>10.1f} "
            f"{rate['join']:>9.1f} {rate['roof']:>9.1f} {rate['run_pool'] / rate['roof']:>6.2f} "
            f"{rate['run_pool'] / rate['join']:>6.2f} {rate['exact'] / rate['roof']:>10.2f} "
            f"{rate['exact'] / rate['join']:>10.2f}"
        )
    print("targets: d = 2 '/ roof' >= 0.5; d = 3 '/ join' >= 0.7")
    print("run_pool's time: join / draw / the rest (statistics, bookkeeping)")
    for dim, n, draw_share, rest_share, join_share in shares:
        print(f"{dim:>2} {n:>9,} {join_share:6.2f} {draw_share:6.2f} {rest_share:6.2f}")


def _burn(stop) -> None:  # pragma: no cover - a competing process
    x = 0
    while not stop.is_set():
        for _ in range(10000):
            x += 1


def under_load(rounds: int = 3) -> None:
    """``run_pool`` quiet and under one CPU-bound process per core (started and stopped here)."""
    cores = multiprocessing.cpu_count()
    print(
        f"under load: run_pool(2, 'gaussian', N, {GENERATIONS}), quiet and with {cores} "
        f"CPU-bound competing processes; median of {rounds} alternating rounds"
    )
    print(f"{'N':>9} {'quiet s':>8} {'loaded s':>8} {'ratio':>6}")
    ctx = multiprocessing.get_context("spawn")
    for n in (10**5, 10**6):
        run_pool(2, "gaussian", n, 2, seed=0)  # compile
        quiet, loaded = [], []
        for _ in range(rounds):
            quiet.append(_clock(lambda n=n: run_pool(2, "gaussian", n, GENERATIONS, seed=0)))
            stop = ctx.Event()
            load = [ctx.Process(target=_burn, args=(stop,)) for _ in range(cores)]
            for proc in load:
                proc.start()
            time.sleep(0.5)
            try:
                loaded.append(
                    _clock(lambda n=n: run_pool(2, "gaussian", n, GENERATIONS, seed=0))
                )
            finally:
                stop.set()
                for proc in load:
                    proc.join()
        q, lo = statistics.median(quiet), statistics.median(loaded)
        print(f"{n:>9,} {q:>8.3f} {lo:>8.3f} {lo / q:>6.2f}")
    print("target: ratio <= 2.5")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="sizes 1e5 and 1e6 only")
    parser.add_argument("--end-to-end", action="store_true", help="run_pool end to end only")
    parser.add_argument("--under-load", action="store_true", help="run_pool under load only")
    args = parser.parse_args()
    if args.end_to_end or args.under_load:
        if args.end_to_end:
            end_to_end()
        if args.under_load:
            under_load()
        return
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
            ws = pst.StatisticsWorkspace()  # the statistics' work arrays, as run_pool keeps them
            timed = {
                "engine": lambda r=rows, d=dim, o=new: pl.pool_generation(r, d, 1, 0, 0, out=o),
                "roof": lambda f=flat, o=out, k=key: kpool.roofline_step(f, o, k),
                "stats": lambda r=rows, d=dim, w=ws: pst.population_statistics(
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
