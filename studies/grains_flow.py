"""Study: grain-level constraints of real packing geometry and where they flow under the RG.

Run: ``.venv/bin/python studies/grains_flow.py [--quick]``.  Prints

1. marginal-rigidity counts (z against z_c = 3);
2. the sign dilemma: nearest-neighbour correlation, odd-loop fraction, the exact best sign
   choice (fewest frustrated contacts: minimum T-join of the odd loops on the dual graph; on
   the torus bracketed by the four-sector lower bound, with the number of certified-exact
   packings; on open patches cut from the same packings exact), the old heuristic for
   comparison, the coherent part of q after the exact sign choice, and the decay exponent of
   the spatial average of raw q (with a shuffled control);
3. replica-based RG flow verdicts for the lattice, perturbed lattices and disordered (Voronoi)
   packings, in pool mode (the engine's ``run_pool`` when available) and lattice mode (grains
   binned into cells, summed with raw or exact 'even grain' signs): each packing is one
   replica, iterated on its own; medians over replicas with standard errors, and the
   firm/tentative rule of :class:`rgflow.grains.ReplicaFlowReport`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rgflow import verdicts as vd
from rgflow.grains import (
    BRICK_BONDS,
    PackingError,
    count_frustrated,
    even_grain_signs,
    exact_signs,
    frustration,
    grain_constraints,
    grain_ensemble,
    grain_grid,
    honeycomb_packing,
    open_patch,
    perturb_packing,
    replica_flow_report,
    rigidity_count,
    spatial_average_decay,
    voronoi_packing,
)


def packings(kind: str, seed: int, size: int):
    """A packing of the named kind with about ``2 size^2`` grains."""
    if kind == "lattice":
        return honeycomb_packing(size, size, bonds=BRICK_BONDS)
    if kind.startswith("perturbed"):
        amp = float(kind.split("-")[1])
        return perturb_packing(honeycomb_packing(size, size, bonds=BRICK_BONDS), amp, seed=seed)
    if kind == "voronoi":
        return voronoi_packing(size * size, seed=seed)
    if kind == "voronoi-lloyd":
        return voronoi_packing(size * size, seed=seed, lloyd_steps=8)
    raise ValueError(kind)


KINDS = ("lattice", "perturbed-0.05", "perturbed-0.15", "voronoi", "voronoi-lloyd")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller packings, fewer runs")
    parser.add_argument("--grids-only", action="store_true", help="only the lattice-mode part")
    args = parser.parse_args()
    size = 32 if args.quick else 64
    replicas = 3 if args.quick else 6
    pool_generations = 30 if args.quick else 80
    t0 = time.time()

    if not args.grids_only:
        report_rigidity_signs_pool(size, replicas, pool_generations)
    report_grids(size, replicas, 3 if args.quick else 4)
    print(f"\n(total {time.time() - t0:.0f} s)")


def report_rigidity_signs_pool(size: int, replicas: int, pool_generations: int) -> None:
    """Sections 1-3a: rigidity counts, sign dilemma, pool-mode flows."""
    print("== 1. marginal rigidity ==")
    for kind in KINDS:
        rc = rigidity_count(packings(kind, 0, 16))
        print(
            f"{kind:<16s} G={rc.n_grains:<5d} C={rc.n_contacts:<5d} 3G={rc.degrees_of_freedom:<5d} "
            f"2C={rc.constraints:<5d} z={rc.mean_coordination:.3f} z_c={rc.critical_coordination}"
            f" -> {rc.verdict}"
        )

    print("\n== 2. sign dilemma ==")
    sizes = np.geomspace(2.5, 0.4 * size, 7)
    for kind in KINDS:
        pks = [packings(kind, s, size) for s in range(replicas)]
        qs = [grain_constraints(pk).q for pk in pks]
        gss = [exact_signs(pk) for pk in pks]
        fr = [frustration(pk, q, ground_state=gs) for pk, q, gs in zip(pks, qs, gss, strict=True)]
        heur = [count_frustrated(pk, even_grain_signs(pk)) / pk.n_contacts for pk in pks]
        # open (planar) patches cut out of the same packings: the T-join is exact there
        patches = [open_patch(pk, pk.cell.sum(axis=0) / 2, 0.4 * np.min(np.abs(np.diag(pk.cell))))
                   for pk in pks]
        pgs = [exact_signs(pt) for pt in patches]
        patch_frac = [g.n_frustrated / pt.n_contacts for g, pt in zip(pgs, patches, strict=True)]

        def mean_of(vals) -> str:
            mean, se, _, _ = vd.replica_interval(vals)
            return f"{mean:.4f}+-{se:.4f}"

        def mean(attr: str, fr=fr) -> str:
            return mean_of([getattr(f, attr) for f in fr])

        line = (
            f"{kind:<16s} nn_corr={mean('nn_correlation_raw')}"
            f" odd_loops={mean('odd_loop_fraction')}\n{'':<16s} torus: frustrated"
            f" exact in [{mean('frustrated_fraction_lower_bound')},"
            f" {mean('frustrated_fraction')}] (certified {sum(g.exact for g in gss)}/{len(gss)};"
            f" odd-loop bound {mean('odd_loop_bound_fraction')};"
            f" heuristic {mean_of(heur)})"
            f" coherent_after_exact_signs={mean('signed_average')}"
            f"\n{'':<16s} open patches (~{int(np.mean([pt.n_grains for pt in patches]))} grains):"
            f" frustrated exact {mean_of(patch_frac)}"
            f" (certified {sum(g.exact for g in pgs)}/{len(pgs)})"
        )
        print(line)
        if kind != "lattice":
            # side of the box in units where the Voronoi density is one point per unit area
            fit = spatial_average_decay(pks, qs, sizes * (1.0 if "voronoi" in kind else 1.65),
                                        n_windows=200, seed=1)
            rng = np.random.default_rng(2)
            ctrl = spatial_average_decay(
                pks, [q[rng.permutation(q.shape[0])] for q in qs],
                sizes * (1.0 if "voronoi" in kind else 1.65), n_windows=200, seed=1,
            )
            print(
                f"{'':<16s} |<q>_L| ~ L^({fit.exponent:.3f} +- {fit.exponent_error:.3f}) "
                f"[chi2/dof {fit.reduced_chi2:.2f}];  shuffled control L^({ctrl.exponent:.3f} +- "
                f"{ctrl.exponent_error:.3f});  raw/shuffled at L={fit.x[-1]:.1f}: "
                f"{fit.y[-1] / ctrl.y[-1]:.3f}"
            )

    print(f"\n== 3. RG flow of real-geometry ensembles, pool mode, {replicas} replicas ==")
    for kind in KINDS:
        ens = [grain_ensemble(packings(kind, s, size)) for s in range(replicas)]
        rep = replica_flow_report(ens, pool_generations, label=kind, seed=3)
        print(rep.summary() + f"   [{rep.engine}]")


def report_grids(size: int, replicas: int, k: int) -> None:
    """Section 3b: lattice-mode flows of binned grids (about 32 grains per cell), per replica."""
    print(f"\n== 3b. lattice mode, {2**k}x{2**k} cells, {replicas} replicas ==")
    for kind in KINDS:
        for signs in ("raw", "even"):
            grids = []
            try:
                for s in range(replicas):
                    grids.append(grain_grid(packings(kind, s, size), k, signs=signs))
            except PackingError as exc:
                print(f"{kind + ' grid ' + signs:<24s} lattice  not defined: {exc}")
                continue
            rep = replica_flow_report(grids, 2 * k - 2, label=f"{kind} grid {signs}",
                                      mode="lattice")
            print(rep.summary() + f"   [{rep.engine}]")


if __name__ == "__main__":
    main()
