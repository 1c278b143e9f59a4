"""Benchmark of the streamed tree route (``rgflow.tree.run_tree``).

Run by hand: ``make bench-tree`` or ``python benchmarks/bench_tree.py [--quick]``.  In one run:

* **Cost per join**, for each law: the tree's kernel (``kernels.tree.tree_d2`` / ``tree_d3``:
  leaf draw, canonical gauge, join, stack and sample bookkeeping) per leaf, against the two
  baselines it is built from, each timed alone in the same run: one leaf draw
  (``kernels.tree.leaves_only``: draw and canonicalise, no join) and one join of in-memory
  canonical pairs (``kernels.join.join_batch_d2`` / ``_d3``).  A full tree of ``2^G`` leaves has
  ``2^G - 1`` joins, so the ratio ``t_tree / (t_leaf + t_join)`` per leaf is the tree's
  overhead.  Target: at most 1.5.  Times are the best of 3 interleaved rounds.
* **Physical sizes**: ``run_tree`` as a user calls it, d = 2 to g = 24 and d = 3 to g = 22 with
  256 members (``2^32`` and ``2^30`` fresh draws).  Target: each within 10 minutes on this
  machine.  ``--quick`` runs 8 members instead and reports the time projected to 256 (the cost
  is linear in the members: every member is one independent tree), marked as a projection.
"""

from __future__ import annotations

import argparse
import platform
import time

import numba
import numpy as np

from rgflow import blockmap as bm
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.kernels import join as kjoin
from rgflow.kernels import tree as ktree
from rgflow.kernels.convert import PAIRS2, PAIRS3
from rgflow.tree import run, run_tree

LAWS = (
    (2, "fpa_random_axes", {}),
    (2, "near_fpa", {"eps": 0.01}),
    (3, "fpa_random_axes", {"eps": 0.05}),
    (3, "near_fpa", {"eps": 0.01}),
)
TARGET_RATIO = 1.5
TARGET_SECONDS = 600.0


def per_join(dim: int, ensemble: str, params: dict, generations: int, rounds: int = 3):
    values = ens.check_parameters(ensemble, params)
    law, base, eps, isotropic, mask = ens.leaf_law(dim, ensemble, values)
    pairs = PAIRS2 if dim == 2 else PAIRS3
    tangentials, _ = run._tangentials(dim, "alternating", generations, 1, None)
    members = 2 * numba.get_num_threads()
    keep = run.keep_per_member(members, generations, 64)
    chunk = run._Chunk(dim, law, base, eps, isotropic, mask, 12345, 0, members, generations,
                       tangentials, keep)
    leaves = members * 2**generations
    sums = np.zeros(64)
    rows = ens.draw_ensemble(dim, ensemble, 2 * 2**20, 3, **params)
    a, b = np.ascontiguousarray(rows[0::2]), np.ascontiguousarray(rows[1::2])
    status = np.empty(a.shape[0], dtype=np.int8)
    tang = bm.tangential_basis(0, dim)
    if dim == 2:
        a2, b2 = np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(b[:, 0])
        out2, t2 = np.empty_like(a2), np.ascontiguousarray(tang[:, 0])

        def join_all():
            kjoin.join_batch_d2(a2, b2, t2, out2, status, bm.DEGENERATE_TOL)
    else:
        out3 = np.empty_like(a)

        def join_all():
            kjoin.join_batch_d3(a, b, tang, out3, status, bm.DEGENERATE_TOL, rep.RANK_TOL)

    def leaves_all():
        ktree.leaves_only(law, base, eps, isotropic, mask, pairs, np.uint64(7), rep.RANK_TOL,
                          leaves, sums)

    def tree_all():
        run._stream_chunk(chunk)

    best = {"tree": np.inf, "leaf": np.inf, "join": np.inf}
    for f in (tree_all, leaves_all, join_all):  # compile and warm
        f()
    for _ in range(rounds):
        for name, f, count in (("tree", tree_all, leaves), ("leaf", leaves_all, leaves),
                               ("join", join_all, a.shape[0])):
            t = time.perf_counter()
            f()
            best[name] = min(best[name], (time.perf_counter() - t) / count)
    return best


def physical(dim: int, generations: int, members: int) -> float:
    run_tree(dim, "fpa_random_axes", 2, 4, seed=1, sample=64)  # compile outside the timing
    t = time.perf_counter()
    run_tree(dim, "fpa_random_axes", members, generations, seed=1, sample=16384)
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="8 members at the physical sizes, projected to 256")
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, numba threads "
          f"{numba.get_num_threads()}")
    print("\n## Cost per join (ns per leaf, best of 3; ratio = tree / (leaf + join))\n")
    print("| d | law | tree | leaf draw | join | ratio | target |")
    print("|---|---|---|---|---|---|---|")
    for dim, ensemble, params in LAWS:
        best = per_join(dim, ensemble, params, 18 if dim == 2 else 15)
        ratio = best["tree"] / (best["leaf"] + best["join"])
        print(f"| {dim} | {ensemble} {params or ''} | {best['tree'] * 1e9:.0f} | "
              f"{best['leaf'] * 1e9:.0f} | {best['join'] * 1e9:.0f} | {ratio:.2f} | "
              f"<= {TARGET_RATIO} {'met' if ratio <= TARGET_RATIO else 'MISSED'} |")
    members = 8 if args.quick else 256
    print(f"\n## Physical sizes (fpa_random_axes, {members} members"
          + (", projected to 256" if args.quick else "") + ")\n")
    print("| d | g | grains per block | fresh draws | seconds (256 members) | target |")
    print("|---|---|---|---|---|---|")
    for dim, generations in ((2, 24), (3, 22)):
        seconds = physical(dim, generations, members) * 256 / members
        label = f"{seconds:.0f}" + (" (projected)" if args.quick else "")
        print(f"| {dim} | {generations} | {2.0**generations:.3g} | {256 * 2.0**generations:.3g} "
              f"| {label} | <= {TARGET_SECONDS:.0f} "
              f"{'met' if seconds <= TARGET_SECONDS else 'MISSED'} |")


if __name__ == "__main__":
    main()
