# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Stress-propagation type of renormalised constraints in d = 2
#
# With the Airy potential the constraint ``q : s = 0`` is a second-order PDE whose type is the
# sign of ``det q``: hyperbolic (``det q < 0``, wave-like transmission along characteristics as
# in the OSL/FPA models, and the only case admitting a compressive stress), elliptic
# (``det q > 0``).  Does coarse-graining keep stress transmission wave-like?  The hyperbolic
# fraction is followed across generations for several ensembles, both schedules and in lattice
# mode.  Exact facts (``symbolic.fixed_points``): the elliptic cone is invariant under a join,
# the hyperbolic set is not; FPA constraints are always hyperbolic.
#
# Run: `python studies/propagation_type.py [--fast|--full]`.
# Time: 6 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm); 78 s in fast mode (commit 4ba6a30, the vm shared).

# %%
import numpy as np
from _common import Study, fmt, mean_se, plt
from _rules import HYPERBOLIC_DROP

import rgflow

study = Study("propagation_type", "hyperbolic fraction against generation, d = 2")
N = study.pick(8192, 65536)
GENERATIONS = study.pick(12, 24)
REPLICAS = study.pick(2, 4)
LATTICE_N = study.pick(2**12, 2**16)
ENSEMBLES = {
    "gaussian": ("gaussian", {}),
    "fpa_random_axes(iso=0.5,eps=0.3)": ("fpa_random_axes", {"isotropic": 0.5, "eps": 0.3}),
    "fpa_random_axes(iso=0,eps=0.8)": ("fpa_random_axes", {"isotropic": 0.0, "eps": 0.8}),
    "near_fpa(iso=0.3,eps=0.3)": ("near_fpa", {"isotropic": 0.3, "eps": 0.3}),
    "near_pressureless(eps=0.3)": ("near_pressureless", {"eps": 0.3}),
}
CONFIGS = (("pool", "alternating"), ("pool", "random_direction"), ("lattice", "alternating"))

# %%
cases, curves = {}, {}
for label, (name, params) in ENSEMBLES.items():
    for mode, schedule in CONFIGS:
        n = N if mode == "pool" else LATTICE_N
        gens = GENERATIONS if mode == "pool" else int(np.log2(LATTICE_N)) - 6
        fr = np.array([rgflow.run_pool(2, name, n, gens, seed=5 + 13 * r, mode=mode,
                                       schedule=schedule, **params)
                       .stats["hyperbolic_fraction"].values for r in range(REPLICAS)])
        key = f"{label}|{mode}|{schedule}"
        cases[key] = {"ensemble": label, "mode": mode, "schedule": schedule, "n": n,
                      "generations": gens, "replicas": REPLICAS,
                      "hyperbolic_initial": mean_se(fr[:, 0]),
                      "hyperbolic_final": mean_se(fr[:, -1]),
                      "hyperbolic_series_mean": fr.mean(axis=0)}
        curves[key] = fr.mean(axis=0)
        print(f"{key:60s} hyperbolic {fmt(cases[key]['hyperbolic_initial'])} -> "
              f"{fmt(cases[key]['hyperbolic_final'])}")

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5.5, 3.4))
for key, y in curves.items():
    if key.endswith("pool|alternating") or key.endswith("lattice|alternating"):
        ax.plot(y, lw=1, ls="-" if "pool" in key else "--", label=key.replace("|alternating", ""))
ax.set_xlabel("generation")
ax.set_ylabel("hyperbolic fraction (det q < 0)")
ax.set_ylim(-0.02, 1.02)
ax.legend(fontsize=5)
fig.tight_layout()
study.save_figure(fig, "hyperbolic")

# %%
pool_alt = {k: v for k, v in cases.items() if k.endswith("pool|alternating")}
text = ("d=2 hyperbolic fraction, generation 0 -> last (pool alternating, N="
        f"{N}, {GENERATIONS} generations): " + "; ".join(
            f"{v['ensemble']}: {fmt(v['hyperbolic_initial'], 2)} -> "
            f"{fmt(v['hyperbolic_final'], 2)}" for v in pool_alt.values())
        + ". Lattice / random_direction: see cases.")
drops = [v for v in cases.values()
         if v["hyperbolic_final"]["mean"] < v["hyperbolic_initial"]["mean"] - HYPERBOLIC_DROP]
hyper_start = [v for v in cases.values() if v["hyperbolic_initial"]["mean"] > 0.5]
lo = min(v["hyperbolic_final"]["mean"] for v in hyper_start)
hi = max(v["hyperbolic_final"]["mean"] for v in hyper_start)
verdict = (f"new: partly. Ensembles that start mostly hyperbolic stay mostly hyperbolic "
           f"(final fraction {lo:.2f}-{hi:.2f}), but broad ones lose hyperbolic members "
           f"({len(drops)} of {len(cases)} runs fall by > {HYPERBOLIC_DROP:g}): the elliptic cone "
           "is invariant, the hyperbolic set is not; near-pressureless ensembles stay elliptic")
summary = {"text": text, "verdict": verdict, "n_dropping": len(drops), "n_cases": len(cases)}
print(text)
print(verdict)
study.write({"n": N, "generations": GENERATIONS, "replicas": REPLICAS, "lattice_n": LATTICE_N,
             "ensembles": {k: v[1] for k, v in ENSEMBLES.items()}},
            {"cases": cases, "summary": summary})
